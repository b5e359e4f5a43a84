import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

# The codes of the `fault` output.
FAULT_NONE = 0
FAULT_UNREACHABLE = 1     # X, Y outside the annulus the two links reach
FAULT_JOINT_LIMITS = 2    # reachable, but a joint would leave its range
FAULT_Z_RANGE = 3         # Z below z_min_mm (or above 0, the top of the axis)
FAULT_NOT_FINITE = 4      # NaN or infinity in target or grip
FAULT_TEXT = {FAULT_NONE: "none", FAULT_UNREACHABLE: "target out of reach",
              FAULT_JOINT_LIMITS: "outside the joint limits",
              FAULT_Z_RANGE: "Z outside [z_min_mm, 0]",
              FAULT_NOT_FINITE: "target or grip not finite"}

# The robot command interface, the same for this plant and for a robot behind a serial
# line (blocks/io/scara_serial.py), so that a target profile can bind one for the other.
COMMAND_INPUTS = (
    In("target", "vector", feedthrough=False,
       doc="[X, Y, Z, roll] wanted: mm, mm, mm, deg (clockwise seen from above)"),
    In("grip", "scalar", feedthrough=False,
       doc="gripper state wanted at the end of the move: 1 closed, 0 open"),
    In("seq", "scalar", feedthrough=False, dtype="int",
       doc="command number: a value other than the last one starts a command"))
STATUS_OUTPUTS = (
    Out("pose", "vector", doc="the tool's [X, Y, Z, roll] now (mm, mm, mm, deg)"),
    Out("gripper", "scalar", doc="1 closed, 0 open"),
    Out("done", "scalar", dtype="int", doc="seq of the last command completed (0 before any)"),
    Out("fault", "scalar", dtype="int",
        doc="0 none; 1 out of reach, 2 joint limits, 3 Z range, 4 not finite"))

# Floating-point slack of geometric and timing comparisons: far below anything a robot
# resolves (a nanometre, a nanosecond), far above the rounding of IK and of ticks * Ts.
_SLACK = 1e-9


def wrap_deg(angle: float, period: float = 360.0) -> float:
    """The angle in (-period / 2, period / 2] deg: a direction (360) or a line (180)."""
    folded = math.fmod(angle, period)
    if folded > period / 2:
        folded -= period
    elif folded <= -period / 2:
        folded += period
    return folded


def arm_angles(x: float, y: float, link1: float, link2: float,
               elbow_sign: float) -> tuple[float, float] | None:
    """Inverse kinematics of the two revolute links: (theta1, theta2) in deg, theta1 in
    (-180, 180] and theta2 of the sign of elbow_sign, or None when (x, y) is out of reach."""
    cos2 = (x * x + y * y - link1 * link1 - link2 * link2) / (2.0 * link1 * link2)
    if abs(cos2) > 1.0 + _SLACK:
        return None
    theta2 = math.copysign(math.acos(min(max(cos2, -1.0), 1.0)), elbow_sign)
    theta1 = math.atan2(y, x) - math.atan2(link2 * math.sin(theta2),
                                           link1 + link2 * math.cos(theta2))
    return wrap_deg(math.degrees(theta1)), math.degrees(theta2)


def tool_pose(joints, link1: float, link2: float) -> np.ndarray:
    """Forward kinematics: joints [theta1, theta2, z, wrist] -> [X, Y, Z, roll], roll
    (clockwise positive) = wrist - theta1 - theta2, in (-180, 180]."""
    theta1, theta2, z, wrist = (float(j) for j in joints)
    a1, a12 = math.radians(theta1), math.radians(theta1 + theta2)
    return np.array([link1 * math.cos(a1) + link2 * math.cos(a12),
                     link1 * math.sin(a1) + link2 * math.sin(a12),
                     z, wrap_deg(wrist - theta1 - theta2)])


