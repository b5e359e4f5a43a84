import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Saturation(Block):
    """Limit the input to [lower, upper]: y = min(max(u, lower), upper).

    Works elementwise on vectors and arrays. lower > upper is an error.

        limit: {type: Saturation, params: {lower: -0.5, upper: 0.5}}
    """

    inputs = (In("u", doc="signal"),)
    outputs = (Out("y", doc="u clipped to [lower, upper]"),)
    lower = Param("float", -0.5, tunable=True, allow_inf=True, doc="lower limit (-inf: none)")
    upper = Param("float", 0.5, tunable=True, allow_inf=True, doc="upper limit (inf: none)")

    def check(self):
        if self.lower > self.upper:
            raise self.error(f"lower ({self.lower:g}) is greater than upper ({self.upper:g})",
                             param="lower", hint="give lower <= upper")

    def output(self, u):
        if isinstance(u, np.ndarray):
            return np.clip(u, self.lower, self.upper)
        if u < self.lower:
            return self.lower
        if u > self.upper:
            return self.upper
        return u
