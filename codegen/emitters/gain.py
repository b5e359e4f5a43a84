from ..emitter import Emitter


class GainEmitter(Emitter):
    """y = k * u (scalar k, elementwise)."""


    def parameters(self):
        if getattr(self.block.k, "ndim", 0):
            raise self.unsupported("k", self.block.k.tolist(), "a scalar gain")
        return [self.param("k")]

    def output(self, ins, outs):
        u, y = ins[0], outs[0]
        return [f"{y[j]} = {self.param_ref('k')} * {u[j]};" for j in range(y.width)]
