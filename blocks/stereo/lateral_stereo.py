import math

import numpy as np

from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

DISPARITIES = ("right_minus_left", "left_minus_right")


class LateralStereo(Block):
    """Height from a lateral stereo pair: Z = t0 + f * (1 - dx / (dx + d)) (the SCARA
    paper's Eq. 7, seed paper 004).

    Two parallel cameras, the right one's frame the left's shifted by dx along x (Eq. 3),
    see a point at height z0 at xI (left) and xD (right); with l the focal length:
        Eq. 4 and 5: x0 = xI (l - z0) / l and x0 + dx = (xD + dx) (l - z0) / l;
        subtracted: dx = (dx + xD - xI) (l - z0) / l, so z0 = l (1 - dx / (dx + xD - xI)),
    Eq. 6. Eq. 7 scales z0 to the robot's Z with f (which absorbs l) and shifts it by
    t0; `servolink fit` finds both from objects of known height (docs/fit.md). The paper's
    rig: dx = 103 px, t0 = -1946.6 mm, f = 3640.9 mm (Eq. 9).

    d is x_right - x_left (`disparity: right_minus_left`, the paper's xD - xI) or
    x_left - x_right (`left_minus_right`: a rig whose right camera sits at +baseline along
    the image's +u, where x_left > x_right). Z is clamped to [z_min, z_max] (the paper
    never commands below -220 mm: the table is at -249); where dx + d <= 0 (or an input is
    NaN) the model gives no height: z = NaN. `limited` is 1 where Z was clamped or is NaN.
    Elementwise: scalars or vectors of n objects (a scalar stands for every element).

    Sample time: inherited. Feedthrough: x_left, x_right.

        height: {type: LateralStereo, params: {dx_px: 103.0, t0: -1946.6, f: 3640.9}}
    """

    inputs = (In("x_left", doc="column of the object's centroid in the left image, px"),
              In("x_right", doc="column of the same object in the right image, px"))
    outputs = (Out("z", doc="the robot's Z for the object, mm (NaN: no height)"),
               Out("disparity", doc="d, px, as the disparity parameter defines it"),
               Out("limited", dtype="bool", doc="Z was clamped to [z_min, z_max] or is NaN"))
    dx_px = Param("float", 103.0, min=0.0, strict_min=True, units="px", tunable=True,
                  doc="dx, the distance between the cameras along the image's x (Eq. 6)")
    t0 = Param("float", -1946.6, units="mm", tunable=True,
               doc="T0, the zero adjust term (Eq. 7)")
    f = Param("float", 3640.9, units="mm", tunable=True,
              doc="F, the scale factor, focal length included (Eq. 7)")
    z_min = Param("float", -220.0, units="mm", tunable=True,
                  doc="lowest Z given out (the paper's -220: above the table at -249)")
    z_max = Param("float", 0.0, units="mm", tunable=True,
                  doc="highest Z given out (0: the top of the vertical axis)")
    disparity = Param("choice", "right_minus_left", choices=DISPARITIES,
                      doc="d = x_right - x_left (the paper's xD - xI) or x_left - x_right")

    def check(self):
        if self.z_min > self.z_max:
            raise self.error(f"z_min = {self.z_min:g} is above z_max = {self.z_max:g}",
                             param="z_min", hint="give z_min <= z_max")

    def start(self):
        self._right_minus_left = self.disparity == "right_minus_left"

    def height(self, x_left, x_right):
        """(z, d, limited) of one object, as the C code computes it."""
        d = x_right - x_left if self._right_minus_left else x_left - x_right
        dx = self.dx_px
        if not dx + d > 0:  # the lines of sight do not meet (or NaN)
            return math.nan, d, True
        z = self.t0 + self.f * (1.0 - dx / (dx + d))
        if z < self.z_min:
            return self.z_min, d, True
        if z > self.z_max:
            return self.z_max, d, True
        return z, d, False

    def output(self, x_left, x_right):
        if not isinstance(x_left, np.ndarray) and not isinstance(x_right, np.ndarray):
            return self.height(float(x_left), float(x_right))
        arrays = [np.asarray(x_left, dtype=float), np.asarray(x_right, dtype=float)]
        try:
            shape = np.broadcast_shapes(arrays[0].shape, arrays[1].shape)
        except ValueError:
            raise self.error(f"x_left has shape {arrays[0].shape} and x_right "
                             f"{arrays[1].shape}", hint="give x_left and x_right of one "
                             "shape (a scalar stands for every element)") from None
        columns = [np.broadcast_to(a, shape).ravel().tolist() for a in arrays]
        found = [self.height(a, b) for a, b in zip(*columns)]
        return (np.array([h[0] for h in found], dtype=float).reshape(shape),
                np.array([h[1] for h in found], dtype=float).reshape(shape),
                np.array([h[2] for h in found], dtype=bool).reshape(shape))
