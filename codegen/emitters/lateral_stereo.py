"""LateralStereo's C: the disparity, the lateral model's height and its clamp of
blocks/stereo/lateral_stereo.py, operation for operation."""
from __future__ import annotations

from ..emitter import Emitter
from .c_math import el, widths_equal


class LateralStereoEmitter(Emitter):
    """Per element: d, then NaN where !(dx + d > 0), else Z = t0 + f * (1 - dx / (dx + d))
    clamped to [z_min, z_max] (the block's tests, in order); limited 1.0 or 0.0. Every
    number is tunable; the disparity's sign is compiled in."""

    def parameters(self):
        return [self.param(name) for name in ("dx_px", "t0", "f", "z_min", "z_max")]

    def checks(self):
        """LateralStereo.check(): z_min <= z_max."""
        P, L = self.param_ref, self.label
        return [(f"!({P('z_min')} > {P('z_max')})", "z_min", f"{L('z_min')} <= {L('z_max')}")]

    def out_widths(self, in_widths):
        width = widths_equal(self, in_widths, "x_left and x_right widths")
        return [width, width, width]

    def output(self, ins, outs):
        left, right = ins
        z_out, d_out, limited_out = outs
        P = self.param_ref
        d = "xr - xl" if self.block.disparity == "right_minus_left" else "xl - xr"
        lines = []
        for j in range(z_out.width):
            body = [f"const double xl = {el(left, j)}, xr = {el(right, j)};",
                    f"const double d = {d}, dx = {P('dx_px')};",
                    "double z, limited = 1.0;",
                    "if (!(dx + d > 0.0)) {",
                    "    z = NAN;",
                    "} else {",
                    f"    z = {P('t0')} + {P('f')} * (1.0 - dx / (dx + d));",
                    f"    if (z < {P('z_min')}) {{",
                    f"        z = {P('z_min')};",
                    f"    }} else if (z > {P('z_max')}) {{",
                    f"        z = {P('z_max')};",
                    "    } else {",
                    "        limited = 0.0;",
                    "    }",
                    "}",
                    f"{z_out[j]} = z;", f"{d_out[j]} = d;", f"{limited_out[j]} = limited;"]
            lines += ["{"] + [f"    {line}" for line in body] + ["}"]
        return lines
