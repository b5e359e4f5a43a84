from ..emitter import Emitter


class MovingAverageEmitter(Emitter):
    """Mean of the last `window` inputs, the Python block's ring buffer and running sum
    operation for operation, including the left-to-right re-sum of the buffer at each wrap."""


    def out_widths(self, in_widths):
        self.width = in_widths[0]
        return [self.width]

    def states(self):
        w, n = self.width, self.block.window
        return [self.var("buf", size=w * n), self.var("total", size=w),
                self.var("head"), self.var("filled")]

    def _buf(self, i, j):
        return self.var_ref("buf", i * self.width + j)

    def _total(self, j):
        return self.var_ref("total", j) if self.width > 1 else self.var_ref("total")

    def start(self):
        n, w = self.block.window, self.width
        lines = [f"{self.var_ref('buf', i)} = 0.0;" for i in range(n * w)] if n * w > 1 else \
            [f"{self.var_ref('buf')} = 0.0;"]
        lines += [f"{self._total(j)} = 0.0;" for j in range(w)]
        lines += [f"{self.var_ref('head')} = 0.0;", f"{self.var_ref('filled')} = 0.0;"]
        return lines

    def _buf_at_head(self, j):
        n, w = self.block.window, self.width
        if n * w == 1:
            return self.var_ref("buf")
        return f"{self.var_ref('buf')}[(int){self.var_ref('head')} * {w} + {j}]"

    def output(self, ins, outs):
        u, y = ins[0], outs[0]
        n = self.block.window
        lines = [f"if ({self.var_ref('filled')} == {n}.0) {{"]
        lines += [f"    {y[j]} = (({self._total(j)} - {self._buf_at_head(j)}) + {u[j]}) / "
                  f"{n}.0;" for j in range(y.width)]
        lines.append("} else {")
        lines += [f"    {y[j]} = ({self._total(j)} + {u[j]}) / ({self.var_ref('filled')} + 1.0);"
                  for j in range(y.width)]
        lines.append("}")
        return lines

    def _resum(self, j):
        n, w = self.block.window, self.width
        items = [self.var_ref("buf", i * w + j) if n * w > 1 else self.var_ref("buf")
                 for i in range(n)]
        lines = [f"double t = 0.0 + {items[0]};"]
        lines += [f"t = t + {x};" for x in items[1:]]
        lines.append(f"{self._total(j)} = t;")
        return ["{"] + [f"    {line}" for line in lines] + ["}"]

    def update(self, ins, outs):
        u = ins[0]
        n = self.block.window
        head, filled = self.var_ref("head"), self.var_ref("filled")
        lines = [f"if ({filled} == {n}.0) {{"]
        lines += [f"    {self._total(j)} = ({self._total(j)} - {self._buf_at_head(j)}) + "
                  f"{u[j]};" for j in range(u.width)]
        lines.append("} else {")
        lines += [f"    {self._total(j)} = {self._total(j)} + {u[j]};" for j in range(u.width)]
        lines += [f"    {filled} = {filled} + 1.0;", "}"]
        lines += [f"{self._buf_at_head(j)} = {u[j]};" for j in range(u.width)]
        lines += [f"{head} = {head} + 1.0;", f"if ({head} == {n}.0) {{", f"    {head} = 0.0;"]
        for j in range(u.width):
            lines += [f"    {line}" for line in self._resum(j)]
        lines.append("}")
        return lines
