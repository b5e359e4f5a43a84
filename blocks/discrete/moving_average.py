import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class MovingAverage(Block):
    """Mean of the last `window` inputs: y[k] = (u[k-m+1] + ... + u[k]) / m.

    m = min(k + 1, window): until the window fills, the mean is over the samples seen so
    far (y[0] = u[0]). Works elementwise on vectors (the input shape must not change).
    State: a ring buffer of the last `window` inputs and their running sum, re-summed
    each time the buffer wraps so rounding cannot drift.

        smooth: {type: MovingAverage, params: {window: 5}}
    """

    inputs = (In("u", doc="signal"),)
    outputs = (Out("y", doc="mean of the last window inputs"),)
    states = ("buf", "head", "filled", "total")
    window = Param("int", 4, min=1, max=100_000, doc="number of samples averaged")

    def start(self):
        self.buf = [0.0] * self.window
        self.head = 0  # where the next input goes (the oldest one once full)
        self.filled = 0
        self.total = 0.0

    def output(self, u):
        if self.filled == self.window:
            return (self.total - self.buf[self.head] + u) / self.window
        return (self.total + u) / (self.filled + 1)

    def update(self, u):
        if isinstance(u, np.ndarray):
            u = u.copy()  # the producer may reuse its array next tick
        head = self.head
        if self.filled == self.window:
            self.total = self.total - self.buf[head] + u
        else:
            self.total = self.total + u
            self.filled += 1
        self.buf[head] = u
        head += 1
        if head == self.window:
            head = 0
            total = 0.0  # re-sum once per window, left to right, so rounding never drifts;
            for value in self.buf:  # not sum(): CPython 3.12 compensates it, 3.11 does not
                total = total + value
            self.total = total
        self.head = head
