servolink: 1
rate: 0.1
base: &base {type: Gain}
blocks:
  gain:
    <<: *base
