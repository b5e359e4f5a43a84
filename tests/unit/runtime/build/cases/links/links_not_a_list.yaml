servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
links: src.y -> show.u
