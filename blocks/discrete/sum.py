import operator

from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

_OPS = {"+": operator.add, "-": operator.sub}
_TWO = {  # the common two-input sums, as single calls
    "++": operator.add,
    "+-": operator.sub,
    "-+": lambda a, b: -a + b,
    "--": lambda a, b: -a - b,
}


class Sum(Block):
    """Add and subtract inputs: y = s1*u1 s2 u2 ... sn un, one sign per input.

    `signs` is a string of '+' and '-', one per input: "+-" gives y = u1 - u2, "++-"
    gives y = u1 + u2 - u3. It is evaluated left to right starting from the first signed
    term ("-+" gives (-u1) + u2; a single "-" gives -u1). Works elementwise on vectors
    and arrays.

        error: {type: Sum, params: {signs: "+-"}}
    """

    outputs = (Out("y", doc="the signed sum"),)
    signs = Param("str", "++", doc="one '+' or '-' per input u1..un, for example \"+-\"")

    def check(self):
        signs = self.signs
        if not signs or set(signs) - {"+", "-"}:
            raise self.error(f"{signs!r} is not a string of signs", param="signs",
                             hint="accepted: one '+' or '-' per input, such as \"+-\" or \"++-\"")
        self._ports = tuple(In(f"u{i}", doc=f"term {i} ({s})")
                            for i, s in enumerate(signs, start=1))
        if len(signs) == 1:
            self._fn = (lambda a: a) if signs == "+" else operator.neg
        elif len(signs) == 2:
            self._fn = _TWO[signs]
        elif len(signs) == 3:
            two, third = _TWO[signs[:2]], _OPS[signs[2]]
            self._fn = lambda a, b, c: third(two(a, b), c)
        else:
            self._fn = self._many
            self._first_negative = signs[0] == "-"
            self._rest = tuple(_OPS[s] for s in signs[1:])

    def input_ports(self):
        return self._ports

    def _many(self, first, *rest):
        y = -first if self._first_negative else first
        for op, u in zip(self._rest, rest):
            y = op(y, u)  # a new value each time: never modify an input in place
        return y

    def output(self, *u):
        return self._fn(*u)
