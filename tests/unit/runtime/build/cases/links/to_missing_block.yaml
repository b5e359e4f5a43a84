servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gain}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gian.y -> show.u
