from ..emitter import Emitter


class SumEmitter(Emitter):
    """y = s1 u1 s2 u2 ..., left to right, as the Python block evaluates it."""


    def output(self, ins, outs):
        signs = self.block.signs
        y = outs[0]
        lines = []
        for j in range(y.width):
            def at(i, j=j):
                return ins[i][j] if ins[i].width > 1 else str(ins[i])
            expr = at(0) if signs[0] == "+" else f"(-{at(0)})"
            for i, sign in enumerate(signs[1:], start=1):
                expr = f"({expr} {sign} {at(i)})"
            lines.append(f"{y[j]} = {expr};")
        return lines
