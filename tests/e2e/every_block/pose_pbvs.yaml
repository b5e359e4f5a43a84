# The pose and servoing families (issue 18): PoseFromVector both ways from two 6-vectors
# of the inputs (theta-u angles up to about 4.5 rad, beyond pi: the shorter turn back),
# their PoseCompose, its PoseInvert, PoseToVector both ways, and PBVS with each
# translation. Every output is a 6-vector: a 4 x 4 pose reaches an outport through
# PoseToVector (MATH-5: Mux and the outports take vectors).
outputs: [o_pose_tu, o_pose_rpy, o_pbvs_v_cam, o_pbvs_e_cam, o_pbvs_v_obj, o_pbvs_e_obj]
blocks:
  pose_pv: {type: Mux, params: {count: 6}}
  pose_qv: {type: Mux, params: {count: 6}}
  pose_a: {type: PoseFromVector, params: {rotation: theta_u}}
  pose_b: {type: PoseFromVector, params: {rotation: rpy}}
  pose_ab: {type: PoseCompose}
  pose_inv: {type: PoseInvert}
  pose_tu: {type: PoseToVector, params: {rotation: theta_u}}
  pose_rpy: {type: PoseToVector, params: {rotation: rpy}}
  pbvs_cam: {type: PBVS, params: {gain: 0.5, translation: camera_in_desired}}
  pbvs_obj: {type: PBVS, params: {gain: 2.0, translation: object_in_camera}}
links:
  - e -> pose_pv.u1, pose_pv.u5, pose_qv.u2, pose_qv.u6
  - den -> pose_pv.u2, pose_pv.u6, pose_qv.u1, pose_qv.u5
  - lim -> pose_pv.u3, pose_qv.u4
  - rst -> pose_pv.u4, pose_qv.u3
  - pose_pv.y -> pose_a.p
  - pose_qv.y -> pose_b.p
  - pose_a.y -> pose_ab.a, pbvs_cam.cMo
  - pose_b.y -> pose_ab.b, pbvs_cam.cdMo, pbvs_obj.cdMo
  - pose_ab.y -> pose_inv.a, pose_rpy.a
  - pose_inv.y -> pose_tu.a, pbvs_obj.cMo
  - pose_tu.y -> o_pose_tu
  - pose_rpy.y -> o_pose_rpy
  - pbvs_cam.v -> o_pbvs_v_cam
  - pbvs_cam.e -> o_pbvs_e_cam
  - pbvs_obj.v -> o_pbvs_v_obj
  - pbvs_obj.e -> o_pbvs_e_obj
