import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Concatenate(Block):
    """Join inputs into one matrix (Simulink's Matrix Concatenate, two-dimensional).

    along: columns puts the inputs side by side: each input is a column vector of n
    elements (a scalar is one element), or an n x k matrix (k columns), and all have the
    same n; y is n x (the columns' sum). along: rows stacks them: each is a row of m
    elements or an r x m matrix, y is (the rows' sum) x m. Empty inputs give an empty
    matrix of the right width: four empty per-object vectors make a 0 x 4 list of poses.
    The output is a new float array every tick; inputs of different lengths are an error
    naming the block and the lengths. Sample time: inherited. Feedthrough: all inputs.
    Python only (the C export has fixed-size signals, not lists of detections).

        poses: {type: Concatenate, params: {count: 4}}   # [x, y, z, roll] per object
    """

    outputs = (Out("y", "array", doc="the inputs joined into one matrix"),)
    count = Param("int", 2, min=1, max=1000, doc="number of inputs u1..un")
    along = Param("choice", "columns", choices=("columns", "rows"),
                  doc="columns: side by side (same number of rows); rows: stacked")

    def check(self):
        self._ports = tuple(In(f"u{i}", doc=f"part {i}") for i in range(1, self.count + 1))

    def input_ports(self):
        return self._ports

    def output(self, *u):
        side = self.along == "columns"
        parts = []
        for port, value in zip(self._ports, u):
            part = np.asarray(value, dtype=float)
            if part.ndim > 2:
                raise self.error(f"input {port.name} has shape {part.shape}",
                                 hint="scalars, vectors and matrices only")
            if part.ndim < 2:
                part = part.reshape(-1, 1) if side else part.reshape(1, -1)
            parts.append(part)
        axis = 1 if side else 0
        lengths = {p.shape[1 - axis] for p in parts}
        if len(lengths) > 1:
            what = "rows" if side else "columns"
            raise self.error(f"the inputs have {sorted(lengths)} {what}",
                             hint=f"every input needs the same number of {what}")
        return np.concatenate(parts, axis=axis)
