servolink: 1
name: b
inputs: [u]
outputs: [y]
blocks:
  gain: {type: Gain}
  to_a:
    subsystem: a.yaml
links:
  - u -> gain.u
  - gain.y -> to_a.u
  - to_a.y -> y
