servolink: 1
name: pbvs_four_points
description: >
  Position-based visual servoing of the review's experiment (seed paper 003;
  docs/visual-servoing.md): the same free-flying camera, four dots and start pose as
  ibvs_four_points.yaml, but the law acts on the pose: the dots are rendered, found,
  tracked and their pose estimated (PoseFromPoints: cv2.solvePnP, IPPE refined by VVS),
  and PBVS drives the camera toward the desired pose cdMo = (0, 0, 0.75 m) with
  v = -lambda R^T c*t_c, w = -lambda theta u (translation: camera_in_desired, a straight
  path of the camera) or the review's other error (object_in_camera: the object's origin
  on a straight line in the image). features: 0 takes the simulation's exact pose
  instead of the estimate. The run stops once the pose error has stayed under a
  thousandth of its start for a second, and prints when it settled.
rate: 0.04
stop_time: 60
parameters:
  lambda: 0.5                     # 1/s (ViSP's PBVS tutorial's gain)
  translation: camera_in_desired  # or object_in_camera
  features: 1                     # 1: the pose estimated from the image; 0: the exact pose
  settle: 1.0e-3
blocks:
  camera:
    type: FreeCamera              # start cMo [t, theta-u]: 10, -10, 50 deg in radians
    params: {initial_cMo: [0.15, -0.1, 1.0, 0.17453292519943295, -0.17453292519943295,
                           0.8726646259971648]}
  target: {type: PointTargetCamera}
  grey: {type: ColorConvert, params: {conversion: BGR2GRAY}}
  threshold: {type: Threshold, params: {method: fixed, level: 128, objects: bright}}
  blobs: {type: BlobAnalysis, params: {min_area: 20, max_blobs: 8}}
  dots: {type: PointTracker, params: {n_points: 4, gate_px: 40, prediction: constant_velocity}}
  found: {type: Logical, params: {operator: NOT}}
  pose: {type: PoseFromPoints, params: {method: ippe, refine: vvs, use_previous: true}}
  use_measured: {type: Constant, params: {value: $features}}
  measured: {type: Switch, params: {criterion: ">=", threshold: 0.5}}
  desired_vector: {type: Constant, params: {value: [0.0, 0.0, 0.75, 0.0, 0.0, 0.0]}}
  desired: {type: PoseFromVector}
  pbvs: {type: PBVS, params: {gain: $lambda, translation: $translation}}
  settle: {type: Settling, params: {threshold: $settle, hold_s: 1.0, label: "pose error"}}
  done: {type: Logical, params: {operator: OR}}
  finish: {type: Stop}
  slow: {type: RateTransition, rate: 1.0}
  show: {type: Print, params: {label: "pose error [t m, theta-u rad]", format: ".2e"}}
links:
  - camera.cMo -> target.cMo
  - target.image -> grey.image
  - grey.image -> threshold.image
  - threshold.mask -> blobs.mask
  - blobs.centroids -> dots.centroids
  - dots.points -> pose.uv
  - dots.lost -> found.u1
  - found.y -> pose.valid
  - desired_vector.y -> desired.p
  - pose.cMo -> measured.on_true
  - use_measured.y -> measured.ctrl
  - camera.cMo -> measured.on_false
  - measured.y -> pbvs.cMo
  - desired.y -> pbvs.cdMo
  - pbvs.v -> camera.v
  - pbvs.e -> settle.u, slow.in
  - slow.out -> show.u
  - settle.settled -> done.u1
  - settle.diverged -> done.u2
  - done.y -> finish.u
