import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Mux(Block):
    """Concatenate inputs into one vector: y = [u1, u2, ..., un] as a float array.

    Each input is a scalar or a vector; vectors are spliced in whole, so Mux of 1.0 and
    [2, 3] is [1, 2, 3]. The output is a new numpy float array every tick. An input with
    more than one dimension is an error.

        pose: {type: Mux, params: {count: 3}}
    """

    outputs = (Out("y", "vector", doc="the inputs concatenated"),)
    count = Param("int", 2, min=1, max=1000, doc="number of inputs u1..un")

    def check(self):
        self._ports = tuple(In(f"u{i}", doc=f"element(s) {i}")
                            for i in range(1, self.count + 1))

    def input_ports(self):
        return self._ports

    def output(self, *u):
        try:
            y = np.array(u, dtype=float)  # the common case: all scalars
            if y.ndim == 1:
                return y
        except (ValueError, TypeError):
            pass
        parts = [np.asarray(x, dtype=float) for x in u]
        for name, part in zip(self._ports, parts):
            if part.ndim > 1:
                raise self.error(f"input {name.name} has shape {part.shape}",
                                 hint="Mux takes scalars and vectors only")
        return np.concatenate([np.atleast_1d(p) for p in parts])
