servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  l: {subsystem: loop.yaml}
  show: {type: Print}
links:
  - src.y -> l.u
  - l.y -> show.u
