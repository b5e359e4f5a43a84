servolink: 1
name: scaler
inputs:
  - u
  - u
outputs: [y]
blocks:
  g: {type: Gain}
