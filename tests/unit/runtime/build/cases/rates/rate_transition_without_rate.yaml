servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  rt: {type: RateTransition}
  show: {type: Print}
links:
  - src.y -> rt.in
  - rt.out -> show.u
