servolink: 1
blocks:
	src: {type: Step}
