from ..emitter import Emitter, c_double
from .c_math import np_clip, py_min_max


class DiscreteIntegratorEmitter(Emitter):
    """DiscreteIntegrator (forward/backward Euler, trapezoidal; limits; level reset), as
    the Python block: c1, c2, `limited` and the clipped initial x0 are derived (after
    tuning too); y of the output phase and the reset flag are work states. Scalar
    signals clip as Python's min(max()), vectors as numpy.clip."""


    def parameters(self):
        return [self.param("K"), self.param("upper_limit"), self.param("lower_limit"),
                self.param("initial")]

    def checks(self):
        """DiscreteIntegrator.check(): the limits in order."""
        P, L = self.param_ref, self.label
        return [(f"!({P('lower_limit')} > {P('upper_limit')})", "lower_limit",
                 f"{L('lower_limit')} <= {L('upper_limit')}")]

    def out_widths(self, in_widths):
        self.width = in_widths[0]
        if len(in_widths) > 1 and in_widths[1] != 1:
            raise self.unsupported("reset width", in_widths[1], "a scalar reset")
        n = self.param("initial").size
        if n not in (1, self.width) or (n > 1 and self.width == 1):
            raise self.unsupported("initial", self.param("initial").value,
                                   f"a number or {self.width} numbers")
        return [self.width]

    def _v(self, name, j):
        return self.var_ref(name, j) if self.width > 1 else self.var_ref(name)

    def _init(self, j):
        vector = self.param("initial").size > 1
        return self.param_ref("initial", j) if vector else self.param_ref("initial")

    def _clip(self, x):
        lo, hi = self.param_ref("lower_limit"), self.param_ref("upper_limit")
        return py_min_max(x, lo, hi) if self.width == 1 else np_clip(x, lo, hi)

    def states(self):
        w = self.width
        return [self.var("x", size=w), self.var("y", size=w), self.var("x0", size=w),
                self.var("rst"), self.var("c1"), self.var("c2"), self.var("limited")]

    def start(self):
        lines = []
        for j in range(self.width):
            x0 = self._clip(self._init(j))
            lines += [f"{self._v('x', j)} = {x0};", f"{self._v('y', j)} = {x0};"]
        return lines + [f"{self.var_ref('rst')} = 0.0;"]

    def derive(self):
        kt = f"({self.param_ref('K')} * {c_double(float(self.block.Ts))})"
        c1, c2 = {"forward_euler": ("0.0", kt), "backward_euler": (kt, "0.0"),
                  "trapezoidal": (f"{kt} / 2", f"{kt} / 2")}[self.block.method]
        lines = [f"{self.var_ref('c1')} = {c1};", f"{self.var_ref('c2')} = {c2};",
                 f"{self.var_ref('limited')} = ({self.param_ref('lower_limit')} > -INFINITY || "
                 f"{self.param_ref('upper_limit')} < INFINITY) ? 1.0 : 0.0;"]
        lines += [f"{self._v('x0', j)} = {self._clip(self._init(j))};"
                  for j in range(self.width)]
        return lines

    def output(self, ins, outs):
        u, y = ins[0], outs[0]
        reset = ins[1] if len(ins) > 1 else None
        fe = self.block.method == "forward_euler"
        body = []
        if reset is not None:
            body += [f"if ({reset} != 0.0) {{", f"    {self.var_ref('rst')} = 1.0;"]
            body += [f"    {y[j]} = {self._v('x0', j)};" for j in range(y.width)]
            body += ["} else {"]
        inner = [f"{self.var_ref('rst')} = 0.0;"]
        for j in range(y.width):
            x = self._v("x", j)
            expr = x if fe else f"{x} + {self.var_ref('c1')} * {u[j]}"
            inner += [f"{{ double t = {expr};",
                      f"  if ({self.var_ref('limited')} != 0.0) t = {self._clip('t')};",
                      f"  {self._v('y', j)} = t; {y[j]} = t; }}"]
        body += [f"    {x}" for x in inner] if reset is not None else inner
        if reset is not None:
            body.append("}")
        return body

    def update(self, ins, outs):
        u = ins[0]
        m = self.block.method
        lines = [f"if ({self.var_ref('rst')} != 0.0) {{"]
        lines += [f"    {self._v('x', j)} = {self._v('x0', j)};" for j in range(self.width)]
        lines.append("} else {")
        for j in range(self.width):
            if m == "backward_euler":
                lines.append(f"    {self._v('x', j)} = {self._v('y', j)};")
            else:
                lines += [f"    {{ double t = {self._v('y', j)} + {self.var_ref('c2')} * {u[j]};",
                          f"      if ({self.var_ref('limited')} != 0.0) t = {self._clip('t')};",
                          f"      {self._v('x', j)} = t; }}"]
        lines.append("}")
        return lines
