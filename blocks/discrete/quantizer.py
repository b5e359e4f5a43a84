import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


def _round_half_away(x):
    """round(x), ties away from zero, exactly as C99 round() (no x + 0.5 rounding error:
    |x| - floor(|x|) is exact in binary floating point)."""
    if not math.isfinite(x):
        return x
    a = abs(x)
    r = float(math.floor(a))
    if a - r >= 0.5:
        r += 1.0
    return math.copysign(r, x)


def _round_half_away_array(x):
    a = np.abs(x)
    r = np.floor(a)
    r = np.where(a - r >= 0.5, r + 1.0, r)
    return np.copysign(r, x)


class Quantizer(Block):
    """Quantize the input to multiples of an interval q: y = q * round(u / q).

    `rounding`: half_away (default) rounds ties away from zero, as Simulink's Quantizer
    (MATLAB round) and C99 round(); half_even rounds ties to the even neighbour, as
    Python's round() and C99 nearbyint() in the default rounding mode. The operations are
    exactly u / q, then the rounding, then q * (rounded value), so generated C gives the
    same doubles. inf and nan pass through (inf * q keeps its sign). Elementwise on
    vectors and arrays.

        step: {type: Quantizer, params: {interval: 0.5}}
    """

    inputs = (In("u", doc="signal"),)
    outputs = (Out("y", doc="u rounded to a multiple of interval"),)
    interval = Param("float", 0.5, min=0.0, strict_min=True, tunable=True,
                     doc="quantization interval q (> 0)")
    rounding = Param("choice", "half_away", choices=("half_away", "half_even"),
                     doc="tie rule: half_away (C round, Simulink) or half_even (C nearbyint)")

    def check(self):
        if not math.isfinite(self.interval):
            raise self.error("interval must be finite", param="interval",
                             hint="give a positive number such as 0.5")

    def output(self, u):
        q = self.interval
        if isinstance(u, np.ndarray):
            x = u / q
            r = _round_half_away_array(x) if self.rounding == "half_away" else np.round(x)
            return q * r
        x = u / q
        if self.rounding == "half_away":
            return q * _round_half_away(x)
        return q * (float(round(x)) if math.isfinite(x) else x)
