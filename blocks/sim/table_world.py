import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from .scara_plant import wrap_deg

# At roll r the jaws close along (JAW_ZERO_DEG - r) deg ccw from +X: the wrist's zero is
# 18 deg off the X axis, which is what makes the paper's Eq. 10 (r = -theta + 18) hold.
JAW_ZERO_DEG = 18.0

# The columns of the `objects` signal (SHARED CONVENTIONS of issue 17).
COLUMNS = ("x_mm", "y_mm", "z_top_mm", "height_mm", "length_mm", "width_mm", "yaw_deg",
           "held")
X, Y, Z_TOP, HEIGHT, LENGTH, WIDTH, YAW, HELD = range(len(COLUMNS))

# The codes of the `states` output.
UNTOUCHED = 0       # on the table where it started, never gripped
IN_GRIPPER = 1      # in the gripper
PLACED = 2          # released after having been held
GRASP_FAILED = -1   # never gripped, and a closing over it gripped nothing

_SLACK = 1e-6  # mm: contact of two faces, touching footprints (rounding, not geometry)

_BOX = Param("record", fields={
    "center_mm": Param("vector", length=2, units="mm"),
    "size_mm": Param("vector", length=2, min=0.0, strict_min=True, units="mm"),
    "height_mm": Param("float", min=0.0, strict_min=True, units="mm"),
    "yaw_deg": Param("float", 0.0, units="deg")})


def fold_deg_180(angle: float) -> float:
    """The direction of a line (defined modulo 180 deg) in (-90, 90] deg."""
    return wrap_deg(angle, 180.0)


def grasp_roll_deg(yaw_deg: float) -> float:
    """The roll that grasps a box whose long side lies at yaw_deg: the jaws close across
    it, along the short side (yaw + 90), so r = 18 - (yaw + 90), folded to (-90, 90]."""
    return fold_deg_180(JAW_ZERO_DEG - (yaw_deg + 90.0))


def roll_error_deg(roll_deg: float, row) -> float:
    """How far roll turns the jaws from grasping the object of an objects row, in
    (-90, 90] deg (a box is the same turned half a turn); a square's either side grasps
    it, so its error is within (-45, 45]."""
    error = fold_deg_180(roll_deg - grasp_roll_deg(row[YAW]))
    if row[LENGTH] - row[WIDTH] <= _SLACK:
        error = math.fmod(error, 90.0)
        error += -90.0 if error > 45.0 else 90.0 if error <= -45.0 else 0.0
    return error


def footprint(row) -> np.ndarray:
    """The 4 x 2 corners of an object's footprint (an objects row)."""
    a = math.radians(row[YAW])
    along = np.array([math.cos(a), math.sin(a)]) * (row[LENGTH] / 2.0)
    across = np.array([-math.sin(a), math.cos(a)]) * (row[WIDTH] / 2.0)
    centre = np.array([row[X], row[Y]])
    return np.array([centre + along + across, centre - along + across,
                     centre - along - across, centre + along - across])


def footprints_overlap(first, second) -> bool:
    """Whether two footprints share an area (separating axes; touching edges do not)."""
    a, b = footprint(first), footprint(second)
    for corners in (a, b):
        for edge in (corners[1] - corners[0], corners[2] - corners[1]):
            axis = np.array([-edge[1], edge[0]]) / np.hypot(*edge)
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + _SLACK or pb.max() <= pa.min() + _SLACK:
                return False
    return True


