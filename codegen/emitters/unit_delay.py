from ..emitter import Emitter


class UnitDelayEmitter(Emitter):
    """y[k] = x; x <- u. The initial value is a fixed parameter."""


    def parameters(self):
        return [self.param("initial")]

    def states(self):
        return [self.var("x", size=self.cb_width)]

    def out_widths(self, in_widths):
        self.cb_width = in_widths[0]
        return [in_widths[0]]

    def start(self):
        if self.cb_width == 1:
            return [f"{self.var_ref('x')} = {self.param_ref('initial')};"]
        initial = self.param_ref("initial")
        return [f"{self.var_ref('x', j)} = {initial};" for j in range(self.cb_width)]

    def output(self, ins, outs):
        y = outs[0]
        if y.width == 1:
            return [f"{y} = {self.var_ref('x')};"]
        return [f"{y[j]} = {self.var_ref('x', j)};" for j in range(y.width)]

    def update(self, ins, outs):
        u = ins[0]
        if u.width == 1:
            return [f"{self.var_ref('x')} = {u};"]
        return [f"{self.var_ref('x', j)} = {u[j]};" for j in range(u.width)]
