"""Control: PID, integrators, transfer functions and state-space systems."""
