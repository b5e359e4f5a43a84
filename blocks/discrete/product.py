import operator

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


def _div(a, b):
    try:
        return a / b
    except ZeroDivisionError:  # Python numbers raise; follow IEEE (and C) instead
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(np.float64(a) / np.float64(b))


def _inv(a):
    return _div(1.0, a)


_OPS = {"*": operator.mul, "/": _div}
_TWO = {  # the common two-input products, as single calls
    "**": operator.mul,
    "*/": _div,
    "/*": lambda a, b: _inv(a) * b,
    "//": lambda a, b: _div(_inv(a), b),
}


class Product(Block):
    """Multiply and divide inputs elementwise: y = u1 o2 u2 ... on un, one op per input.

    `ops` is a string of '*' and '/', one per input: "**" gives y = u1 * u2, "*/" gives
    y = u1 / u2. It is evaluated left to right starting from the first term, a leading
    '/' meaning 1/u1 ("/*" gives (1/u1) * u2). Works elementwise on vectors and arrays
    (no matrix product). Division by zero follows IEEE: +-inf or nan, never an exception.

        ratio: {type: Product, params: {ops: "*/"}}
    """

    outputs = (Out("y", doc="the product"),)
    ops = Param("str", "**", doc="one '*' or '/' per input u1..un, for example \"*/\"")

    def check(self):
        ops = self.ops
        if not ops or set(ops) - {"*", "/"}:
            raise self.error(f"{ops!r} is not a string of operations", param="ops",
                             hint="accepted: one '*' or '/' per input, such as \"**\" or \"*/\"")
        self._ports = tuple(In(f"u{i}", doc=f"factor {i} ({o})")
                            for i, o in enumerate(ops, start=1))
        if len(ops) == 1:
            self._fn = (lambda a: a) if ops == "*" else _inv
        elif len(ops) == 2:
            self._fn = _TWO[ops]
        elif len(ops) == 3:
            two, third = _TWO[ops[:2]], _OPS[ops[2]]
            self._fn = lambda a, b, c: third(two(a, b), c)
        else:
            self._fn = self._many
            self._first_inverse = ops[0] == "/"
            self._rest = tuple(_OPS[o] for o in ops[1:])

    def input_ports(self):
        return self._ports

    def _many(self, first, *rest):
        y = _inv(first) if self._first_inverse else first
        for op, u in zip(self._rest, rest):
            y = op(y, u)  # a new value each time: never modify an input in place
        return y

    def output(self, *u):
        return self._fn(*u)
