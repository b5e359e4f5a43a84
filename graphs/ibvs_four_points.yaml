servolink: 1
name: ibvs_four_points
description: >
  The visual-servoing review's IBVS experiment (seed paper 003; docs/visual-servoing.md),
  after ViSP's servoSimuFourPoints2DCamVelocity: an eye-in-hand free-flying camera (840 px
  focal length, 640 x 480) looks at four dots at (+-0.1, +-0.1, 0) m; from the start
  pose (0.15, -0.1, 1 m, theta-u 10, -10, 50 deg) it servos to the desired one
  (0, 0, 0.75 m) with v = -lambda L^+ (s - s*), sampled every 40 ms. The whole vision
  front end runs: the dots are rendered, thresholded, found as blobs, tracked with their
  identity and turned into normalized coordinates (features: 1); features: 0 takes the
  renderer's exact points instead, as ViSP's simulation does. The depth of each point is
  the simulation's (on a real camera: PoseFromPoints, or the desired depth with
  interaction: desired). The run stops once |e| has stayed under a thousandth of its
  start for a second, and prints when it settled.
rate: 0.04
stop_time: 60                     # s, a bound: the run stops once it has settled
parameters:
  lambda: 1.0                     # 1/s (the review's Table 1: 0.5 .. 50)
  interaction: current            # current (L_e, true depths), desired or mean
  features: 1                     # 1: the vision front end; 0: the renderer's points
  settle: 1.0e-3                  # |e| bound, relative to the start's
  # the four dots' desired normalized coordinates at cdMo = (0, 0, 0.75): +-0.1 / 0.75,
  # in the tracker's order (top-left, top-right, bottom-right, bottom-left)
  s_star: [[-0.13333333333333333, -0.13333333333333333],
           [0.13333333333333333, -0.13333333333333333],
           [0.13333333333333333, 0.13333333333333333],
           [-0.13333333333333333, 0.13333333333333333]]
blocks:
  camera:
    type: FreeCamera              # start cMo [t, theta-u]: 10, -10, 50 deg in radians
    params: {initial_cMo: [0.15, -0.1, 1.0, 0.17453292519943295, -0.17453292519943295,
                           0.8726646259971648]}
  target: {type: PointTargetCamera}   # the review's camera and dots (840 px, 640 x 480)
  grey: {type: ColorConvert, params: {conversion: BGR2GRAY}}
  threshold: {type: Threshold, params: {method: fixed, level: 128, objects: bright}}
  blobs: {type: BlobAnalysis, params: {min_area: 20, max_blobs: 8}}
  dots: {type: PointTracker, params: {n_points: 4, gate_px: 40, prediction: constant_velocity}}
  normalize: {type: Normalize}        # the target's camera: both default to the review's
  use_measured: {type: Constant, params: {value: $features}}
  features: {type: Switch, params: {criterion: ">=", threshold: 0.5}}
  desired: {type: Constant, params: {value: $s_star}}
  desired_depth: {type: Constant, params: {value: [0.75, 0.75, 0.75, 0.75]}}
  ibvs:
    type: IBVS
    params: {n_points: 4, interaction: $interaction, gain: fixed, lambda_0: $lambda}
  settle: {type: Settling, params: {threshold: $settle, hold_s: 1.0, label: "|s - s*|"}}
  done: {type: Logical, params: {operator: OR}}
  finish: {type: Stop}
  slow: {type: RateTransition, rate: 1.0}
  show: {type: Print, params: {label: "|s - s*|", format: ".3e"}}
links:
  - camera.cMo -> target.cMo
  - target.image -> grey.image
  - grey.image -> threshold.image
  - threshold.mask -> blobs.mask
  - blobs.centroids -> dots.centroids
  - dots.points -> normalize.uv
  - normalize.xy -> features.on_true
  - use_measured.y -> features.ctrl
  - target.points -> features.on_false
  - features.y -> ibvs.s
  - desired.y -> ibvs.s_star
  - target.depths -> ibvs.Z
  - desired_depth.y -> ibvs.Z_star
  - ibvs.v -> camera.v
  - ibvs.e -> settle.u
  - ibvs.e_norm -> slow.in
  - slow.out -> show.u
  - settle.settled -> done.u1
  - settle.diverged -> done.u2
  - done.y -> finish.u
