servolink_target: 1
description: >
  graphs/vergence_ranging.yaml on the paper's rig (Seed 000, Fig. 1-2): two USB webcams
  on two hobby servos driven by an Arduino with an unmodified StandardFirmata (pins 9:
  left, 10: right), and an ultrasonic ranger on the midline on a second serial board
  that prints "D<mm>" lines (UltrasonicSerial's default). The simulated rig
  (vergence_rig_sim) goes, and with it the true distance in the report; the cameras,
  servos and ranger take its place. The ranging reads the angles the servo block sent:
  StandardFirmata's Servo.write takes whole degrees, so on this board the step is 1 deg,
  not the paper's 0.5 (a line-protocol board with writeMicroseconds gives 0.5: see
  docs/vergence-ranging.md). Give your devices on the command line:
  --set servos.port=/dev/serial/by-id/usb-Arduino... --set sonar.port=/dev/ttyUSB0
  --set cameras.left_device=/dev/v4l/by-id/... --set cameras.right_device=/dev/v4l/by-id/...
  Run: servolink run graphs/vergence_ranging.yaml --target graphs/targets/vergence_board.yaml
       --mode realtime
remove: [plant, readout, every_half_second, report]
add:
  cameras:
    type: StereoCamera
    params:
      left_device: /dev/v4l/by-id/usb-046d_LEFT-video-index0
      right_device: /dev/v4l/by-id/usb-046d_RIGHT-video-index0
      resolution: [320, 240]       # what the detection's cx_px assumes
      fps: 20
  commands: {type: Mux, params: {count: 2}}
  servos:
    type: ServoSerial
    params: {port: /dev/ttyACM0, protocol: firmata, channel: [9, 10], min_deg: 10.0,
             max_deg: 170.0, safe_angle_deg: 90.0}
  sent: {type: Demux, params: {count: 2}}
  sonar:
    type: UltrasonicSerial
    params: {port: /dev/ttyUSB0, baud: 9600, max_age_s: 0.2}
  readout: {type: Mux, params: {count: 3}}
  every_half_second: {type: RateTransition, rate: 0.5}
  report: {type: Print, params: {label: "z_est_m, valid, mode", format: ".3f"}}
links:
  - cameras.left -> det_l.image
  - cameras.right -> det_r.image
  - track.cmd_l -> commands.u1
  - track.cmd_r -> commands.u2
  - commands.y -> servos.angle_deg
  - servos.sent_deg -> sent.u
  - sent.y1 -> ranging.left_deg
  - sent.y2 -> ranging.right_deg
  - sonar.distance_m -> calibration.sonar_m
  - sonar.valid -> calibration.sonar_valid
  - ranging.z_m -> readout.u1
  - ranging.valid -> readout.u2
  - track.mode -> readout.u3
  - readout.y -> every_half_second.in
  - every_half_second.out -> report.u
