servolink: 1
rate: 0.1
blocks:
  a: {type: Step}
  b: {type: Step}
  cmp: {type: Relational, params: {op: "=<"}}
  show: {type: Print}
links:
  - a.y -> cmp.a
  - b.y -> cmp.b
  - cmp.y -> show.u
