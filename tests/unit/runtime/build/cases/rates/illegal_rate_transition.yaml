servolink: 1
blocks:
  step: {type: Step, rate: 0.1}
  gain: {type: Gain, rate: 1.0}
  show: {type: Print}
links:
  - step.y -> gain.u
  - gain.y -> show.u
