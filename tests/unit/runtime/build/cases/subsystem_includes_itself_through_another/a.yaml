servolink: 1
name: a
inputs: [u]
outputs: [y]
blocks:
  to_b: {subsystem: b.yaml}
links:
  - u -> to_b.u
  - to_b.y -> y