class ScaraPlant(Block):
    """A simulated SCARA arm (after seed paper 004's IBM 7547) behind the robot command
    interface: a new `seq` moves the tool to `target`, then sets the gripper to `grip`.

    Kinematics. Base at the origin of the robot frame; theta1 (shoulder) and theta2
    (elbow, relative to the first link) are counterclockwise seen from above, theta1 from
    +X: X = L1 cos theta1 + L2 cos(theta1 + theta2), Y = L1 sin theta1 + L2 sin(theta1 +
    theta2). Z is the vertical joint itself (0 at the top of its travel, -249 the table).
    The wrist joint turns clockwise positive, like the roll, and rides on the arm, so the
    tool's roll is wrist - theta1 - theta2 (in (-180, 180]); at roll r the jaws close
    along (18 - r) deg from +X. The link lengths and every joint range and speed are
    assumed (the paper gives none); the defaults are a plausible 7547-sized arm. It
    starts parked at initial_pose (the wrist at the turn nearest 0), the gripper open.

    A command. When `seq` differs from the last value read (0 at start), the target is
    checked and solved: theta2 takes the sign `elbow` asks for (righty: theta2 >= 0, the
    elbow to the right of the line from the base to the tool), the wrist the angle
    roll + theta1 + theta2 + 360 k inside wrist_range_deg nearest to where it is. A
    refused target is not executed (`done` does not advance, the arm stays where it is)
    and sets `fault` until the next seq: 1 out of reach, 2 a joint outside its range (the
    other elbow branch is not tried), 3 Z below z_min_mm or above 0, 4 NaN or infinity in
    target or grip. An accepted command clears `fault`. Every joint then moves toward its
    goal at its own speed, all starting together, in joint space: Z is not raised first
    and the tool's path is not a straight line, so the command sequence puts in its own
    approach and retreat heights. When the last joint arrives, the gripper changes if
    `grip` (closed when >= 0.5) asks for the other state, taking grip_s (no wait when it
    is there already), and then `done` = seq. A new seq before that abandons the command
    in progress: the joints stop where they are, the gripper stays as it is, and the new
    command starts from there.
    Timing. The tick that reads a new seq is elapsed time 0; the outputs at the tick
    elapsed time t later show the joints at t (exactly: each joint is start + speed * t,
    stopped at its goal), so a 90 deg move at 45 deg/s shows arrival, and `done`, 2 s
    after the tick that read it (one tick after it at the least).
    Sample time: inherited (needs a period). Feedthrough: none (the outputs are the
    state), so a loop through the camera, the world and a controller has no algebraic
    loop.

        robot: {type: ScaraPlant, params: {elbow: righty, z_min_mm: -220}}
    """

    inputs = COMMAND_INPUTS
    outputs = STATUS_OUTPUTS + (Out("joints", "vector",
                                    doc="[theta1, theta2, z, wrist] now (deg, deg, mm, deg)"),)
    states = ("joint_values", "gripper_closed", "done_seq", "fault_code", "last_seq",
              "command")
    link1_mm = Param("float", 400.0, min=0.0, strict_min=True, units="mm",
                     doc="shoulder to elbow (assumed: the paper gives no lengths)")
    link2_mm = Param("float", 250.0, min=0.0, strict_min=True, units="mm",
                     doc="elbow to the vertical axis (assumed)")
    elbow = Param("choice", "righty", choices=("righty", "lefty"),
                  doc="inverse kinematics branch: righty theta2 >= 0, lefty theta2 <= 0")
    theta1_range_deg = Param("pair", [-150.0, 150.0], min=-180.0, max=180.0, units="deg",
                             doc="shoulder travel (assumed)")
    theta2_range_deg = Param("pair", [-145.0, 145.0], min=-180.0, max=180.0, units="deg",
                             doc="elbow travel (assumed)")
    wrist_range_deg = Param("pair", [-180.0, 180.0], min=-720.0, max=720.0, units="deg",
                            doc="wrist travel, clockwise positive (assumed)")
    z_min_mm = Param("float", -220.0, min=-249.0, max=0.0, units="mm",
                     doc="lowest Z commanded (the paper: -220, so the tool never hits the "
                         "table at -249)")
    theta1_speed_deg_s = Param("float", 120.0, min=0.0, strict_min=True, units="deg/s",
                               doc="shoulder speed (assumed)")
    theta2_speed_deg_s = Param("float", 120.0, min=0.0, strict_min=True, units="deg/s",
                               doc="elbow speed (assumed)")
    z_speed_mm_s = Param("float", 200.0, min=0.0, strict_min=True, units="mm/s",
                         doc="vertical speed (assumed)")
    wrist_speed_deg_s = Param("float", 180.0, min=0.0, strict_min=True, units="deg/s",
                              doc="wrist speed (assumed)")
    grip_s = Param("float", 0.5, min=0.0, max=10.0, units="s",
                   doc="time the gripper takes to close or open (assumed)")
    initial_pose = Param("vector", [400.0, 250.0, 0.0, 0.0], length=4,
                         doc="parked [X, Y, Z, roll] at start (mm, mm, mm, deg)")

    def check(self):
        code, _ = self.solve(self.initial_pose, wrist_now=0.0)
        if code != FAULT_NONE:
            raise self.error(f"{list(self.initial_pose)} cannot be reached: "
                             f"{FAULT_TEXT[code]}", param="initial_pose",
                             hint=f"give a pose within {self.link1_mm + self.link2_mm:g} mm "
                                  "of the base, inside the joint ranges, with "
                                  f"{self.z_min_mm:g} <= Z <= 0")

    def configure(self):
        if not self.Ts > 0.0:
            raise self.error("the SCARA plant needs a discrete sample time",
                             hint="give the block (or the graph) a rate")

    def start(self):
        _, goal = self.solve(self.initial_pose, wrist_now=0.0)
        self.joint_values = goal
        self.gripper_closed = False
        self.done_seq = 0
        self.fault_code = FAULT_NONE
        self.last_seq = 0
        self.command = None

    def solve(self, target, wrist_now: float) -> tuple[int, list[float] | None]:
        """(fault code, joint goal [theta1, theta2, z, wrist]) for a target pose."""
        x, y, z, roll = (float(v) for v in target)
        if not all(math.isfinite(v) for v in (x, y, z, roll)):
            return FAULT_NOT_FINITE, None
        if z < self.z_min_mm - _SLACK or z > _SLACK:
            return FAULT_Z_RANGE, None
        angles = arm_angles(x, y, self.link1_mm, self.link2_mm,
                            1.0 if self.elbow == "righty" else -1.0)
        if angles is None:
            return FAULT_UNREACHABLE, None
        theta1, theta2 = angles
        if not (_inside(theta1, self.theta1_range_deg) and
                _inside(theta2, self.theta2_range_deg)):
            return FAULT_JOINT_LIMITS, None
        wrist = _nearest_turn(roll + theta1 + theta2, wrist_now, self.wrist_range_deg)
        if wrist is None:
            return FAULT_JOINT_LIMITS, None
        return FAULT_NONE, [theta1, theta2, min(max(z, self.z_min_mm), 0.0), wrist]

    def output(self, target, grip, seq):
        return (tool_pose(self.joint_values, self.link1_mm, self.link2_mm),
                1.0 if self.gripper_closed else 0.0, self.done_seq, self.fault_code,
                np.array(self.joint_values))

    def update(self, target, grip, seq):
        number = self._seq_number(seq)
        if number != self.last_seq:
            self.last_seq = number
            self._begin(target, grip, number)
        if self.command is not None:
            self._advance()

    # -- a command ---------------------------------------------------------------------
    def _seq_number(self, seq) -> int:
        value = float(seq)
        if not value.is_integer():
            raise self.error(f"input 'seq' is {seq!r} at t = {self.time:g} s",
                             hint="seq is a whole command number")
        return int(value)

    def _begin(self, target, grip, number: int) -> None:
        self.command = None  # a command in progress is abandoned where it stands
        values = np.asarray(target, dtype=float).ravel()
        if values.size != 4:
            raise self.error(f"input 'target' has {values.size} values at "
                             f"t = {self.time:g} s", hint="target is [X, Y, Z, roll]")
        if not math.isfinite(float(grip)):
            self.fault_code = FAULT_NOT_FINITE
            self.warn(f"command {number} refused at t = {self.time:g} s: "
                      f"{FAULT_TEXT[FAULT_NOT_FINITE]}")
            return
        code, goal = self.solve(values, wrist_now=self.joint_values[3])
        self.fault_code = code
        if code != FAULT_NONE:
            self.warn(f"command {number} refused at t = {self.time:g} s: {FAULT_TEXT[code]} "
                      f"(target X, Y, Z, roll = {', '.join(f'{v:g}' for v in values)})")
            return
        speeds = (self.theta1_speed_deg_s, self.theta2_speed_deg_s, self.z_speed_mm_s,
                  self.wrist_speed_deg_s)
        move_s = max(abs(g - s) / v for g, s, v in zip(goal, self.joint_values, speeds))
        close = float(grip) >= 0.5
        self.command = {"seq": number, "start": list(self.joint_values), "goal": goal,
                        "speeds": speeds, "close": close, "ticks": 0,
                        "total_s": move_s + (self.grip_s if close != self.gripper_closed
                                             else 0.0)}

    def _advance(self) -> None:
        command = self.command
        command["ticks"] += 1
        # elapsed from the tick count, not summed: no drift however long the move
        elapsed = command["ticks"] * self.Ts
        self.joint_values = [_travel(s, g, v, elapsed) for s, g, v in
                             zip(command["start"], command["goal"], command["speeds"])]
        if elapsed >= command["total_s"] - _SLACK:
            self.gripper_closed = command["close"]
            self.done_seq = command["seq"]
            self.command = None


def _inside(angle: float, limits) -> bool:
    return limits[0] - _SLACK <= angle <= limits[1] + _SLACK


def _nearest_turn(angle: float, near: float, limits) -> float | None:
    """angle + 360 k inside limits, nearest to `near`; None when no turn fits."""
    lowest = math.ceil((limits[0] - _SLACK - angle) / 360.0)
    highest = math.floor((limits[1] + _SLACK - angle) / 360.0)
    if lowest > highest:
        return None
    turns = min(max(round((near - angle) / 360.0), lowest), highest)
    return angle + 360.0 * turns


def _travel(start: float, goal: float, speed: float, elapsed: float) -> float:
    """Where a joint moving from start toward goal at speed stands after elapsed s."""
    distance = speed * elapsed
    if distance >= abs(goal - start) - speed * _SLACK:
        return goal
    return start + math.copysign(distance, goal - start)
