from ..emitter import Emitter


class SwitchEmitter(Emitter):
    """y = criterion(ctrl) ? on_true : on_false; threshold tunable, criterion compiled."""


    def parameters(self):
        # criterion nonzero never reads the threshold: not a parameter then
        return [] if self.block.criterion == "nonzero" else [self.param("threshold")]

    def out_widths(self, in_widths):
        if in_widths[1] != 1:
            raise self.unsupported("ctrl width", in_widths[1], "a scalar ctrl")
        if in_widths[0] != in_widths[2]:
            raise self.unsupported("data widths", [in_widths[0], in_widths[2]],
                                   "on_true and on_false of one width")
        return [in_widths[0]]

    def output(self, ins, outs):
        on_true, ctrl, on_false = ins
        y = outs[0]
        crit = self.block.criterion
        threshold = self.param_ref("threshold")
        test = f"{ctrl} != 0.0" if crit == "nonzero" else f"{ctrl} {crit} {threshold}"
        lines = [f"if ({test}) {{"]
        lines += [f"    {y[j]} = {on_true[j]};" for j in range(y.width)]
        lines.append("} else {")
        lines += [f"    {y[j]} = {on_false[j]};" for j in range(y.width)]
        lines.append("}")
        return lines
