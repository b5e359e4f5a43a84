import math

from servolink.runtime.api.block import Block, Out
from servolink.runtime.api.params import Param


class Sine(Block):
    """A sine wave of time: y = amplitude * sin(frequency * t + phase) + bias.

    t is the exact simulation time of the tick (self.time). Having no input to inherit a
    rate from, it runs at the model's base rate unless `rate:` is given.

        wave: {type: Sine, params: {amplitude: 2.0, frequency: 6.283185307179586}}
    """

    outputs = (Out("y", "scalar", doc="amplitude * sin(frequency * t + phase) + bias"),)
    amplitude = Param("float", 1.0, tunable=True, doc="peak amplitude")
    bias = Param("float", 0.0, tunable=True, doc="offset added to the sine")
    frequency = Param("float", 1.0, units="rad/s", tunable=True, doc="angular frequency")
    phase = Param("float", 0.0, units="rad", tunable=True, doc="phase at t = 0")

    def output(self):
        return self.amplitude * math.sin(self.frequency * self.time + self.phase) + self.bias
