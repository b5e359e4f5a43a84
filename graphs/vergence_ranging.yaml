servolink: 1
name: vergence_ranging
description: >
  Vergence ranging with two pan servos and self-calibration (Seed 000, docs/vergence-
  ranging.md). Two cameras on pan servos L_c apart find a green object, one cueing the
  other, and turn until it is centred in both images (a PID per camera on the pixel
  error, Eq. 7); the distance then follows from the two servo angles, z = L_c / (cot t1 +
  cot t2) (Eq. 5). With calibrate: 1 the graph also calibrates L_c from the ultrasonic
  ranger on the midline (Eq. 6; benchmarks/vergence_calibrate.py runs it and saves Lc_m
  here). Simulated here (subsystems/vergence_rig_sim.yaml); graphs/targets/
  vergence_board.yaml binds it to two webcams, two Firmata servos and the ranger. Every
  half second it prints [estimated z, true z, valid, mode] (mode: the tracking chart's
  state, 1 SEARCH, 2 CUE_L, 3 CUE_R, 4 TRACK, 5 LOST). The object is tracked at 0.6 m,
  moves to 0.9 m, leaves the view at 5 s (the cameras search), and comes back at 0.5 m.
rate: 0.05                  # 20 frames/s, the paper's test rate
parameters:
  Lc_m: 0.199855            # camera distance L_c used for ranging (calibrated)
  calibrate: 0              # 1: also run the self-calibration of L_c
  step_deg: 0.5
  radius_m: 0.03
  cx_px: 159.5              # (W - 1) / 2 of the 320 px wide images
  path:                     # the object's waypoints [t s, x m, y m, z m] (rig frame)
    - [0.0, 0.6, 0.05, 0.0]
    - [3.0, 0.6, 0.05, 0.0]
    - [4.0, 0.9, -0.1, 0.0]
    - [5.0, 0.9, -0.1, 0.0]
    - [5.5, 0.3, 1.2, 0.0]
    - [6.5, 0.3, 1.2, 0.0]
    - [7.0, 0.5, 0.0, 0.0]
    - [100.0, 0.5, 0.0, 0.0]
blocks:
  plant:
    subsystem: subsystems/vergence_rig_sim.yaml
    params: {step_deg: $step_deg, radius_m: $radius_m, path: $path}
  det_l:
    subsystem: subsystems/vergence_detection.yaml
    params: {cx_px: $cx_px}
  det_r:
    subsystem: subsystems/vergence_detection.yaml
    params: {cx_px: $cx_px}
  track: {subsystem: subsystems/vergence_tracking.yaml}
  ranging:
    subsystem: subsystems/vergence_angle_ranging.yaml
    params: {Lc_m: $Lc_m}
  calibrate_mode: {type: Constant, rate: 0.05, params: {value: $calibrate}}
  calibration:
    subsystem: subsystems/vergence_calibration.yaml
    params: {radius_m: $radius_m}
    enable: {states: held, outputs: held}
  readout: {type: Mux, params: {count: 4}}
  every_half_second: {type: RateTransition, rate: 0.5}
  report: {type: Print, params: {label: "z_est_m, z_true_m, valid, mode", format: ".3f"}}
links:
  - plant.left -> det_l.image
  - plant.right -> det_r.image
  - det_l.err_px -> track.err_l
  - det_l.seen -> track.seen_l
  - det_r.err_px -> track.err_r
  - det_r.seen -> track.seen_r
  - track.cmd_l -> plant.cmd_l_deg
  - track.cmd_r -> plant.cmd_r_deg
  - plant.sent_l_deg -> ranging.left_deg
  - plant.sent_r_deg -> ranging.right_deg
  - track.locked -> ranging.locked, calibration.locked
  - ranging.cot_sum -> calibration.cot_sum
  - plant.sonar_m -> calibration.sonar_m
  - plant.sonar_valid -> calibration.sonar_valid
  - calibrate_mode.y -> calibration.enable
  - ranging.z_m -> readout.u1
  - plant.true_z_m -> readout.u2
  - ranging.valid -> readout.u3
  - track.mode -> readout.u4
  - readout.y -> every_half_second.in
  - every_half_second.out -> report.u
