from servolink.runtime.api.errors import GraphError

from ..emitter import Emitter


class DemuxEmitter(Emitter):
    """y_i = u[i - 1]; the input width must equal count (checked at generation, as the
    Python block checks it at run time)."""


    def out_widths(self, in_widths):
        count = self.block.count
        if in_widths[0] != count:
            raise GraphError(f"input u has {in_widths[0]} element(s), expected {count}",
                             path=self.cb.path,
                             hint="set count to the length of the vector driving u")
        return [1] * count

    def output(self, ins, outs):
        u = ins[0]
        return [f"{y} = {u[i]};" for i, y in enumerate(outs)]
