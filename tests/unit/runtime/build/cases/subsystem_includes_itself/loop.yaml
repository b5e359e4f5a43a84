servolink: 1
name: loop
inputs: [u]
outputs: [y]
blocks:
  inner: {subsystem: loop.yaml}
links:
  - u -> inner.u
  - inner.y -> y
