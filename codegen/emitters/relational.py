from ..emitter import Emitter
from .c_math import el, widths_equal


class RelationalEmitter(Emitter):
    """y = (a op b) as 1.0 or 0.0, elementwise; op is compiled in."""


    def out_widths(self, in_widths):
        return [widths_equal(self, in_widths, "input widths")]

    def output(self, ins, outs):
        op = self.block.op
        a, b, y = ins[0], ins[1], outs[0]
        return [f"{y[j]} = ({el(a, j)} {op} {el(b, j)}) ? 1.0 : 0.0;" for j in range(y.width)]