class TableWorld(Block):
    """The boxes on the robot's table and what the gripper does to them: the ground truth
    of a pick-and-place run, as the `objects` signal the stereo render and the report read.

    Each object starts on the table (Z_top = table_z_mm + height) at its center_mm with
    its long side at yaw_deg (size_mm is [length, width], length >= width); footprints
    may not overlap. Each tick the world reads the robot's `pose` [X, Y, Z, roll] and
    `gripper` (closed when >= 0.5):
    - closing (open at the tick before, closed now) grips the object that is within all
      three tolerances: the tool's XY within grasp_xy_mm of its top-face centre, the
      jaws (closing along 18 - roll deg from +X) within grasp_roll_deg of its short side
      (of either side, for a square), and the tool tip grasp_depth_mm below its top face
      (not deeper than the object is tall); of several, the one with the highest top
      face. An object with another resting on it is not gripped. A closing that grips
      nothing counts in `grasps`, and the object nearest the tool whose footprint it is
      over (within grasp_xy_mm) gets state -1 unless it was gripped before.
    - a held object keeps its offset from the tool, turned with the tool: its centre
      moves with the tool and turns about it, and its yaw changes by minus the change
      of roll (roll is clockwise, yaw counterclockwise); its top stays at the grip height.
    - opening drops it where it is, keeping X, Y and yaw: it lands on the highest top
      face under its footprint that is not above its own bottom, or on the table.
    The defaults: grasp_xy_mm 10 (3.5 px of the paper's Eq. 1 scale, 2.83 mm per column:
    a parallel gripper closing across a box centres it across, and holds it off centre
    along its length by that much); grasp_roll_deg 10 (jaws turned further from the short
    side meet the box's corners, not its faces, and it twists out); grasp_depth_mm
    [5, 30] (jaws over less than 5 mm of the side slip off; 30 mm is the fingers' length:
    both assumed). The world has no collisions: the tool and carried boxes pass through
    boxes.
    Outputs are the state (feedthrough: none): a grip seen at tick k shows from k + 1.
    `objects` is n x 8, per row [X, Y, Z_top, height, length, width, yaw_deg, held]
    (mm, deg; held 1.0 in the gripper). `states` per object: 0 untouched, 1 held,
    2 placed (released after being held), -1 a grasp on it failed (never gripped).
    Sample time: inherited.

        world: {type: TableWorld, params: {objects: [{center_mm: [180, 520],
                size_mm: [60, 30], height_mm: 40, yaw_deg: 30}]}}
    """

    inputs = (In("pose", "vector", feedthrough=False,
                 doc="the tool's [X, Y, Z, roll] (mm, mm, mm, deg), the robot's pose"),
              In("gripper", "scalar", feedthrough=False, doc="1 closed, 0 open"))
    outputs = (Out("objects", "array",
                   doc="n x 8: [X, Y, Z_top, height, length, width, yaw_deg, held]"),
               Out("states", "vector", dtype="int",
                   doc="per object: 0 untouched, 1 held, 2 placed, -1 grasp failed"),
               Out("grasps", "scalar", dtype="int",
                   doc="closings of the gripper that gripped nothing"))
    states = ("table", "object_states", "missed", "was_closed", "hold")
    objects = Param("list", [{"center_mm": [180.0, 520.0], "size_mm": [60.0, 30.0],
                              "height_mm": 40.0, "yaw_deg": 0.0}], items=_BOX,
                    doc="the boxes: {center_mm: [X, Y], size_mm: [length, width], "
                        "height_mm, yaw_deg (of the long side, ccw from +X; default 0)}")
    table_z_mm = Param("float", -249.0, units="mm", doc="Z of the table surface")
    grasp_xy_mm = Param("float", 10.0, min=0.0, units="mm",
                        doc="largest distance from the tool to a top-face centre that grips")
    grasp_roll_deg = Param("float", 10.0, min=0.0, max=90.0, units="deg",
                           doc="largest angle between the jaws and the short side that grips")
    grasp_depth_mm = Param("pair", [5.0, 30.0], min=0.0, units="mm",
                           doc="[least, most] depth of the tool tip below the top face "
                               "that grips")

    def check(self):
        rows = self._initial_rows()
        for i, spec in enumerate(self.objects):
            length, width = spec["size_mm"]
            if length < width:
                raise self.error(f"item {i}: 'size_mm' is [{length:g}, {width:g}], "
                                 "shorter than it is wide", param="objects",
                                 hint="give size_mm as [length, width] with length >= "
                                      "width; yaw_deg is the long side's direction")
        for i in range(len(rows)):
            for j in range(i):
                if footprints_overlap(rows[i], rows[j]):
                    raise self.error(f"items {j} and {i} overlap on the table",
                                     param="objects",
                                     hint="move them apart: every object starts standing "
                                          "on the table")

    def _initial_rows(self) -> np.ndarray:
        default_yaw = _BOX.fields["yaw_deg"].default
        rows = np.zeros((len(self.objects), len(COLUMNS)))
        for i, spec in enumerate(self.objects):
            rows[i, [X, Y]] = spec["center_mm"]
            rows[i, HEIGHT] = spec["height_mm"]
            rows[i, Z_TOP] = self.table_z_mm + spec["height_mm"]
            rows[i, [LENGTH, WIDTH]] = spec["size_mm"]
            rows[i, YAW] = fold_deg_180(spec.get("yaw_deg", default_yaw))
        return rows

    def start(self):
        self.table = self._initial_rows()
        self.object_states = np.full(len(self.table), UNTOUCHED, dtype=np.int64)
        self.missed = 0
        self.was_closed = False
        self.hold = None  # (index, offset along the jaws, across, top above tool, yaw - heading)

    def output(self, pose, gripper):
        return self.table, self.object_states, self.missed

    def update(self, pose, gripper):
        tool = np.asarray(pose, dtype=float).ravel()
        if tool.size != 4 or not np.isfinite(tool).all():
            raise self.error(f"input 'pose' is {pose!r} at t = {self.time:g} s",
                             hint="pose is the robot's finite [X, Y, Z, roll]")
        closed = float(gripper) >= 0.5
        # New arrays each tick: the ones output before are shared with their readers.
        self.table = self.table.copy()
        self.object_states = self.object_states.copy()
        if self.hold is not None:
            self._carry(tool)
        if closed and not self.was_closed:
            self._close(tool)
        elif not closed and self.was_closed and self.hold is not None:
            self._drop()
        self.was_closed = closed

    # -- the gripper -------------------------------------------------------------------
    def _close(self, tool) -> None:
        candidates = [i for i in range(len(self.table)) if self._grips(i, tool)]
        if not candidates:
            self.missed += 1
            over = self._under_tool(tool)
            if over is not None and self.object_states[over] in (UNTOUCHED, GRASP_FAILED):
                self.object_states[over] = GRASP_FAILED
            return
        index = max(candidates, key=lambda i: (self.table[i, Z_TOP], -i))
        row = self.table[index]
        heading = math.radians(JAW_ZERO_DEG - tool[3])
        dx, dy = row[X] - tool[0], row[Y] - tool[1]
        along = dx * math.cos(heading) + dy * math.sin(heading)
        across = -dx * math.sin(heading) + dy * math.cos(heading)
        self.hold = (index, along, across, row[Z_TOP] - tool[2],
                     row[YAW] - math.degrees(heading))
        self.table[index, HELD] = 1.0
        self.object_states[index] = IN_GRIPPER

    def _grips(self, i: int, tool) -> bool:
        row = self.table[i]
        if math.hypot(tool[0] - row[X], tool[1] - row[Y]) > self.grasp_xy_mm:
            return False
        if abs(roll_error_deg(tool[3], row)) > self.grasp_roll_deg:
            return False
        depth = row[Z_TOP] - tool[2]
        least, most = self.grasp_depth_mm
        return least <= depth <= min(most, row[HEIGHT]) and not self._covered(i)

    def _covered(self, i: int) -> bool:
        row = self.table[i]
        return any(j != i and abs(other[Z_TOP] - other[HEIGHT] - row[Z_TOP]) <= _SLACK
                   and footprints_overlap(row, other) for j, other in enumerate(self.table))

    def _under_tool(self, tool) -> int | None:
        """The object nearest the tool whose footprint, grown by grasp_xy_mm, is under it."""
        best, best_distance = None, math.inf
        for i, row in enumerate(self.table):
            a = math.radians(row[YAW])
            dx, dy = tool[0] - row[X], tool[1] - row[Y]
            along = abs(dx * math.cos(a) + dy * math.sin(a)) - row[LENGTH] / 2.0
            across = abs(-dx * math.sin(a) + dy * math.cos(a)) - row[WIDTH] / 2.0
            outside = math.hypot(max(along, 0.0), max(across, 0.0))
            distance = math.hypot(dx, dy)
            if outside <= self.grasp_xy_mm and distance < best_distance:
                best, best_distance = i, distance
        return best

    def _carry(self, tool) -> None:
        index, along, across, above, yaw_offset = self.hold
        heading = math.radians(JAW_ZERO_DEG - tool[3])
        row = self.table[index]
        row[X] = tool[0] + along * math.cos(heading) - across * math.sin(heading)
        row[Y] = tool[1] + along * math.sin(heading) + across * math.cos(heading)
        row[Z_TOP] = tool[2] + above
        row[YAW] = fold_deg_180(math.degrees(heading) + yaw_offset)

    def _drop(self) -> None:
        index = self.hold[0]
        row = self.table[index]
        bottom = row[Z_TOP] - row[HEIGHT]
        support = self.table_z_mm
        for j, other in enumerate(self.table):
            if j != index and other[Z_TOP] <= bottom + _SLACK and \
                    footprints_overlap(row, other):
                support = max(support, other[Z_TOP])
        row[Z_TOP] = support + row[HEIGHT]
        row[HELD] = 0.0
        self.object_states[index] = PLACED
        self.hold = None
