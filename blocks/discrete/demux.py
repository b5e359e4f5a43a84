import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Demux(Block):
    """Split a vector into scalars: y1 = u[0], ..., yn = u[n-1], each a float.

    The input must have exactly `count` elements (a scalar is accepted when count is 1);
    any other length at run time is an error naming the block.

        split: {type: Demux, params: {count: 3}}
    """

    inputs = (In("u", doc="vector of count elements"),)
    count = Param("int", 2, min=1, max=1000, doc="number of elements and of outputs y1..yn")

    def check(self):
        self._ports = tuple(Out(f"y{i}", "scalar", doc=f"u[{i - 1}]")
                            for i in range(1, self.count + 1))

    def output_ports(self):
        return self._ports

    def output(self, u):
        values = np.asarray(u, dtype=float)
        if values.size != self.count or values.ndim > 1:
            raise self.error(f"input u has shape {values.shape}, expected {self.count} "
                             f"element{'s' if self.count > 1 else ''}",
                             hint="set count to the length of the vector driving u")
        if self.count == 1:
            return values.item()
        return tuple(values.tolist())
