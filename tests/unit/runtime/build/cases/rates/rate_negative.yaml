servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain:
    type: Gain
    rate: -0.5
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
