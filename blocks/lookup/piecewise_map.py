import math

import numpy as np

from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

Y_VARIABLES = ("x", "v")
BOX_FIELDS = ("u_min", "u_max", "v_min", "v_max")
# one segment's polynomial; plain lists of floats, since the segments' lengths differ
COEFFICIENTS = Param("list", items=Param("float"))


def horner(coefficients, t):
    """c[0], then y * t + c[i]: the order PiecewiseMapEmitter writes (MATH-3)."""
    y = coefficients[0]
    for c in coefficients[1:]:
        y = y * t + c
    return y


class PiecewiseMap(Block):
    """Image to robot coordinates, one pair of polynomials per segment of the work space.

    A visual servoing rig whose camera is not calibrated maps a centroid's column u and
    row v to the robot's X and Y per segment (the SCARA paper's Eq. 1 and 2, seed paper
    004): X = Px(u), Y = Py(X) (`y_variable: x`, the paper) or Y = Py(v) (`v`, for a rig
    whose rows lie along the robot's Y). Segment i (counting from 0) covers the box
    boxes[i] = [u_min, u_max, v_min, v_max], bounds included; the first segment whose box
    holds (u, v) is used, and `segment` says which (-1, with x = y = NaN, where none
    does, or an input is NaN). Coefficients are highest power first, as Polynomial, and
    evaluated by Horner's rule in the same order; each segment has its own degree.
    The coefficients are tunable; the number of segments and of each segment's
    coefficients are structural. Elementwise: u and v are scalars or vectors of n
    centroids (a scalar stands for every element). The C code exports the coefficients
    segment after segment (x_coefficients[1..]).

    Sample time: inherited. Feedthrough: u, v.

        to_robot: {type: PiecewiseMap, params: {
            boxes: [[0, 175, 0, 287], [176, 351, 0, 287]],
            x_coefficients: [[-2.8282904, 676.89183], [-2.81, 675.2]],
            y_coefficients: [[5.203e-4, -0.5636046, 604.126309], [5.1e-4, -0.56, 603.9]]}}
    """

    inputs = (In("u", doc="image column of the centroid(s), px"),
              In("v", doc="image row of the centroid(s), px"))
    outputs = (Out("x", doc="robot X, mm (NaN outside every segment)"),
               Out("y", doc="robot Y, mm (NaN outside every segment)"),
               Out("segment", dtype="int", doc="the segment used, from 0; -1 where none"))
    boxes = Param("matrix", [[0.0, 351.0, 0.0, 287.0]], units="px", allow_inf=True,
                  doc="one box per segment: [u_min, u_max, v_min, v_max], bounds included "
                      "(first box holding the point wins)")
    x_coefficients = Param("list", [[-2.8282904, 676.89183]], items=COEFFICIENTS,
                           min_items=1, tunable=True,
                           doc="per segment: X(u) in mm, highest power first (Eq. 1)")
    y_coefficients = Param("list", [[5.203e-4, -0.5636046, 604.126309]],
                           items=COEFFICIENTS, min_items=1, tunable=True,
                           doc="per segment: Y(x or v) in mm, highest power first (Eq. 2)")
    y_variable = Param("union", "x",
                       options=(Param("choice", choices=Y_VARIABLES),
                                Param("list", items=Param("choice", choices=Y_VARIABLES),
                                      min_items=1)),
                       doc="what Y is a polynomial in: x (the X just computed, Eq. 2) or v "
                           "(the row); one for every segment, or a list of one per segment")

    def check(self):
        boxes = self.boxes
        if boxes.shape[1] != len(BOX_FIELDS):
            raise self.error(f"a box has {boxes.shape[1]} values", param="boxes",
                             hint="give each segment's box as [u_min, u_max, v_min, v_max], "
                                  "such as [[0, 175, 0, 287], [176, 351, 0, 287]]")
        for i, (u_min, u_max, v_min, v_max) in enumerate(boxes.tolist()):
            for lo, hi, axis in ((u_min, u_max, "u"), (v_min, v_max, "v")):
                if lo > hi:
                    raise self.error(f"segment {i}: {axis}_min = {lo:g} is above "
                                     f"{axis}_max = {hi:g}", param="boxes",
                                     hint=f"give {axis}_min <= {axis}_max in each box "
                                          "[u_min, u_max, v_min, v_max]")
        count = boxes.shape[0]
        for name in ("x_coefficients", "y_coefficients"):
            lists = getattr(self, name)
            if len(lists) != count:
                raise self.error(f"{name} has {len(lists)} segment(s) for {count} box(es)",
                                 param=name, hint=f"give one list of coefficients per box "
                                                  f"({count})")
            for i, coefficients in enumerate(lists):
                if len(coefficients) == 0:
                    raise self.error(f"segment {i} has no coefficients", param=name,
                                     hint="give each segment one or more coefficients, "
                                          "highest power first, such as [-2.83, 676.9]")
        if isinstance(self.y_variable, list) and len(self.y_variable) != count:
            raise self.error(f"y_variable has {len(self.y_variable)} choice(s) for {count} "
                             "box(es)", param="y_variable",
                             hint=f"give one of x, v for every segment, or a list of {count}")
        sizes = getattr(self, "_sizes", None)
        if sizes is not None:
            for name, was in sizes.items():
                now = [len(c) for c in getattr(self, name)]
                if now != was:
                    raise self.error(f"{name} would change from {was} to {now} coefficients "
                                     "per segment while running", param=name,
                                     hint="the number of segments and of each segment's "
                                          "coefficients is structural: keep them, or restart")

    def segment_variables(self):
        """The variable each segment's Y is a polynomial in ('x' or 'v')."""
        if isinstance(self.y_variable, str):
            return [self.y_variable] * len(self.boxes)
        return list(self.y_variable)

    def start(self):
        self._sizes = {name: [len(c) for c in getattr(self, name)]
                       for name in ("x_coefficients", "y_coefficients")}
        self._boxes = [tuple(box) for box in self.boxes.tolist()]
        self._y_of_x = [var == "x" for var in self.segment_variables()]
        self.params_changed({"x_coefficients", "y_coefficients"})

    def params_changed(self, names):
        self._x = [[float(c) for c in seg] for seg in self.x_coefficients]
        self._y = [[float(c) for c in seg] for seg in self.y_coefficients]

    def map_point(self, u, v):
        """(x, y, segment) of one point, as the C code computes it."""
        for i, (u_min, u_max, v_min, v_max) in enumerate(self._boxes):
            if u >= u_min and u <= u_max and v >= v_min and v <= v_max:
                x = horner(self._x[i], u)
                return x, horner(self._y[i], x if self._y_of_x[i] else v), i
        return math.nan, math.nan, -1

    def output(self, u, v):
        if not isinstance(u, np.ndarray) and not isinstance(v, np.ndarray):
            return self.map_point(float(u), float(v))
        arrays = [np.asarray(u, dtype=float), np.asarray(v, dtype=float)]
        try:
            shape = np.broadcast_shapes(arrays[0].shape, arrays[1].shape)
        except ValueError:
            raise self.error(f"u has shape {arrays[0].shape} and v {arrays[1].shape}",
                             hint="give u and v of one shape (a scalar stands for every "
                                  "element)") from None
        columns = [np.broadcast_to(a, shape).ravel().tolist() for a in arrays]
        mapped = [self.map_point(a, b) for a, b in zip(*columns)]
        x = np.array([m[0] for m in mapped], dtype=float).reshape(shape)
        y = np.array([m[1] for m in mapped], dtype=float).reshape(shape)
        segment = np.array([m[2] for m in mapped], dtype=int).reshape(shape)
        return x, y, segment
