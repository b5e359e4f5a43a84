servolink: 1
rate: 0.1
parameters:
  a: "$b + 1"
  b: "$a * 2"
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: $a}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
