from ..emitter import Emitter


class DiscreteTransferFunctionEmitter(Emitter):
    """H(z) = num/den in direct form II transposed, as the Python block: the normalised
    coefficients b = pad(num)/den[0], a = den/den[0] are derived (num and den are tunable
    with their lengths fixed); the output y is a work state for the update."""


    def parameters(self):
        return [self.param("num"), self.param("den")]

    def checks(self):
        """DiscreteTransferFunction.check(): den[0] is not 0 (the lengths are fixed in the
        FMU, so the other rules of check() cannot be broken by a set)."""
        name = "den[1]" if self.param("den").size > 1 else "den"
        return [(f"{self._coef('den', 0)} != 0.0", "den",
                 f"{self.label(name)} (the leading coefficient) not 0")]

    def out_widths(self, in_widths):
        if in_widths[0] != 1:
            raise self.unsupported("u width", in_widths[0], "a scalar input")
        return [1]

    @property
    def _n(self):
        return len(self.block.den) - 1

    def _coef(self, name, j):
        return self.param_ref(name, j) if self.param(name).size > 1 else self.param_ref(name)

    def states(self):
        n = self._n
        out = [self.var("b", size=n + 1), self.var("a", size=n + 1), self.var("y")]
        return out + ([self.var("z", size=n)] if n else [])

    def _z(self, i):
        return self.var_ref("z", i) if self._n > 1 else self.var_ref("z")

    def _b(self, i):
        return self.var_ref("b", i) if self._n else self.var_ref("b")

    def _a(self, i):
        return self.var_ref("a", i) if self._n else self.var_ref("a")

    def start(self):
        return [f"{self._z(i)} = 0.0;" for i in range(self._n)] + [f"{self.var_ref('y')} = 0.0;"]

    def derive(self):
        n = self._n
        m = len(self.block.num)
        a0 = self._coef("den", 0)
        lines = [f"const double a0 = {a0};"]
        for i in range(n + 1):
            k = i - (n + 1 - m)
            num = self._coef("num", k) if k >= 0 else "0.0"
            lines.append(f"{self._b(i)} = {num} / a0;")
        lines += [f"{self._a(i)} = {self._coef('den', i)} / a0;" for i in range(n + 1)]
        return ["{"] + [f"    {x}" for x in lines] + ["}"]

    def output(self, ins, outs):
        u, y = ins[0], outs[0]
        expr = f"{self._b(0)} * {u} + {self._z(0)}" if self._n else f"{self._b(0)} * {u}"
        return [f"{self.var_ref('y')} = {expr};", f"{y} = {self.var_ref('y')};"]

    def update(self, ins, outs):
        n = self._n
        if not n:
            return []
        u, y = ins[0], self.var_ref("y")
        lines = []
        for i in range(n - 1):  # in place: z[i] reads z[i+1] before it is overwritten
            lines.append(f"{self._z(i)} = {self._b(i + 1)} * {u} - {self._a(i + 1)} * {y} + "
                         f"{self._z(i + 1)};")
        lines.append(f"{self._z(n - 1)} = {self._b(n)} * {u} - {self._a(n)} * {y};")
        return lines
