servolink: 1
rate: 0.1
blocks:
  a: {type: Step}
  b: {type: Sine}
  show: {type: Print}
links:
  - a.y -> show.u
  - b.y -> show.u
