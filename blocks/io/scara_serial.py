import dataclasses
import math
import re
import threading
import time

import numpy as np
from servolink.runtime.api.block import In
from servolink.runtime.api.formatting import check_format, render
from servolink.runtime.api.params import Param

# The `fault` codes: 1-4 ScaraPlant's, here X, Y outside the workspace box (1), roll
# outside roll_limits_deg (2), Z outside [z_min_mm, z_max_mm] (3), NaN or infinity (4);
# then the line's own.
from ..sim.scara_plant import (COMMAND_INPUTS, FAULT_JOINT_LIMITS, FAULT_NOT_FINITE,
                               FAULT_UNREACHABLE, FAULT_Z_RANGE, STATUS_OUTPUTS)
from .serial_link import SerialBlock

FAULT_CONTROLLER = 5     # the controller replied with error_prefix
FAULT_TIMEOUT = 6        # no acknowledgement within ack_timeout_s
FAULT_LINK = 7           # the port was lost with a command in flight, or was down

_SAMPLE_NUMBER = "-123.4"  # the move template's fields are text, already formatted


class ScaraSerial(SerialBlock):
    """A SCARA robot's controller on a serial line (the real cell's robot), with the robot
    command interface of the simulated ScaraPlant, so that a target profile binds one in
    place of the other without touching the graph's links.

    A command starts when `seq` differs from the last seq seen (0 at start, so 0 is no
    command). It is checked first and refused without sending anything (the codes 1-4
    are ScaraPlant's) when X or Y is outside x_limits_mm, y_limits_mm (fault 1), the
    roll outside roll_limits_deg (fault 2), Z below z_min_mm or above z_max_mm (fault
    3), target or grip not finite (fault 4); the values as written after rounding are
    checked the same way. An accepted command sends the `move` line, waits for the
    acknowledgement, sends `grip_close` (grip >= 0.5) or `grip_open`, waits for its
    acknowledgement, and then `done` is the command's seq. The gripper line is sent
    every time: the gripper's state is not known before. One command is in flight at a
    time: a seq that changes meanwhile is taken (with the target and grip of that tick)
    once the robot is idle; the seqs in between are never run (the plant abandons the
    command in progress instead: a real move cannot be taken back).

    Lines: `move` with {x}, {y}, {z} (mm times units_per_mm) and {r} (the roll, deg times
    units_per_deg), each already written with `decimals` decimals (0: whole numbers),
    and {seq}; `grip_close`, `grip_open` and `ack` may use {seq}; each sent line ends
    with `eol`. A reply line (ending in reply_eol, a trailing CR dropped, spaces around
    it ignored) equal to `ack` completes the line in flight; one starting with
    `error_prefix` fails the command (fault 5, the reply in the warning and in stats()'s
    last_reply); other lines are ignored (counted as `unparsed`). Defaults:

        MOVE 350.3 -120.0 -200.0 48.5   ->  OK (or ERR <text>)
        GRIP CLOSE / GRIP OPEN          ->  OK

    `pose` is the last acknowledged target as written (mm, deg), initial_pose before the
    first; with a `query` (such as "WHERE"), the query is sent at start and after every
    command, and a reply matching `pose_reply` (four groups, or groups named x, y, z, r,
    in robot units) sets it; its reply is awaited like an acknowledgement. `gripper` is
    the acknowledged gripper state (initial_gripper before the first).

    Faults: `fault` is 0 while all is well and holds the code of the last command that
    failed until a later command is sent. Refusals (1-4), an error reply (5) and a
    command that came while the port was down (7) were not executed: the next new seq
    is tried. No acknowledgement within ack_timeout_s (6), or the port lost with a
    command in flight (7), leaves the robot in an unknown state. A line that timed out
    is resent up to `retries` times (give it only for a controller that treats a
    repeated absolute command as harmless); then, and for a lost port at once, the
    command has failed and is never resent: with recovery: reset, every later seq is
    refused (not queued: after the reset the next new seq runs) until the `reset` input
    rises from 0; recovery: next_seq sends the next new seq. An acknowledgement that
    arrives after its timeout is dropped.

    The tick never waits for the robot: output() reports the state the link thread has
    reached (the deadline of the line in flight is checked there, on the monotonic
    clock), update() hands a new command over. The inputs are not feedthrough, as the
    plant's, so a sequencer reading `done` may set `seq` in the same tick. When the run
    ends (Block.safe), `safe_command` (when given) is sent before the port closes.

    Ports: in target (vector [X, Y, Z, roll]), grip, seq (int), reset (optional); out
    pose (vector [X, Y, Z, roll]), gripper, done (int), fault (int). Sample time:
    inherited. Feedthrough: none.

        robot: {type: ScaraSerial, params: {port: /dev/ttyUSB0, baud: 9600,
                move: "MOVE {x} {y} {z} {r}", decimals: 1, ack: "OK",
                ack_timeout_s: 20, safe_command: "HALT"}}
    """

    abstract = False
    inputs = COMMAND_INPUTS + (
        In("reset", "scalar", feedthrough=False, optional=True, default=0.0,
           doc="a rise from 0 clears the fault (recovery after a timeout)"),)
    outputs = STATUS_OUTPUTS[:-1] + (dataclasses.replace(
        STATUS_OUTPUTS[-1], doc="0 none; 1 out of reach, 2 joint limits, 3 Z range, "
                                "4 not finite, 5 controller error, 6 acknowledgement "
                                "timeout, 7 link lost"),)
    states = ("_seen", "_reset_was")

    baud = Param("int", 9600, min=1, units="bit/s", doc="baud rate")
    move = Param("str", "MOVE {x} {y} {z} {r}",
                 doc="the move line ({x}, {y}, {z}, {r} written with `decimals`; {seq})")
    grip_close = Param("str", "GRIP CLOSE", doc="the line that closes the gripper ({seq})")
    grip_open = Param("str", "GRIP OPEN", doc="the line that opens the gripper ({seq})")
    eol = Param("str", "\n", doc="appended to every line sent")
    ack = Param("str", "OK", doc="the reply when a line's command is complete ({seq})")
    error_prefix = Param("str", "ERR",
                         doc="a reply starting with it is a controller error (empty: none)")
    reply_eol = Param("str", "\n", doc="end of a reply line (a trailing CR is dropped)")
    query = Param("str", "", doc="position query, sent at start and after each command "
                                 "(empty: pose is the last acknowledged target)")
    pose_reply = Param("str", r"POS\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)",
                       doc="regular expression of the query's reply: 4 groups (or x, y, "
                           "z, r) in robot units")
    init = Param("str", "", doc="sent as it is on every (re)connection")
    safe_command = Param("str", "", doc="sent as it is, then eol, when the run ends "
                                        "(e.g. HALT)")
    units_per_mm = Param("float", 1.0, min=0, strict_min=True, units="1/mm",
                         doc="robot units per mm for X, Y, Z")
    units_per_deg = Param("float", 1.0, min=0, strict_min=True, units="1/deg",
                          doc="robot units per degree for the roll")
    decimals = Param("int", 1, min=0, max=6,
                     doc="decimals of the numbers written (0: whole numbers)")
    x_limits_mm = Param("pair", [-650.0, 650.0], units="mm", doc="workspace box: X")
    y_limits_mm = Param("pair", [-650.0, 650.0], units="mm", doc="workspace box: Y")
    z_min_mm = Param("float", -220.0, min=-249.0, max=0.0, units="mm",
                  doc="lowest Z ever commanded (-249 is the table)")
    z_max_mm = Param("float", 0.0, min=-249.0, max=0.0, units="mm",
                  doc="highest Z (0 is the top of the axis travel)")
    roll_limits_deg = Param("pair", [-180.0, 180.0], units="deg", doc="roll joint limits")
    ack_timeout_s = Param("float", 30.0, min=0, strict_min=True, units="s",
                          doc="longest wait for each acknowledgement (a move takes seconds)")
    retries = Param("int", 0, min=0, max=5,
                    doc="resend a line not acknowledged in time (only for a controller "
                        "that takes a repeated absolute command as harmless)")
    recovery = Param("choice", "reset", choices=("reset", "next_seq"),
                     doc="after a timeout or a lost port mid-command, reset: refuse "
                         "seqs until the reset input rises; next_seq: run the next one")
    initial_pose = Param("vector", [400.0, 250.0, 0.0, 0.0], length=4,
                         doc="pose until the robot acknowledges or reports one "
                             "(mm, mm, mm, deg)")
    initial_gripper = Param("int", 0, min=0, max=1, doc="gripper until the first grip")

    # -- configuration -------------------------------------------------------------------
    def _pose_regex(self):
        try:
            regex = re.compile(self.pose_reply)
        except re.error as exc:
            raise self.error(f"{self.pose_reply!r} is not a regular expression ({exc})",
                             param="pose_reply", hint=r'accepted: such as "POS (\S+) (\S+) '
                                                      r'(\S+) (\S+)"') from None
        if not ({"x", "y", "z", "r"} <= set(regex.groupindex) or regex.groups == 4):
            raise self.error(f"{self.pose_reply!r} has {regex.groups} groups",
                             param="pose_reply",
                             hint="accepted: 4 groups (X, Y, Z, roll in that order) or "
                                  "groups named x, y, z and r")
        return regex

    def check(self):
        number = {"x": _SAMPLE_NUMBER, "y": _SAMPLE_NUMBER, "z": _SAMPLE_NUMBER,
                  "r": _SAMPLE_NUMBER, "seq": 1}
        check_format(self.move, number, param="move")
        for name in ("grip_close", "grip_open", "ack"):
            check_format(getattr(self, name), {"seq": 1}, param=name)
        for name in ("init", "safe_command", "query"):
            check_format(getattr(self, name), {}, param=name)
        for name in ("ack", "eol", "reply_eol"):
            if not getattr(self, name):
                raise self.error("is empty", param=name,
                                 hint='accepted: a non-empty text, such as "OK" or "\\n"')
        if self.query:
            self._pose_regex()
        if self.z_min_mm > self.z_max_mm:
            raise self.error(f"z_min_mm {self.z_min_mm:g} is above z_max_mm "
                             f"{self.z_max_mm:g}", param="z_min_mm",
                             hint="give z_min_mm <= z_max_mm")

    def start(self):
        self._seen = 0
        self._reset_was = False
        self._compiled_pose = self._pose_regex() if self.query else None
        self._lock = threading.Lock()
        self._phase = None        # None (idle), "move", "grip" or "query": awaiting a reply
        self._command = None      # (seq, target as written, grip) of the command in flight
        self._line = b""          # the line in flight (resent on a retry)
        self._expected = ""       # its acknowledgement
        self._deadline = math.inf
        self._tries_left = 0
        self._fault = 0
        self._latched = False
        self._done = 0
        self._pose = [float(v) for v in self.initial_pose]
        self._gripper = float(self.initial_gripper)
        self._counts = {"robot_commands": 0, "completed": 0, "refused": 0, "timeouts": 0,
                        "error_replies": 0, "resent": 0, "unparsed": 0, "late_replies": 0}
        self._last_reply = ""
        self._safed = False
        self._close_link()
        self._open_link(self._make_link(on_line=self._reply, on_connect=self._connected,
                                        eol=self.reply_eol.encode(), read_timeout=0.01))
        if self.query:
            with self._lock:
                self._send(None, "query", self.query, "")

    def _connected(self, port):
        if self.init:
            port.write(self.init.encode())
            port.flush()

    # -- the tick --------------------------------------------------------------------------
    def output(self, target, grip, seq, reset=0.0):
        self._check_link()
        with self._lock:
            if self._phase is not None and time.monotonic() >= self._deadline:
                self._no_reply()
            return np.array(self._pose), self._gripper, self._done, self._fault

    def update(self, target, grip, seq, reset=0.0):
        rising = bool(reset) and not self._reset_was
        self._reset_was = bool(reset)
        if rising:
            self._clear()
        if not math.isfinite(seq):
            raise self.error(f"input 'seq' is {seq!r} at t = {self.time:g} s",
                             hint="accepted: a whole command number")
        seq = int(seq)
        if seq == self._seen:
            return
        wanted = np.asarray(target, dtype=float).ravel()
        if wanted.size != 4:
            raise self.error(f"input 'target' has {wanted.size} values",
                             hint="accepted: [X, Y, Z, roll] (mm, mm, mm, deg)")
        with self._lock:
            if self._phase is not None:
                return  # taken, with the inputs of that tick, once the robot is idle
            self._seen = seq
            self._take(seq, wanted, float(grip))

    def _take(self, seq, wanted, grip):
        if self._latched:
            self._counts["refused"] += 1
            self.warn(f"command {seq} refused: fault {self._fault} is latched until the "
                      "reset input rises")
            return
        written = self._written(wanted) if np.isfinite(wanted).all() else None
        problem = self._refusal(wanted, grip) or self._refusal(written[1], grip, " as written")
        if problem is None and not self._link.connected:
            problem = FAULT_LINK, f"serial port '{self.port}' is down"
        if problem is not None:
            self._counts["refused"] += 1
            self._fault = problem[0]
            self.warn(f"command {seq} refused, nothing sent (fault {problem[0]}): "
                      f"{problem[1]}")
            return
        fields, as_written = written
        self._fault = 0
        self._counts["robot_commands"] += 1
        self._command = (seq, as_written, 1.0 if grip >= 0.5 else 0.0)
        self._send(seq, "move", render(self.move, seq=seq, **fields),
                   render(self.ack, seq=seq))

    def _written(self, wanted):
        """The template's fields (text) and the values they say, in mm and deg."""
        fields, values = {}, []
        for name, value in zip("xyzr", wanted):
            per_unit = self.units_per_deg if name == "r" else self.units_per_mm
            text = f"{value * per_unit:.{self.decimals}f}"
            if float(text) == 0.0:
                text = text.lstrip("-")  # -0.0 rounds to "-0": the robot gets "0"
            fields[name] = text
            values.append(float(text) / per_unit)
        return fields, np.array(values)

    def _refusal(self, target, grip, how=""):
        """(fault, reason) for a command that must not be sent, or None."""
        if not (np.isfinite(target).all() and math.isfinite(grip)):
            return FAULT_NOT_FINITE, (f"target {[float(v) for v in target]}, grip {grip:g}"
                                      " are not finite")
        x, y, z, r = (float(v) for v in target)
        if z < self.z_min_mm:
            return FAULT_Z_RANGE, f"Z {z:g} mm{how} is below z_min_mm {self.z_min_mm:g} mm"
        for name, value, limits, units, code in (
                ("X", x, self.x_limits_mm, "mm", FAULT_UNREACHABLE),
                ("Y", y, self.y_limits_mm, "mm", FAULT_UNREACHABLE),
                ("Z", z, (self.z_min_mm, self.z_max_mm), "mm", FAULT_Z_RANGE),
                ("roll", r, self.roll_limits_deg, "deg", FAULT_JOINT_LIMITS)):
            lo, hi = float(limits[0]), float(limits[1])
            if not lo <= value <= hi:
                return code, (f"{name} {value:g} {units}{how} is outside "
                              f"[{lo:g}, {hi:g}] {units}")
        return None

    def _clear(self):
        with self._lock:
            if self._phase is None:
                self._latched = False
                self._fault = 0

    # -- the line in flight (under self._lock; the link thread and the tick) ----------------
    def _send(self, seq, phase, text, expected):
        self._phase = phase
        self._line = (text + self.eol).encode()
        self._expected = expected
        self._deadline = time.monotonic() + self.ack_timeout_s
        self._tries_left = self.retries
        self._link.put("robot", self._line, absolute=False)  # never resent on reconnection

    def _what(self):
        seq = self._command[0] if self._command else None
        line = self._line.decode("ascii", "replace").rstrip("\r\n")
        if self._phase == "query":
            return f"the position query {line!r}"
        return f"command {seq}'s {self._phase} line {line!r}"

    def _no_reply(self):
        if self._tries_left > 0:
            self._tries_left -= 1
            self._counts["resent"] += 1
            self._deadline = time.monotonic() + self.ack_timeout_s
            self._link.put("robot", self._line, absolute=False)
            return
        self._counts["timeouts"] += 1
        self._fail(FAULT_TIMEOUT, f"no reply to {self._what()} within "
                                  f"{self.ack_timeout_s:g} s")

    def _fail(self, code, reason):
        latch = code in (FAULT_TIMEOUT, FAULT_LINK) and self.recovery == "reset"
        self._latched = self._latched or latch
        self._fault = code
        self._phase = None
        self._command = None
        then = ("later commands are refused until the reset input rises" if latch else
                "the next new seq is tried")
        self.warn(f"fault {code}: {reason}; not resent, {then}")

    def _reply(self, raw):
        text = raw.decode("ascii", "replace").strip()
        if not text:
            return
        with self._lock:
            self._last_reply = text
            if self.error_prefix and text.startswith(self.error_prefix):
                self._counts["error_replies"] += 1
                if self._phase is None:
                    self.warn(f"the controller replied {text!r} with no command in flight")
                else:
                    self._fail(FAULT_CONTROLLER, f"the controller replied {text!r} to "
                                                 f"{self._what()}")
            elif self._phase in ("move", "grip") and text == self._expected:
                self._acknowledged()
            elif self._compiled_pose is not None and self._pose_from(text):
                if self._phase == "query":
                    self._phase = None
            elif self._phase is None and text == self._expected:
                self._counts["late_replies"] += 1  # after its timeout: dropped
            else:
                self._counts["unparsed"] += 1

    def _acknowledged(self):
        seq, as_written, grip = self._command
        if self._phase == "move":
            self._pose = [float(v) for v in as_written]
            self._send(seq, "grip", render(self.grip_close if grip else self.grip_open,
                                           seq=seq), self._expected)
            return
        self._gripper = grip
        self._done = seq
        self._counts["completed"] += 1
        self._command = None
        self._phase = None
        if self.query:
            self._send(seq, "query", self.query, "")

    def _pose_from(self, text):
        match = self._compiled_pose.search(text)
        if match is None:
            return False
        names = ("x", "y", "z", "r") if "r" in self._compiled_pose.groupindex else (1, 2, 3, 4)
        try:
            values = [float(match.group(n)) for n in names]
        except (TypeError, ValueError):
            return False
        if not all(map(math.isfinite, values)):
            return False
        scale = (self.units_per_mm,) * 3 + (self.units_per_deg,)
        self._pose = [v / s for v, s in zip(values, scale)]
        return True

    def _link_state(self, up, error):
        super()._link_state(up, error)
        if not up:
            with self._lock:
                if self._phase is not None:
                    self._fail(FAULT_LINK, f"serial port '{self.port}' lost waiting for a "
                                           f"reply to {self._what()}")

    # -- statistics and the end of the run --------------------------------------------------
    def stats(self):
        stats = super().stats()
        lock = getattr(self, "_lock", None)
        if lock is not None:
            with lock:
                stats.update(self._counts, phase=self._phase or "idle", fault=self._fault,
                             latched=self._latched, done=self._done,
                             last_reply=self._last_reply)
        return stats

    def safe(self):
        """Send safe_command (when given), once per run."""
        if self._link is None or self._safed or not self.safe_command:
            return
        self._safed = True
        self._link.put("safe", (self.safe_command + self.eol).encode(), absolute=False)

    def stop(self):
        self.safe()  # when the scheduler has not called it already
        self._close_link()
