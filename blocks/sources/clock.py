from servolink.runtime.api.block import Block, Out


class Clock(Block):
    """The simulation time: y = t, the exact time of the tick in seconds.

    Ports: output y (a float, s). Parameters: none. Sample time: inherited (the model's
    base rate unless `rate:` is given). Feedthrough: no inputs.

        clock: {type: Clock}
    """

    outputs = (Out("y", "scalar", doc="simulation time (s)"),)

    def output(self):
        return self.time
