servolink: 1
rate: 0.1
links: []
