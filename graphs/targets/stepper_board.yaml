servolink_target: 1
description: >
  graphs/stepper_ranging.yaml on the ranging paper's hardware (docs/stepper-ranging.md):
  two webcams 20 cm apart, each on a 0.9 degree stepper, and the paper's serial board
  (a/b: the right motor clockwise/anticlockwise, c/d: the left, x/y: the buzzer on/off).
  The synthetic rig becomes a StereoCamera, the stepper plant the board (StepperSerial:
  the same steps signal, [right, left]; the buzzer on its aux input; "y" when the run
  ends). What compares with the ground truth goes, and the print shows [distance from
  steps and pixels, from steps alone] and the buzzer. Put the object in the middle of
  the left camera's view when the run starts: the first frame stores it (the reference,
  or --set reference.file=object.npz to keep it). Give the devices on the command line:
  --set rig.left_device=/dev/v4l/by-id/... --set rig.right_device=...
  --set motors.port=/dev/serial/by-id/...
  Run: servolink run graphs/stepper_ranging.yaml --target graphs/targets/stepper_board.yaml
       --mode realtime
remove: [pans, object, xyz, true_distance, readings, slow, show]
bind:
  rig:
    type: StereoCamera
    params:
      left_device: /dev/v4l/by-id/usb-LEFT-video-index0
      right_device: /dev/v4l/by-id/usb-RIGHT-video-index0
      resolution: [$width_px, $height_px]   # what the angle from pixels assumes
      fps: 10
  motors:
    type: StepperSerial
    params:
      port: /dev/ttyUSB0
      baud: 9600
      templates: [{cw: "a{steps}", ccw: "b{steps}"}, {cw: "c{steps}", ccw: "d{steps}"}]
      max_steps_per_tick: $max_steps
      aux_on: "x"
      aux_off: "y"
      safe_command: "y"
add:
  board_readings: {type: Mux, params: {count: 3}}
  board_slow: {type: RateTransition, rate: 0.5}
  board_show: {type: Print, params: {label: "distance m [steps+pixels, steps], buzzer", format: ".3f"}}
links:
  - buzzer.y -> motors.aux
  - distance.y -> board_readings.u1
  - distance_steps.y -> board_readings.u2
  - buzzer.y -> board_readings.u3
  - board_readings.y -> board_slow.in
  - board_slow.out -> board_show.u
