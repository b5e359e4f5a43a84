from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Gain(Block):
    """Multiply the input by a gain: y = k * u.

    Works elementwise on vectors and arrays.

        gain: {type: Gain, params: {k: 2.5}}
    """

    inputs = (In("u", doc="signal"),)
    outputs = (Out("y", doc="k * u"),)
    k = Param("numeric", 1.0, tunable=True, doc="gain (a number, or an array used elementwise)")

    def output(self, u):
        return self.k * u
