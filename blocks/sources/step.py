from servolink.runtime.api.block import Block, Out
from servolink.runtime.api.params import Param


class Step(Block):
    """A step: y = initial while t < step_time, else final.

    t is the exact simulation time of the tick (self.time), so a step at 0.3 s with a
    0.1 s period switches at tick 3. Having no input to inherit a rate from, it runs at
    the model's base rate unless `rate:` is given.

        start: {type: Step, params: {step_time: 1.0, initial: 0, final: 1}}
    """

    outputs = (Out("y", doc="initial before step_time, final from step_time on"),)
    step_time = Param("float", 1.0, units="s", tunable=True, doc="time of the step")
    initial = Param("numeric", 0.0, tunable=True, doc="output before the step")
    final = Param("numeric", 1.0, tunable=True, doc="output from the step on")

    def output(self):
        return self.initial if self.time < self.step_time else self.final
