servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  x: {subsystem: a.yaml}
  show: {type: Print}
links:
  - src.y -> x.u
  - x.y -> show.u
