from servolink.runtime.api.block import Block, In


class Stop(Block):
    """End the run when the input is nonzero (Simulink's Stop Simulation block).

    The tick in which u is nonzero (or NaN: not zero) completes, every output and update
    of it, and is the run's last: `servolink run` then stops the blocks as at any end
    (reports print, files close). A graph that finishes a task, such as a pick-and-place
    sequence, ends itself with one, without a --duration to guess. Under --tasking multi
    in a slower rate group, the run ends at the next base tick. Sample time: inherited.

        finish: {type: Stop}          # links: - sequence.finished -> finish.u
    """

    inputs = (In("u", kind="scalar", doc="nonzero: this tick is the last"),)

    def output(self, u):
        if u != 0:
            self.request_stop()
