from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Switch(Block):
    """Pass one of two inputs: y = on_true if criterion(ctrl) else on_false.

    criterion ">=": ctrl >= threshold; ">": ctrl > threshold; "nonzero": ctrl != 0
    (threshold unused). on_true and on_false may be anything and are passed through
    unchanged; the inputs are in the order of Simulink's u1, u2, u3.

        pick: {type: Switch, params: {criterion: ">=", threshold: 0.5}}
    """

    inputs = (In("on_true", doc="passed when the criterion holds"),
              In("ctrl", "scalar", doc="the control signal"),
              In("on_false", doc="passed otherwise"))
    outputs = (Out("y", doc="on_true or on_false"),)
    criterion = Param("choice", ">=", choices=(">=", ">", "nonzero"),
                      doc="test applied to ctrl")
    threshold = Param("float", 0.0, tunable=True, doc="compared with ctrl for >= and >")

    def check(self):
        self._build()

    def params_changed(self, names):
        self._build()

    def _build(self):
        th = self.threshold
        if self.criterion == ">=":
            self._test = lambda c: c >= th
        elif self.criterion == ">":
            self._test = lambda c: c > th
        else:
            self._test = lambda c: c != 0

    def output(self, on_true, ctrl, on_false):
        return on_true if self._test(ctrl) else on_false
