import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Columns(Block):
    """Split a matrix into its columns: y1 = u[:, 0], ..., yk = u[:, k - 1].

    The inverse of Concatenate along columns: a list of blob centroids (n x 2) becomes
    the vectors u and v that elementwise blocks work on. u has `count` columns, or is
    empty (no detections: every output is an empty vector); a flat vector is one row.
    Outputs are views of u, never copies: they change with it. Sample time: inherited.
    Feedthrough: u. Python only, like Concatenate.

        uv: {type: Columns, params: {count: 2}}    # blobs.centroids -> uv.u; uv.y1: u
    """

    inputs = (In("u", "array", doc="an n x count matrix"),)
    count = Param("int", 2, min=1, max=1000, doc="number of columns, outputs y1..yk")

    def check(self):
        self._outs = tuple(Out(f"y{i}", "vector", doc=f"column {i}")
                           for i in range(1, self.count + 1))
        self._empty = tuple(np.zeros(0) for _ in range(self.count))

    def output_ports(self):
        return self._outs

    def output(self, u):
        m = np.asarray(u, dtype=float)
        if m.size == 0:
            return self._empty if self.count > 1 else self._empty[0]
        if m.ndim == 1:
            m = m.reshape(1, -1)
        if m.ndim != 2 or m.shape[1] != self.count:
            raise self.error(f"input u has shape {m.shape}, not n x {self.count}",
                             param="count", hint=f"count: {m.shape[-1]} for this input")
        if self.count == 1:
            return m[:, 0]
        return tuple(m[:, i] for i in range(self.count))
