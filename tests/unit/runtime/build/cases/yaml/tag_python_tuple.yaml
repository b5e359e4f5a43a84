servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain:
    type: Gain
    params:
      k: !!python/tuple [1, 2]
