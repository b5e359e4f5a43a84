servolink: 1
rate: 0.1
parameters:
  ok: 1
  not-ok: 2
blocks:
  src: {type: Step}
