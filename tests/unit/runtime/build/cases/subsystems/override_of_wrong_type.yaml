servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale:
    subsystem: sub/scaler.yaml
    params: {gain: "lots"}
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
