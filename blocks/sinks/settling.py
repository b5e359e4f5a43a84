import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Settling(Block):
    """When a response has settled (a step response's settling time), said at the end.

    |u| is u's magnitude: abs of a scalar, the 2-norm of a vector (a servo's error).
    The bound is `threshold`, times |u| at the first tick with `relative`. The settling
    time is the time of the first tick from which |u| stays at or below the bound (0 if it
    never left it), as Simulink's step-response characteristics define it. Outputs:
    settling_s (that time, NaN while |u| is above the bound), settled (1 once |u| has
    stayed at or below it for hold_s: what a Stop block ends a converged run on) and
    diverged (1 from the first tick |u| is not finite or exceeds `divergence` times its
    first value). At the end of the run it prints one line: settled at t = ... s, not
    settled by the end, or diverged at t = ... s, with |u| at the start and the end.
    Sample time: inherited. Feedthrough: u.

        settle: {type: Settling, params: {threshold: 1.0e-3, label: "|e|"}}
    """

    inputs = (In("u", doc="the error: a scalar or a vector (its 2-norm)"),)
    outputs = (Out("settling_s", "scalar", initial=math.nan, units="s",
                   doc="the time since which |u| has stayed within the bound (NaN: above)"),
               Out("settled", "scalar", dtype="bool", initial=False,
                   doc="within the bound for hold_s"),
               Out("diverged", "scalar", dtype="bool", initial=False,
                   doc="|u| not finite or above divergence x its first value"))
    threshold = Param("float", 0.01, min=0.0, strict_min=True, tunable=True,
                      doc="the bound on |u| (times the first |u| with relative)")
    relative = Param("bool", True, doc="the bound is relative to |u| at the first tick")
    hold_s = Param("float", 1.0, min=0.0, units="s", tunable=True,
                   doc="how long |u| stays within the bound before `settled`")
    divergence = Param("float", 100.0, min=1.0, tunable=True,
                       doc="|u| above this many times its first value is divergence")
    label = Param("str", None, doc="what the printed line calls u (default the block path)")
    quiet = Param("bool", False, doc="do not print the line at the end")

    def start(self):
        self.first = self.last = self.since = self.diverged_at = None
        self.end_time = None

    def output(self, u):
        size = float(np.linalg.norm(np.asarray(u, dtype=float).ravel()))
        now = self.time
        if self.first is None:
            self.first = size
        self.last, self.end_time = size, now
        bound = self.threshold * self.first if self.relative else self.threshold
        if not math.isfinite(size) or size > self.divergence * self.first:
            if self.diverged_at is None:
                self.diverged_at = now
        if math.isfinite(size) and size <= bound:
            if self.since is None:
                self.since = now
        else:
            self.since = None
        settled = self.since is not None and now - self.since >= self.hold_s - 1e-9
        return (self.since if self.since is not None else math.nan, settled,
                self.diverged_at is not None)

    def summary(self) -> str:
        name = self.label or self.path
        if self.first is None:
            return f"{name}: no sample"
        span = f"{name} from {self.first:.3g} to {self.last:.3g}"
        if self.diverged_at is not None:
            return f"{name}: diverged at t = {self.diverged_at:g} s ({span})"
        if self.since is None:
            return f"{name}: not settled by t = {self.end_time:g} s ({span})"
        return f"{name}: settled at t = {self.since:g} s ({span})"

    def stop(self):
        if not self.quiet and self.first is not None:
            print(self.summary())
