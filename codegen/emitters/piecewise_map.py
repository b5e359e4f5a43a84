"""PiecewiseMap's C: the segment search and Horner's rule of
blocks/lookup/piecewise_map.py, operation for operation."""
from __future__ import annotations

from ..emitter import CParam, Emitter
from .c_math import el, widths_equal

BOX_SIZE = 4  # [u_min, u_max, v_min, v_max], one row per segment, row-major in C


class PiecewiseMapEmitter(Emitter):
    """Per element: the first segment whose box holds (u, v) (bounds included), then
    X = Horner(x_coefficients[i], u) and Y = Horner(y_coefficients[i], X or v), or NaN and
    segment -1. The boxes are fixed parameters (row-major); each coefficient list is one C
    array, segment after segment, tunable element by element (x_coefficients[1..])."""

    def parameters(self):
        return [self.param("boxes"), self._flat("x_coefficients"),
                self._flat("y_coefficients")]

    def _flat(self, name: str) -> CParam:
        """A list of per-segment vectors as one C parameter, the segments in order
        (Emitter.param flattens regular arrays only; each segment has its own degree)."""
        decl = self.block.params[name]
        values = [float(c) for segment in getattr(self.block, name) for c in segment]
        return CParam(name=self.label(name), c_name=f"{self.prefix}{name}",
                      value=values if len(values) > 1 else values[0], tunable=decl.tunable,
                      units=decl.units, doc=decl.doc, accepted=decl.accepted(self.block))

    def _coefficient(self, name: str, index: int) -> str:
        total = sum(len(segment) for segment in getattr(self.block, name))
        return self.param_ref(name, index) if total > 1 else self.param_ref(name)

    def checks(self):
        """PiecewiseMap.check(): u_min <= u_max and v_min <= v_max in every box."""
        P, L = self.param_ref, self.label
        rules = []
        for i in range(len(self.block.boxes)):
            for lo, hi, axis in ((0, 1, "u"), (2, 3, "v")):
                a, b = BOX_SIZE * i + lo, BOX_SIZE * i + hi
                rules.append((f"!({P('boxes', a)} > {P('boxes', b)})", "boxes",
                              f"{L(f'boxes[{a + 1}]')} <= {L(f'boxes[{b + 1}]')} (segment "
                              f"{i}: {axis}_min <= {axis}_max)"))
        return rules

    def out_widths(self, in_widths):
        width = widths_equal(self, in_widths, "u and v widths")
        return [width, width, width]

    def _horner(self, name: str, offset: int, size: int, t: str) -> str:
        y = self._coefficient(name, offset)
        for k in range(1, size):
            y = f"(({y} * {t}) + {self._coefficient(name, offset + k)})"
        return y

    def output(self, ins, outs):
        u, v = ins
        x_out, y_out, s_out = outs
        box = self.param_ref
        variables = self.block.segment_variables()
        x_sizes = [len(c) for c in self.block.x_coefficients]
        y_sizes = [len(c) for c in self.block.y_coefficients]
        lines = []
        for j in range(x_out.width):
            body = [f"const double u = {el(u, j)}, v = {el(v, j)};",
                    "double x = NAN, y = NAN, segment = -1.0;"]
            x_at = y_at = 0
            for i in range(len(self.block.boxes)):
                b = [box("boxes", BOX_SIZE * i + k) for k in range(BOX_SIZE)]
                inside = f"u >= {b[0]} && u <= {b[1]} && v >= {b[2]} && v <= {b[3]}"
                t = "x" if variables[i] == "x" else "v"
                body += [f"{'if' if i == 0 else '} else if'} ({inside}) {{",
                         f"    x = {self._horner('x_coefficients', x_at, x_sizes[i], 'u')};",
                         f"    y = {self._horner('y_coefficients', y_at, y_sizes[i], t)};",
                         f"    segment = {float(i)!r};"]
                x_at += x_sizes[i]
                y_at += y_sizes[i]
            body += ["}", f"{x_out[j]} = x;", f"{y_out[j]} = y;", f"{s_out[j]} = segment;"]
            lines += ["{"] + [f"    {line}" for line in body] + ["}"]
        return lines
