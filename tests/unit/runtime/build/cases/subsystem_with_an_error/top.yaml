servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale: {subsystem: scaler.yaml}
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
