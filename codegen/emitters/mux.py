from ..emitter import Emitter


class MuxEmitter(Emitter):
    """y = [u1, u2, ...], vectors spliced in whole."""


    def out_widths(self, in_widths):
        return [sum(in_widths)]

    def output(self, ins, outs):
        y = outs[0]
        lines, n = [], 0
        for u in ins:
            for j in range(u.width):
                lines.append(f"{y[n]} = {u[j]};")
                n += 1
        return lines
