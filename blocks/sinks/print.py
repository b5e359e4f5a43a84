import numbers

import numpy as np
from servolink.runtime.api.block import Block, In
from servolink.runtime.api.formatting import check_spec
from servolink.runtime.api.params import Param


class Print(Block):
    """Print the input each sample hit: `t=<time> <label> = <value>` on stdout.

    time is the exact simulation time in seconds (shortest repr, e.g. 0.3). `format` is a
    Python format spec (".4f", "8.3e", "+.2g"...) applied to a scalar, and to each element
    of a float array; empty prints str(value). For debugging: printing is slow, keep it
    off fast rates.

        show: {type: Print, params: {label: error, format: ".4f"}}
    """

    inputs = (In("u", doc="the value to print"),)
    label = Param("str", None, doc="name printed before the value (default: the block path)")
    format = Param("str", "", doc="format spec for numbers, such as \".4f\"")

    def check(self):
        check_spec(self.format, param="format")

    def start(self):
        self._label = self.path if self.label is None else self.label

    def _text(self, u):
        spec = self.format
        if not spec:
            return str(u)
        if isinstance(u, numbers.Number):
            return format(u, spec)
        if isinstance(u, np.ndarray) and u.dtype.kind == "f":
            return np.array2string(u, formatter={"float_kind": lambda x: format(x, spec)})
        return str(u)

    def output(self, u):
        print(f"t={self.time!r} {self._label} = {self._text(u)}")
