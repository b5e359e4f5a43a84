servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: 2.0, k: 3.0}}
