servolink: 1
name: pan_tilt_tracking
description: >
  Eye-in-hand IBVS on the thesis rig's pan-tilt head (seed paper 003's law on seed 001's
  rig; docs/visual-servoing.md): one camera (320 x 240, 60 degree view) on a head that
  pans and tilts, a red ball off to the left and above the line of sight. The thesis's
  colour detection finds the ball, its centroid becomes a normalized point, and IBVS with
  only the two rotations the head can make (dofs: wx, wy) drives it to the image centre:
  the head's rates are [pan, tilt] = [-wy, wx]. The ball's depth is not measured: the law
  takes a constant 1 m (the depth only scales the gain of a rotation-only law). The run
  stops once the ball has stayed centred within a hundredth of its start for a second.
rate: 0.1
stop_time: 30
parameters:
  lambda: 1.5                     # 1/s
  ball_m: [1.2, 0.35, 0.2]        # x forward, y left, z up (the rig frame)
blocks:
  head: {type: PanTiltHead, params: {pan_limits_deg: [-90, 90], tilt_limits_deg: [-30, 30],
                                     max_rate_deg_s: [60, 60]}}
  camera:
    type: BallCamera
    params: {resolution: [320, 240], hfov_deg: 60,
             balls: [{color: red, radius_m: 0.02, position_m: $ball_m}]}
  detect: {subsystem: subsystems/color_detection.yaml}
  ball: {type: Selector, params: {indices: [0], on_missing: nan}}
  normalize: {type: Normalize, params: {resolution: [320, 240], hfov_deg: 60}}
  centre: {type: Constant, params: {value: [[0.0, 0.0]]}}
  depth: {type: Constant, params: {value: [1.0]}}
  ibvs:
    type: IBVS
    params: {n_points: 1, interaction: current, gain: fixed, lambda_0: $lambda, dofs: [3, 4]}
  twist: {type: Demux, params: {count: 6}}
  pan_rate: {type: Gain, params: {k: -1.0}}
  rates: {type: Mux, params: {count: 2}}
  settle: {type: Settling, params: {threshold: 0.01, hold_s: 1.0, label: "ball off centre"}}
  done: {type: Logical, params: {operator: OR}}
  finish: {type: Stop}
  slow: {type: RateTransition, rate: 1.0}
  show: {type: Print, params: {label: "ball off centre (normalized)", format: ".4f"}}
links:
  - head.wMc -> camera.wMc
  - camera.image -> detect.image
  - detect.centroids -> ball.u
  - ball.y -> normalize.uv
  - normalize.xy -> ibvs.s
  - centre.y -> ibvs.s_star
  - depth.y -> ibvs.Z_star
  - ibvs.v -> twist.u
  - twist.y5 -> pan_rate.u
  - pan_rate.y -> rates.u1
  - twist.y4 -> rates.u2
  - rates.y -> head.w
  - ibvs.e -> settle.u
  - ibvs.e_norm -> slow.in
  - slow.out -> show.u
  - settle.settled -> done.u1
  - settle.diverged -> done.u2
  - done.y -> finish.u
