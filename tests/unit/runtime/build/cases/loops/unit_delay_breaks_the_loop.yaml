servolink: 1
rate: 0.1
blocks:
  ref: {type: Step}
  sum: {type: Sum, params: {signs: "+-"}}
  gain: {type: Gain, params: {k: 0.5}}
  delay: {type: UnitDelay}
  show: {type: Print}
links:
  - ref.y -> sum.u1
  - sum.y -> gain.u, show.u
  - gain.y -> delay.u
  - delay.y -> sum.u2
