# a comment first, so the version is on line 2
servolink: 2
rate: 0.1
blocks:
  src: {type: Step}
