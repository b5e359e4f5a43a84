servolink: 1
name: vergence_rig_sim
description: >
  The simulated vergence rig (Seed 000, Fig. 1, 4): two cameras L_c apart, each on its
  own pan servo, and an ultrasonic ranger on the midline. Each servo command is sent as
  a multiple of step_deg (as a servo driver sends it: sent_*_deg, what the ranging
  knows), then moved by a ServoPlant (the servo's step, slew-rate limit and
  command-to-motion delay); the shaft angle a (90 deg straight ahead, larger to the left)
  turns the camera by pan = a - 90 deg (SyntheticStereo's pan, positive toward +y, about
  the vertical through each optical centre). The object is a green ball on a path over a
  greenish-grey background under fluorescent flicker. The ranger reports the distance to
  the ball's near surface, hypot(x, y) - radius, in whole millimetres, when the ball is
  within its beam (half-angle beam_deg about the midline).
inputs: [cmd_l_deg, cmd_r_deg]
outputs: [left, right, sent_l_deg, sent_r_deg, true_z_m, sonar_m, sonar_valid]
parameters:
  Lc_true_m: 0.2            # the rig's true camera distance
  step_deg: 0.5             # servo step (the paper's minimum step)
  servo_rate_deg_s: 300.0   # slew-rate limit
  servo_delay_s: 0.05       # command-to-motion delay
  resolution: [320, 240]
  hfov_deg: 60.0
  radius_m: 0.03
  path: [[0, 0.6, 0.0, 0.0], [100, 0.6, 0.0, 0.0]]   # waypoints [t, x, y, z]
  background_bgr: [70, 125, 80]
  flicker_amplitude: 0.3
  noise_dn: 2.0
  beam_deg: 15.0
blocks:
  send_l: {type: Quantizer, params: {interval: $step_deg}}
  send_r: {type: Quantizer, params: {interval: $step_deg}}
  servo_l:
    type: ServoPlant
    params: {step_deg: $step_deg, max_rate_deg_s: $servo_rate_deg_s, delay_s: $servo_delay_s}
  servo_r:
    type: ServoPlant
    params: {step_deg: $step_deg, max_rate_deg_s: $servo_rate_deg_s, delay_s: $servo_delay_s}
  pan_l: {type: Fcn, params: {input_names: [a], expression: "(a - 90) * pi / 180"}}
  pan_r: {type: Fcn, params: {input_names: [a], expression: "(a - 90) * pi / 180"}}
  rig:
    type: SyntheticStereo
    params:
      resolution: $resolution
      baseline_m: $Lc_true_m
      hfov_deg: $hfov_deg
      objects: [{color: green, radius_m: $radius_m, trajectory: {waypoints: $path}}]
      background_color: $background_bgr
      flicker: {amplitude: $flicker_amplitude, frequency_hz: 100}
      noise_std: $noise_dn
  ball: {type: Selector, params: {indices: [0]}}
  xyz: {type: Demux, params: {count: 3}}
  sonar_range:
    type: Fcn
    params: {input_names: [x, y], constants: {radius: $radius_m},
             expression: "round((hypot(x, y) - radius) * 1000) / 1000"}
  sonar_sees:
    type: Fcn
    params: {input_names: [x, y], constants: {beam: "$beam_deg * 3.141592653589793 / 180"},
             expression: "x > 0 and abs(y) <= x * tan(beam)"}
links:
  - cmd_l_deg -> send_l.u
  - cmd_r_deg -> send_r.u
  - send_l.y -> servo_l.command_deg, sent_l_deg
  - send_r.y -> servo_r.command_deg, sent_r_deg
  - servo_l.angle_deg -> pan_l.a
  - servo_r.angle_deg -> pan_r.a
  - pan_l.y -> rig.pan_left
  - pan_r.y -> rig.pan_right
  - rig.left -> left
  - rig.right -> right
  - rig.truth -> ball.u
  - ball.y -> xyz.u
  - xyz.y1 -> sonar_range.x, sonar_sees.x, true_z_m
  - xyz.y2 -> sonar_range.y, sonar_sees.y
  - sonar_range.y -> sonar_m
  - sonar_sees.y -> sonar_valid
