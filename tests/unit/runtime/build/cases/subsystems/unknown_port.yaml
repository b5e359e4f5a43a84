servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale: {subsystem: sub/scaler.yaml}
  show: {type: Print}
links:
  - src.y -> scale.uu
  - scale.y -> show.u
