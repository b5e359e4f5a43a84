servolink: true
blocks:
  src: {type: Step}
