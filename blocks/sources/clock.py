from servolink.runtime.api.block import Block, Out


class Clock(Block):
    """The simulation time: y = t, the exact time of the tick in seconds.

    Having no input to inherit a rate from, it runs at the model's base rate unless
    `rate:` is given.

        clock: {type: Clock}
    """

    outputs = (Out("y", "scalar", doc="simulation time (s)"),)

    def output(self):
        return self.time
