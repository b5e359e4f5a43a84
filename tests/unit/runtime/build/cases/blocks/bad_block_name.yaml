servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  2nd-gain: {type: Gain}
