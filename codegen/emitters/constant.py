from ..emitter import Emitter


class ConstantEmitter(Emitter):
    """y = value (scalar or vector)."""


    def parameters(self):
        return [self.param("value")]

    def out_widths(self, in_widths):
        return [self.param("value").size]

    def output(self, ins, outs):
        y = outs[0]
        if y.width == 1:
            return [f"{y} = {self.param_ref('value')};"]
        return [f"{y[j]} = {self.param_ref('value', j)};" for j in range(y.width)]
