"""Visual servoing control laws: image-based (IBVS) and position-based (PBVS), after
ViSP's vpServo: a camera twist from the error between current and desired features."""
