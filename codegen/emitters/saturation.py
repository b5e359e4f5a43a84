from ..emitter import Emitter
from .c_math import np_clip


class SaturationEmitter(Emitter):
    """Scalar: u < lower ? lower : u > upper ? upper : u (the Python tests, in order);
    vector: numpy.clip elementwise. lower and upper are tunable."""


    def parameters(self):
        return [self.param("lower"), self.param("upper")]

    def checks(self):
        """Saturation.check(): lower <= upper."""
        P, L = self.param_ref, self.label
        return [(f"!({P('lower')} > {P('upper')})", "lower", f"{L('lower')} <= {L('upper')}")]

    def output(self, ins, outs):
        u, y = ins[0], outs[0]
        lo, hi = self.param_ref("lower"), self.param_ref("upper")
        if u.width == 1:
            return [f"{y} = {u} < {lo} ? {lo} : ({u} > {hi} ? {hi} : {u});"]
        return [f"{y[j]} = {np_clip(u[j], lo, hi)};" for j in range(y.width)]
