servolink_target: 1
description: >
  graphs/pan_servo_loop.yaml with a real hobby servo on an Arduino running an unmodified
  StandardFirmata: the controller's angle command, centred on 90 degrees, also drives the
  servo on pin 9, so the hardware follows the simulated loop (the plant model still
  closes it). Give your board's port on the command line:
  --set pan.port=/dev/serial/by-id/usb-Arduino...
  Run: servolink run graphs/pan_servo_loop.yaml --target graphs/targets/pan_servo_board.yaml
       --mode realtime
add:
  centre: {type: Constant, params: {value: 90.0}}
  to_servo: {type: Sum, params: {signs: "++"}}      # 0 degrees of pan = 90 on the servo
  pan:
    type: ServoSerial
    params: {port: /dev/ttyACM0, protocol: firmata, channel: 9, min_deg: 30.0,
             max_deg: 150.0, safe_angle_deg: 90.0}
links:
  - controller.angle_cmd_deg -> to_servo.u1
  - centre.y -> to_servo.u2
  - to_servo.y -> pan.angle_deg
