servolink: 1
name: scaler
inputs: [u]
outputs: [y]
parameters:
  gain: 2.0
blocks:
  g: {type: Gain, params: {k: $gain}}
links:
  - u -> g.u
  - g.y -> y
