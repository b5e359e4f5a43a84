servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  again: {subsystem: including_itself.yaml}
