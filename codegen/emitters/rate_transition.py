from ..emitter import Emitter


class RateTransitionEmitter(Emitter):
    """Copy / ZOH / Buf: y = u (the C step runs the output at the block's output hit, in
    the task the compiler chose); 1/z: y = buffer, buffer <- u at the slow input hits,
    buffer starting at `initial` (a fixed parameter)."""


    def parameters(self):
        return [self.param("initial")] if self._delay else []

    @property
    def _delay(self):
        return self.block.mode == "delay"

    def out_widths(self, in_widths):
        self.width = in_widths[0]
        return [self.width]

    def states(self):
        return [self.var("buffer", size=self.width)] if self._delay else []

    def _init(self, j):
        p = self.param("initial")
        return self.param_ref("initial", j) if p.size > 1 else self.param_ref("initial")

    def start(self):
        if not self._delay:
            return []
        p = self.param("initial")
        if p.size not in (1, self.width):
            raise self.unsupported("initial", p.value, f"a number or {self.width} numbers")
        if self.width == 1:
            return [f"{self.var_ref('buffer')} = {self._init(0)};"]
        return [f"{self.var_ref('buffer', j)} = {self._init(j)};" for j in range(self.width)]

    def output(self, ins, outs):
        y = outs[0]
        if self._delay:
            if y.width == 1:
                return [f"{y} = {self.var_ref('buffer')};"]
            return [f"{y[j]} = {self.var_ref('buffer', j)};" for j in range(y.width)]
        u = ins[0]
        return [f"{y[j]} = {u[j]};" for j in range(y.width)]

    def update(self, ins, outs):
        if not self._delay:
            return []
        u = ins[0]
        if u.width == 1:
            return [f"{self.var_ref('buffer')} = {u};"]
        return [f"{self.var_ref('buffer', j)} = {u[j]};" for j in range(u.width)]
