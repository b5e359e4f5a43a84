from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.params import Param
from servolink.runtime.api.sampletime import TickRate, hit_subset


class RateTransition(Block):
    """Pass a signal between two rates, deterministically (after Simulink's Rate Transition).

    The block's `rate:` is its output rate; its input rate is that of the block driving
    it. With `transfer: deterministic` (the default):

    - fast -> slow (`ZOH`): y(j*T_slow) = u(j*T_slow), held for the slow period. It samples,
      it does not aggregate. Runs at the slow rate in the fast task. Feedthrough: yes.
    - slow -> fast (`1/z`): y(t) = u((j-1)*T_slow) for t in [j*T_slow, (j+1)*T_slow), and
      `initial` during the first slow period: exactly one slow period of delay.
      Feedthrough: no (it breaks loops).
    - equal rates, or a constant input (`Copy`): y = u.

    The two periods must be integer multiples with compatible offsets. `transfer: latest`
    drops determinism: y is the latest value the other side wrote, with no added delay;
    when both sides hit in one tick the faster task runs first, so it reads the value
    written before this tick.

        slow_in: {type: RateTransition, rate: 1.0, params: {initial: 0}}
    """

    inputs = (In("in", doc="the signal; direct feedthrough except in 1/z mode (slow -> fast, "
                           "deterministic)"),)
    outputs = (Out("out"),)
    states = ("buffer",)
    initial = Param("numeric", 0.0, doc="output before the first value arrives (1/z mode)")
    transfer = Param("choice", "deterministic", choices=("deterministic", "latest"),
                     doc="deterministic (ZOH / 1/z) or latest value (no added delay)")

    mode = "copy"

    def configure_rates(self, in_rate, out_rate: TickRate) -> dict:
        """Choose the mode from the two resolved rates; say when each phase runs.

        Returns {"mode", "feedthrough", "output": (hit, task), "update": (hit, task) or None}
        with rates in base ticks; in_rate is None for a constant input.
        """
        deterministic = self.transfer == "deterministic"
        if in_rate is None or in_rate == out_rate:
            self.mode = "copy"
            return {"mode": "Copy", "feedthrough": True, "output": (out_rate, out_rate),
                    "update": None}
        if out_rate.period >= in_rate.period and hit_subset(out_rate, in_rate):
            self.mode = "copy"
            task = in_rate if deterministic else out_rate
            return {"mode": "ZOH" if deterministic else "Buf", "feedthrough": True,
                    "output": (out_rate, task), "update": None}
        if in_rate.period > out_rate.period and hit_subset(in_rate, out_rate):
            if not deterministic:
                self.mode = "copy"
                return {"mode": "Buf", "feedthrough": True, "output": (out_rate, out_rate),
                        "update": None}
            self.mode = "delay"
            return {"mode": "1/z", "feedthrough": False, "output": (in_rate, out_rate),
                    "update": (in_rate, in_rate)}
        if deterministic:
            raise GraphError("the input and output rates are not integer multiples with "
                             "compatible offsets, so the transfer cannot be deterministic",
                             path=self.path, hint="make one period a multiple of the other, "
                                                  "or set transfer: latest")
        self.mode = "copy"
        return {"mode": "Buf", "feedthrough": True, "output": (out_rate, out_rate),
                "update": None}

    def feedthrough(self):
        return {"in": self.mode != "delay"}

    def start(self):
        self.buffer = self.initial

    def output(self, *u):
        return self.buffer if self.mode == "delay" else u[0]

    def update(self, *u):
        self.buffer = u[0]
