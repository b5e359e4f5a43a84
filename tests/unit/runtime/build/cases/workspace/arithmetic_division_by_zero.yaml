servolink: 1
rate: 0.1
parameters:
  k: 2.0
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: "$k / 0"}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
