servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: 2.0}}
  show: {type: Print}
  gain: {type: Gain, params: {k: 3.0}}
links:
  - src.y -> gain.u
  - gain.y -> show.u
