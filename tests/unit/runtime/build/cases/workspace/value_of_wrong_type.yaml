servolink: 1
rate: 0.1
parameters:
  gain_k: many
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: $gain_k}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
