import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class DiscreteTransferFunction(Block):
    """Discrete transfer function H(z) = num(z) / den(z), coefficients in descending
    powers of z (as Simulink's Discrete Transfer Fcn), zero initial state.

        H(z) = (b0 z^n + b1 z^(n-1) + ... + bn) / (a0 z^n + a1 z^(n-1) + ... + an)

    n = len(den) - 1. A shorter num is padded with leading zeros (num [0.5] over
    den [1, -0.5] is 0.5/(z - 0.5), i.e. y[k] = 0.5*y[k-1] + 0.5*u[k-1]). Both are
    divided by den[0]. Realised in direct form II transposed on scalars, with states
    z[0..n-1] (attribute `z`, zeros at start):

        y[k]      = b0*u[k] + z0[k]
        zi[k+1]   = b(i+1)*u[k] - a(i+1)*y[k] + z(i+1)[k]      (z(n)[k] = 0)

    H must be proper: len(num) <= len(den). Tuning num and den must keep the order, and
    cannot give a block without direct feedthrough a nonzero b0. H is in units of y per
    unit of u.

        filter: {type: DiscreteTransferFunction, params: {num: [0.5], den: [1, -0.5]}}
    """

    inputs = (In("u", kind="scalar", doc="input signal; direct feedthrough only when "
                                         "len(num) == len(den) and num[0] != 0"),)
    outputs = (Out("y", kind="scalar", doc="filtered signal"),)
    states = ("z",)

    num = Param("vector", [1.0], tunable=True, doc="numerator, descending powers of z")
    den = Param("vector", [1.0, 0.5], tunable=True,
                doc="denominator, descending powers of z, den[0] != 0")

    def check(self):
        if len(self.den) == 0:
            raise self.error("the denominator needs at least one coefficient", param="den",
                             hint="for example den: [1, -0.5]")
        if len(self.num) == 0:
            raise self.error("the numerator needs at least one coefficient", param="num",
                             hint="for example num: [0.5]")
        if self.den[0] == 0:
            raise self.error("the leading coefficient den[0] is 0", param="den",
                             hint="drop leading zeros; den[0] multiplies the highest "
                                  "power of z")
        if len(self.num) > len(self.den):
            raise self.error(
                f"improper transfer function: num has {len(self.num)} coefficients, "
                f"den only {len(self.den)} (the output would depend on future inputs)",
                param="num", hint="give len(num) <= len(den), padding den with trailing "
                                  "zeros (extra delays) if needed")

    def _direct(self):
        return len(self.num) == len(self.den) and self.num[0] != 0

    def feedthrough(self):
        return {"u": self._direct()}

    def _coefficients(self):
        n = len(self.den) - 1
        a0 = float(self.den[0])
        b = np.zeros(n + 1)
        b[n + 1 - len(self.num):] = self.num
        self._b = (b / a0).tolist()
        self._a = (np.asarray(self.den, dtype=float) / a0).tolist()
        self._b0 = self._b[0]
        self._n = n

    def start(self):
        self._coefficients()
        self._ft = self._direct()
        self.z = [0.0] * self._n
        self._y = 0.0

    def params_changed(self, names):
        self.check()
        if len(self.den) - 1 != self._n:
            raise self.error(f"the order changed from {self._n} to {len(self.den) - 1}",
                             param="den", hint="the number of states is structural; "
                                               "restart to change it")
        if self._direct() and not self._ft:
            raise self.error("num[0] became nonzero: the block would gain direct "
                             "feedthrough", param="num",
                             hint="feedthrough is structural; restart to change it")
        self._coefficients()

    def output(self, u):
        z = self.z
        y = self._b0 * u + z[0] if z else self._b0 * u
        self._y = y
        return y

    def update(self, u):
        n = self._n
        if not n:
            return
        b, a, z, y = self._b, self._a, self.z, self._y
        new = [b[i + 1] * u - a[i + 1] * y + z[i + 1] for i in range(n - 1)]
        new.append(b[n] * u - a[n] * y)
        self.z = new
