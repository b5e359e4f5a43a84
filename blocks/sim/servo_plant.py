import math
from collections import deque

from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class ServoPlant(Block):
    """A hobby servo as the camera feels it: the angle a command gives, delay_s later, at a
    limited speed, on the servo's step grid.

    Each tick the command is clamped to [min_deg, max_deg] and rounded to a multiple of
    step_deg (half away from zero, as Quantizer); it takes effect delay_s later (rounded
    to whole ticks: the command-to-motion delay of the PWM frame and the servo's own
    electronics); the shaft then moves toward it by at most max_rate_deg_s * Ts per tick.
    The output is the shaft angle, which depends only on the state (no feedthrough), so
    a camera loop through this block has no algebraic loop. The shaft starts at
    initial_deg and the delay line is filled with it.

        servo_left: {type: ServoPlant, params: {step_deg: 0.5, max_rate_deg_s: 300,
                     delay_s: 0.05, initial_deg: 90}}
    """

    inputs = (In("command_deg", "scalar", feedthrough=False, doc="commanded angle, deg"),)
    outputs = (Out("angle_deg", "scalar", doc="shaft angle, deg"),)
    states = ("angle", "pending")
    step_deg = Param("float", 0.5, min=0.0, units="deg", doc="angle resolution (0: none)")
    max_rate_deg_s = Param("float", 300.0, min=0.0, strict_min=True, allow_inf=True,
                           units="deg/s", doc="slew-rate limit")
    delay_s = Param("float", 0.05, min=0.0, max=10.0, units="s",
                    doc="command-to-motion delay (whole ticks)")
    min_deg = Param("float", 0.0, units="deg", doc="lower end of travel")
    max_deg = Param("float", 180.0, units="deg", doc="upper end of travel")
    initial_deg = Param("float", 90.0, units="deg", doc="shaft angle at start")

    def check(self):
        if self.min_deg > self.max_deg:
            raise self.error(f"min_deg {self.min_deg:g} > max_deg {self.max_deg:g}",
                             param="min_deg", hint="give min_deg <= max_deg")

    def configure(self):
        if not self.Ts > 0.0:
            raise self.error("the servo plant needs a discrete sample time",
                             hint="give the block (or the graph) a rate")

    def start(self):
        self.angle = float(self.initial_deg)
        self.pending = deque([self.angle] * int(round(self.delay_s / self.Ts)))

    def output(self, command_deg):
        return self.angle

    def update(self, command_deg):
        target = min(max(float(command_deg), self.min_deg), self.max_deg)
        if self.step_deg > 0:
            q = target / self.step_deg
            target = self.step_deg * math.copysign(math.floor(abs(q) + 0.5), q)
        self.pending.append(target)
        goal = self.pending.popleft()
        reach = self.max_rate_deg_s * self.Ts
        self.angle += min(max(goal - self.angle, -reach), reach)
