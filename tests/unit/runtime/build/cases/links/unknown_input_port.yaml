servolink: 1
rate: 0.1
blocks:
  a: {type: Step}
  b: {type: Step}
  err: {type: Sum, params: {signs: "+-"}}
  show: {type: Print}
links:
  - a.y -> err.u1
  - b.y -> err.u3
  - err.y -> show.u
