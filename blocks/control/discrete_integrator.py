import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

METHODS = ("forward_euler", "backward_euler", "trapezoidal")


def _clip(value, lo, hi):
    if isinstance(value, np.ndarray):
        return np.clip(value, lo, hi)
    return min(max(value, lo), hi)


class DiscreteIntegrator(Block):
    """Discrete-time integrator y = K * integral of u dt, with a saturated state and a
    level reset (after Simulink's Discrete-Time Integrator, state initial condition).

    With x the state, T = Ts and clip() the limits [lower_limit, upper_limit]:

        forward_euler:  K*T/(z-1)         y[k] = clip(x[k])
                                          x[k+1] = clip(y[k] + K*T*u[k])
        backward_euler: K*T*z/(z-1)       y[k] = clip(x[k] + K*T*u[k])
                                          x[k+1] = y[k]
        trapezoidal:    K*T/2*(z+1)/(z-1) y[k] = clip(x[k] + K*T/2*u[k])
                                          x[k+1] = clip(y[k] + K*T/2*u[k])

    x[0] = initial. On a constant u = 1 with K = 1, initial 0: forward_euler gives
    0, T, 2T, ...; backward_euler T, 2T, ...; trapezoidal T/2, 3T/2, ...

    Reset (level): while `reset` is nonzero the output is clip(initial) and the state is
    held at clip(initial); integration resumes at the first sample with reset == 0
    (whose output, for BE/TR, already includes that sample's K*T*u or K*T/2*u).

        integ: {type: DiscreteIntegrator, params: {K: 1.0, method: backward_euler}}
    """

    inputs = (
        In("u", doc="signal to integrate, a number or an array (elementwise); no direct "
                    "feedthrough with forward_euler"),
        In("reset", kind="scalar", optional=True, default=0.0,
           doc="level reset: nonzero holds the state at initial; direct feedthrough"),
    )
    outputs = (Out("y", doc="K times the integral of u"),)
    states = ("x",)

    K = Param("float", 1.0, tunable=True,
              doc="integrator gain, units of y per (units of u * s)")
    method = Param("choice", "forward_euler", choices=METHODS, doc="integration method")
    initial = Param("numeric", 0.0, doc="initial state, a number or an array matching u "
                                        "(also the value after a reset)")
    upper_limit = Param("float", math.inf, tunable=True,
                        doc="upper saturation limit of the state and the output")
    lower_limit = Param("float", -math.inf, tunable=True,
                        doc="lower saturation limit of the state and the output "
                            "(<= upper_limit)")

    def check(self):
        if self.lower_limit > self.upper_limit:
            raise self.error(
                f"lower_limit {self.lower_limit:g} is above upper_limit {self.upper_limit:g}",
                param="lower_limit", hint="give lower_limit <= upper_limit")

    def feedthrough(self):
        return {"u": self.method != "forward_euler", "reset": True}

    def _coefficients(self):
        kt = self.K * self.Ts
        self._c1, self._c2 = {"forward_euler": (0.0, kt), "backward_euler": (kt, 0.0),
                              "trapezoidal": (kt / 2, kt / 2)}[self.method]
        self._limited = self.lower_limit > -math.inf or self.upper_limit < math.inf
        self._x0 = _clip(self.initial, self.lower_limit, self.upper_limit)

    def start(self):
        self._coefficients()
        self._fe = self.method == "forward_euler"
        self._be = self.method == "backward_euler"
        self.x = self._x0
        self._y = self._x0
        self._rst = False

    def params_changed(self, names):
        self.check()
        self._coefficients()

    def output(self, u, reset):
        if reset != 0:
            self._rst = True
            return self._x0
        self._rst = False
        y = self.x if self._fe else self.x + self._c1 * u
        if self._limited:
            y = _clip(y, self.lower_limit, self.upper_limit)
        self._y = y
        return y

    def update(self, u, reset):
        if self._rst:
            self.x = self._x0
            return
        if self._be:
            self.x = self._y
            return
        x = self._y + self._c2 * u
        if self._limited:
            x = _clip(x, self.lower_limit, self.upper_limit)
        self.x = x
