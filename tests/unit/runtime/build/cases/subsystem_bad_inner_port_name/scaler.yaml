servolink: 1
name: scaler
inputs: [u]
outputs: [y]
blocks:
  g: {type: Gain}
links:
  - uu -> g.u
  - g.y -> y
