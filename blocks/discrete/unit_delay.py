from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class UnitDelay(Block):
    """Delay the input by one sample: y[k] = u[k-1], y[0] = initial.

    The output depends only on the state, so a UnitDelay breaks an algebraic loop.

        delay: {type: UnitDelay, params: {initial: 0}}
    """

    inputs = (In("u", feedthrough=False),)
    outputs = (Out("y", doc="the input of the previous sample"),)
    states = ("x",)
    initial = Param("numeric", 0.0, doc="output before the first update")

    def start(self):
        self.x = self.initial

    def output(self, u):
        return self.x

    def update(self, u):
        self.x = u
