servolink: 1
rate: 0.1
blocks:
  a: {type: Step}
  show: {type: Print}
links:
  - a.y -> show.u, show.u
