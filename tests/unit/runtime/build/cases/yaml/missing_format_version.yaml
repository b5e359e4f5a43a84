rate: 0.1
blocks:
  src: {type: Step}
