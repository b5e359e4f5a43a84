from servolink.runtime.api.errors import GraphError

from ..emitter import Emitter


class SelectorEmitter(Emitter):
    """y = u[indices], 0-based, in the order given (a scalar for one index)."""


    def _indices(self):
        idx = self.block.indices
        return [int(idx)] if isinstance(idx, int) else [int(i) for i in idx]

    def out_widths(self, in_widths):
        idx = self._indices()
        if max(idx) >= in_widths[0]:
            raise GraphError(f"index {max(idx)} is out of range for an input of "
                             f"{in_widths[0]} element(s)", path=self.cb.path,
                             hint="the input u must be a vector longer than every index "
                                  "in indices")
        return [len(idx)]

    def output(self, ins, outs):
        u, y = ins[0], outs[0]
        return [f"{y[j]} = {u[i]};" for j, i in enumerate(self._indices())]
