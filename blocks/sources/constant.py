from servolink.runtime.api.block import Block, Out
from servolink.runtime.api.params import Param


class Constant(Block):
    """Output a constant value.

    As a constant-rate block its output is computed at start and again whenever a
    parameter is tuned; give `rate:` to make it periodic.

        setpoint: {type: Constant, params: {value: 1.0}}
    """

    outputs = (Out("y"),)
    sample_time = "constant"
    value = Param("numeric", 1.0, tunable=True, doc="the value (a number or a list of numbers)")

    def output(self):
        return self.value
