import numbers

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Selector(Block):
    """Pick elements of a vector: y = u[indices] (0-based, in the order given).

    With one index the output is that element, a scalar; with several it is a new
    numpy array. Indices may repeat. An index past the end of u at run time is an error
    naming the block.

        xy: {type: Selector, params: {indices: [0, 1]}}
    """

    inputs = (In("u", doc="the vector to pick from"),)
    outputs = (Out("y", doc="u[indices]"),)
    indices = Param("list", [0], items=Param("int", min=0), min_items=1,
                    doc="0-based element indices")

    def check(self):
        idx = self.indices
        if isinstance(idx, numbers.Integral) and not isinstance(idx, bool):
            idx = [idx]
        if (not isinstance(idx, (list, tuple)) or not idx or any(
                isinstance(i, bool) or not isinstance(i, numbers.Integral) or i < 0
                for i in idx)):
            raise self.error(f"{idx!r} is not a list of indices", param="indices",
                             hint="accepted: a non-empty list of 0-based integers >= 0, "
                                  "such as [0, 2]")
        self._one = int(idx[0]) if len(idx) == 1 else None
        self._many = np.array(idx, dtype=np.intp)

    def output(self, u):
        try:
            return u[self._many] if self._one is None else u[self._one]
        except (IndexError, TypeError):
            arr = np.asarray(u)
            if arr.ndim != 1 or int(self._many.max()) >= arr.shape[0]:
                raise self.error(f"index {int(self._many.max())} is out of range for an "
                                 f"input of shape {arr.shape}",
                                 hint="the input u must be a vector longer than every "
                                      "index in indices") from None
            return arr[self._many] if self._one is None else arr[self._one]
