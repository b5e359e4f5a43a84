servolink: 1
rate: 0.1
blocks:
  count: {type: Counter}
  show: {type: Print}
links:
  - count.count -> show.u
