from ..emitter import Emitter
from .c_math import el, widths_equal


class ProductEmitter(Emitter):
    """y = u1 o2 u2 ... left to right from the first term, a leading '/' being 1/u1;
    elementwise, IEEE division (as the Python block's fallback for a zero divisor)."""


    def out_widths(self, in_widths):
        return [widths_equal(self, in_widths, "input widths")]

    def output(self, ins, outs):
        ops = self.block.ops
        y = outs[0]
        lines = []
        for j in range(y.width):
            expr = el(ins[0], j) if ops[0] == "*" else f"(1.0 / {el(ins[0], j)})"
            for i, op in enumerate(ops[1:], start=1):
                expr = f"({expr} {op} {el(ins[i], j)})"
            lines.append(f"{y[j]} = {expr};")
        return lines
