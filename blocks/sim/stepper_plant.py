import math

import numpy as np
from servolink.blocks.io.stepper_serial import whole_steps
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class StepperPlant(Block):
    """Stepper motors turning cameras, in simulation: the `steps` signal that drives
    StepperSerial turns these instead.

    Each tick `steps` (one number per motor, positive clockwise seen from above) is made
    whole as StepperSerial makes it (fraction carried, rounded half up, clipped to
    max_steps_per_tick with the excess dropped). A move ends before the next frame, so the
    outputs at tick k are where the motors stand after the moves of the ticks before k
    (steps is not feedthrough: the frame of tick k is taken from there). pan =
    -position * step_deg, wrapped to [-180, 180) deg, in radians: anticlockwise positive,
    SyntheticStereo's pan_left / pan_right.
    Sample time: inherited. Feedthrough: none.

        motors: {type: StepperPlant, params: {motors: 2, step_deg: 0.9}}
    """

    inputs = (In("steps", "any", feedthrough=False,
                 doc="signed steps per motor this tick (positive: clockwise)"),)
    outputs = (Out("pan", "any", doc="each camera's pan, rad, anticlockwise positive"),
               Out("position", "any", dtype="int", doc="each motor's steps so far, "
                                                      "clockwise positive"))
    states = ("_position", "_carry")
    motors = Param("int", 1, min=1, max=16, doc="number of motors (a vector when > 1)")
    step_deg = Param("float", 0.9, min=0.0, strict_min=True, max=90.0, units="deg",
                     doc="angle of one step")
    max_steps_per_tick = Param("int", None, min=1, doc="clip each command (none: no limit)")

    def start(self):
        self._position = [0] * self.motors
        self._carry = [0.0] * self.motors

    def output(self, steps):
        pan = [math.radians((-p * self.step_deg + 180.0) % 360.0 - 180.0)
               for p in self._position]
        if self.motors == 1:
            return pan[0], self._position[0]
        return pan, list(self._position)

    def update(self, steps):
        values = np.atleast_1d(np.asarray(steps, dtype=float)).ravel()
        if values.size != self.motors or not np.isfinite(values).all():
            raise self.error(f"input 'steps' is {steps!r} at t = {self.time:g} s",
                             param="motors", hint=f"accepted: {self.motors} finite numbers")
        for i, wanted in enumerate(values):
            sent, self._carry[i] = whole_steps(float(wanted) + self._carry[i],
                                               self.max_steps_per_tick)
            self._position[i] += sent
