servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: 2.0}}
  show: {type: Print}
links:
  - gain.y -> show.u
