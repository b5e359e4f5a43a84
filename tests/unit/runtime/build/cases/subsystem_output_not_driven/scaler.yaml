servolink: 1
name: scaler
inputs: [u]
outputs: [y, z]
blocks:
  g: {type: Gain}
links:
  - u -> g.u
  - g.y -> y
