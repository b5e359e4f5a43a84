servolink: 1
rate: 0.1
blocks:
  scale: {subsystem: scaler.yaml}
