servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  limit:
    type: Saturation
    params:
      lower: -1
      uper: 1
  show: {type: Print}
links:
  - src.y -> limit.u
  - limit.y -> show.u
