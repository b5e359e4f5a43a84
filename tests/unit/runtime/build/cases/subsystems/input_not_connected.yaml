servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale: {subsystem: sub/scaler.yaml}
  show: {type: Print}
links:
  - scale.y -> show.u
