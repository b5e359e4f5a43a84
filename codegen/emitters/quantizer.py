from ..emitter import Emitter


class QuantizerEmitter(Emitter):
    """y = q * round(u / q): C99 round() ties away from zero exactly as the block's
    half_away rule; nearbyint() (round to nearest even in the default rounding mode) is
    Python's round() for half_even."""


    def parameters(self):
        return [self.param("interval")]

    def output(self, ins, outs):
        u, y = ins[0], outs[0]
        rounding = "round" if self.block.rounding == "half_away" else "nearbyint"
        q = self.param_ref("interval")
        return [f"{y[j]} = {q} * {rounding}({u[j]} / {q});"
                for j in range(y.width)]
