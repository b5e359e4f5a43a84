servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain:
    params: {k: 2.0}
    type: Gian
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
