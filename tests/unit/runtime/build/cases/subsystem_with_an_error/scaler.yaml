servolink: 1
name: scaler
inputs: [u]
outputs: [y]
blocks:
  g: {type: Gian}
links:
  - u -> g.u
  - g.y -> y
