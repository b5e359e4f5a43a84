servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  show: {type: Print}
links:
  - show.u -> src.y
