import math

import numpy as np
from servolink.runtime.api.block import In, Out
from servolink.runtime.api.formatting import check_format, render
from servolink.runtime.api.params import Param

from .serial_link import SerialBlock

PAPER_TEMPLATES = [{"cw": "a{steps}", "ccw": "b{steps}"}, {"cw": "c{steps}", "ccw": "d{steps}"}]


# one motor's commands: templates with {steps} (and {motor})
_MOTOR = Param("record", fields={"cw": Param("str"), "ccw": Param("str")})


def _add(old, new):
    return old + new


def whole_steps(wanted, max_steps_per_tick=None):
    """The whole steps a motor makes for `wanted` (this tick's command plus the fraction
    carried), and the fraction carried on: rounded half up, clipped to
    +-max_steps_per_tick (the excess dropped, not carried). StepperSerial sends these;
    StepperPlant (blocks/sim/stepper_plant.py) makes them."""
    sent = int(math.floor(wanted + 0.5))
    if max_steps_per_tick is not None:
        sent = max(-max_steps_per_tick, min(max_steps_per_tick, sent))
    carry = float(wanted - sent) if abs(wanted - sent) < 1 else 0.0
    return sent, carry


class StepperSerial(SerialBlock):
    """Stepper motors on a serial microcontroller, commanded in signed steps through
    templates: the protocol is configuration, not code.

    Each tick the input `steps` (one number per motor; positive turns clockwise) is added
    to the fraction left over from the previous tick, rounded half up, and clipped to
    max_steps_per_tick (the excess is dropped, not carried); a non-zero result is sent as
    the motor's `cw` or `ccw` template with {steps} the step count (always positive) and
    {motor} its index, followed by `end`. The stepper board of the ranging paper (a/b the
    right motor clockwise/anticlockwise, c/d the left) is

        templates: [{cw: "a{steps}", ccw: "b{steps}"}, {cw: "c{steps}", ccw: "d{steps}"}]

    The optional bool input `aux` switches something else on the board (that paper's
    buzzer: aux_on "x", aux_off "y"): the command is sent when the value changes.
    `safe_command` (when given, e.g. "y") is sent, followed by `end`, when the run ends
    (Block.safe), before the port closes.

    Writes never block the tick: a link thread writes them, and commands of one motor
    that pile up before it gets to them are summed (no step is lost while the link is up).
    While the port is down, step commands are dropped (counted as `dropped` in stats():
    the motor did not move) and the run goes on (on_link_loss: stop ends it); the port is
    reopened with backoff.

        eyes: {type: StepperSerial, params: {port: /dev/ttyUSB0, baud: 9600,
               templates: [{cw: "a{steps}", ccw: "b{steps}"},
                           {cw: "c{steps}", ccw: "d{steps}"}],
               aux_on: "x", aux_off: "y", safe_command: "y"}}
    """

    abstract = False
    inputs = (In("steps", "any", doc="signed steps: a number, or a vector with one per motor "
                                   "(positive: clockwise)"),
              In("aux", "scalar", feedthrough=False, optional=True,
                 doc="bool switch (the buzzer), sent on change"))
    outputs = (Out("position", "any", dtype="int", doc="signed steps sent so far per motor"),
               Out("link_up", "scalar", dtype="bool", doc="the serial link is up"))
    states = ("_carry", "_position")

    baud = Param("int", 9600, min=1, units="bit/s", doc="baud rate")
    templates = Param("union", PAPER_TEMPLATES[:1], options=(
                          Param("list", items=_MOTOR, min_items=1), _MOTOR),
                      doc="per motor {cw: ..., ccw: ...} with {steps} (and {motor}); a "
                          "list for several motors")
    end = Param("str", "\n", doc="appended to every command")
    max_steps_per_tick = Param("int", None, min=1, doc="clip each command (none: no limit)")
    aux_on = Param("str", "", doc="sent when aux turns true")
    aux_off = Param("str", "", doc="sent when aux turns false")
    safe_command = Param("str", "", doc="sent when the run ends (e.g. motors off)")

    def _motors(self):
        value = self.templates
        return [value] if isinstance(value, dict) else value

    def check(self):
        for i, motor in enumerate(self._motors()):
            for key in ("cw", "ccw"):
                check_format(motor[key], {"steps": 1, "motor": i}, param="templates",
                             where=f"motor {i} {key}")
        for name in ("end", "aux_on", "aux_off", "safe_command"):
            check_format(getattr(self, name), {}, param=name)

    def start(self):
        self._n = len(self._motors())
        self._vector = isinstance(self.templates, list) and self._n > 1
        self._carry = [0.0] * self._n
        self._position = [0] * self._n
        self._aux = None
        self._safed = False
        self._close_link()
        self._open_link(self._make_link(encode=self._encode, merge=_add))

    def _encode(self, channel, value):
        if not isinstance(channel, int):  # aux, safe: bytes made by the block
            return value
        if value == 0:
            return b""
        motor = self._motors()[channel]
        text = render(motor["cw" if value > 0 else "ccw"], steps=abs(value), motor=channel)
        return (text + self.end).encode()

    def _steps(self, steps):
        arr = np.atleast_1d(np.asarray(steps, dtype=float)).ravel()
        if arr.size != self._n:
            raise self.error(f"input 'steps' has {arr.size} values for {self._n} motors",
                             param="templates",
                             hint=f"accepted: {self._n} step counts, one per motor")
        if not np.isfinite(arr).all():
            raise self.error(f"input 'steps' is {steps!r} at t = {self.time:g} s",
                             hint="accepted: finite step counts")
        return arr

    def output(self, steps, aux=None):
        wanted = self._steps(steps) + np.asarray(self._carry)
        sent, carry = zip(*(whole_steps(w, self.max_steps_per_tick) for w in wanted))
        self._next = list(sent), list(carry)
        position = [p + s for p, s in zip(self._position, sent)]
        link_up = self._check_link()
        return (position if self._vector else position[0]), link_up

    def update(self, steps, aux=None):
        sent, carry = self._next
        self._carry = carry
        for i, s in enumerate(sent):
            if s:
                self._link.put(i, s, absolute=False)
                self._position[i] += s
        if aux is not None and bool(aux) != self._aux:
            self._aux = bool(aux)
            text = self.aux_on if self._aux else self.aux_off
            if text:
                self._link.put("aux", (text + self.end).encode())

    def safe(self):
        """Send safe_command (when given), once per run."""
        if self._link is None or self._safed or not self.safe_command:
            return
        self._safed = True
        self._link.put("safe", (self.safe_command + self.end).encode())

    def stop(self):
        self.safe()  # when the scheduler has not called it already
        self._close_link()
