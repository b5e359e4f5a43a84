servolink: 1
rate: 0.5
blocks:
  src: {type: Step}
  slow: {type: RateTransition, rate: 2147483648}
  show: {type: Print}
links:
  - src.y -> slow.in
  - slow.out -> show.u
