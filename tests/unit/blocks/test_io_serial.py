"""Serial devices against fake peers on pseudo-terminal pairs: the exact bytes sent.

The block opens the slave side by name (through a symlink the test can re-point, as
/dev/serial/by-id names are); the fake board reads the master side."""
import math
import os
import select
import threading
import time
import tty

import pytest
from servolink.runtime.api import registry
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api.errors import GraphError
from servolink.runtime.run.pacing import TickStats
from servolink.runtime.api.sampletime import Rate, exact
from servolink.runtime.run.scheduler import RunError, Simulator
from servolink.runtime.api.testing import _Clock


class FakePeer:
    """The device end of a pty pair: records every byte; `respond(chunk)` may answer."""

    def __init__(self, respond=None):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.name = os.ttyname(self.slave)
        self.respond = respond
        self.data = bytearray()
        self._lock = threading.Lock()
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop:
            ready, _, _ = select.select([self.master], [], [], 0.02)
            if not ready:
                continue
            try:
                chunk = os.read(self.master, 4096)
            except OSError:
                time.sleep(0.01)
                continue
            with self._lock:
                self.data += chunk
            if self.respond is not None:
                reply = self.respond(chunk)
                if reply:
                    os.write(self.master, reply)

    def send(self, data: bytes):
        os.write(self.master, data)

    def received(self) -> bytes:
        with self._lock:
            return bytes(self.data)

    def wait_for(self, expected: bytes, timeout=30.0) -> bytes:  # a hang guard
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if expected in self.received():
                break
            time.sleep(0.005)
        return self.received()

    def disappear(self):
        self._stop = True
        self._thread.join()
        os.close(self.master)
        os.close(self.slave)


def firmata_board(chunk):
    """StandardFirmata's answer to a version query: REPORT_VERSION 2.5."""
    return b"\xf9\x02\x05" * chunk.count(b"\xf9")


def block(type_name, Ts=0.1, **params):
    cls = registry.get(type_name)
    b = cls(f"test_{type_name.lower()}", params)
    b.rate = Rate(exact(Ts))
    b.Ts = float(exact(Ts))
    b._clock = _Clock(exact(Ts))
    b.connected = frozenset(p.name for p in b.input_ports())
    b.configure()
    return b


def tick(b, k, *inputs):
    """One tick, then wait until the link has written it (so nothing is coalesced)."""
    b._clock.tick = k
    out = b.output(*inputs)
    b.update(*inputs)
    assert b._link.flush(2.0)
    return out


# -- ServoSerial, line protocol ---------------------------------------------------------

def test_line_servo_exact_bytes_limits_rate_quantization_and_safe_value(tmp_path, peers):
    port = tmp_path / "ttyFAKE"
    peer = peers(link=port)
    b = block("ServoSerial", Ts=0.1, port=str(port), channel=[1, 2], min_deg=10,
              max_deg=170, step_deg=0.5, max_rate_deg_s=20, safe_angle_deg=90,
              template="S{channel}:{angle:.1f}\n", init="HELLO\n")
    b.start()
    outs = [tick(b, 0, [90, 5]),        # clamp 5 -> 10; the first command is not limited
            tick(b, 1, [100, 10.7]),    # +2 deg/tick: 92; 10.7 quantized to 10.5
            tick(b, 2, [100, 10.7]),    # 94; S2 unchanged (10.5), so not sent
            tick(b, 3, [93.3, 200])]    # 93.3 -> 93.5; 200 -> 170, limited to 12.7 -> 12.5
    assert outs == [([90.0, 10.0], True), ([92.0, 10.5], True), ([94.0, 10.5], True),
                    ([93.5, 12.5], True)]
    b.stop()  # safe value, no rate limit
    assert peer.wait_for(b"S2:90.0\n") == (
        b"HELLO\n" b"S1:90.0\nS2:10.0\n" b"S1:92.0\nS2:10.5\n" b"S1:94.0\n"
        b"S1:93.5\nS2:12.5\n" b"S1:90.0\nS2:90.0\n")


def test_line_servo_scalar_with_a_quantization_grid_off_the_limits(tmp_path, peers):
    peer = peers()
    b = block("ServoSerial", port=peer.name, channel=4, min_deg=1, max_deg=100, step_deg=3,
              template="#{channel}P{angle:.0f}\r")
    b.start()
    # 0 -> 1 -> grid 0 is below the limit -> 3; 100 -> 99; 50.9 -> 51; 52.4 -> 51 (same)
    outs = [tick(b, k, a)[0] for k, a in enumerate([0, 100, 50.9, 52.4])]
    assert outs == [3.0, 99.0, 51.0, 51.0]
    b.stop()  # no safe_angle_deg: nothing more is sent
    time.sleep(0.05)
    assert peer.received() == b"#4P3\r#4P99\r#4P51\r"


def test_loop_url_works(tmp_path):
    b = block("ServoSerial", port="loop://", template="A{angle:.2f};")
    b.start()
    tick(b, 0, 12.345)
    assert b._link._port.read(6) == b"A12.35"  # loop:// reads back what was written
    b.stop()


# -- errors -----------------------------------------------------------------------------

def test_a_port_that_cannot_be_opened_is_an_error_naming_block_port_and_accepted():
    b = block("ServoSerial", port="/dev/ttyNOPE9")
    with pytest.raises(GraphError) as info:
        b.start()
    text = str(info.value)
    assert "test_servoserial" in text and "/dev/ttyNOPE9" in text and "57600" in text
    assert "loop://" in text and "socket://" in text  # what is accepted


def test_bad_template_and_limits_are_build_errors():
    with pytest.raises(GraphError, match=r"uses the field \{pos\}.*\{channel\}"):
        block("ServoSerial", port="loop://", template="S{pos}\n")
    with pytest.raises(GraphError, match="min_deg"):
        block("ServoSerial", port="loop://", min_deg=100, max_deg=10)
    with pytest.raises(GraphError, match="whole degrees"):
        block("ServoSerial", port="loop://", protocol="firmata", channel=9, step_deg=0.5)
    with pytest.raises(GraphError, match=r"channel.*pin 0 is the board's serial line.*9"):
        block("ServoSerial", port="loop://", protocol="firmata")
    with pytest.raises(GraphError, match="2 values for 3 channels"):
        block("ServoSerial", port="loop://", channel=[1, 2, 3], min_deg=[0, 1])


def test_wrong_number_of_angles_names_the_channels(tmp_path):
    b = block("ServoSerial", port="loop://", channel=[5, 6])
    b.start()
    with pytest.raises(GraphError, match=r"3 values for 2 channels \[5, 6\]"):
        b.output([1, 2, 3])
    b.stop()


# -- faults: the peer disappears and comes back -------------------------------------------

def servo_graph(write_graph, port, extra=""):
    return write_graph(f"""
        servolink: 1
        rate: 0.01
        blocks:
          t: {{type: Clock}}
          servo: {{type: ServoSerial, params: {{port: "{port}", template: "{{angle:.2f}}\\n",
                  retry_s: 0.02, retry_max_s: 0.1{extra}}}}}
        links:
          - t.y -> servo.angle_deg
        """)


def run_until(sim, condition, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sim.advance(1)
        if condition():
            return True
        time.sleep(0.005)
    return False


def test_peer_disappears_and_comes_back_graph_keeps_ticking_and_reconnects(
        tmp_path, peers, write_graph, capsys):
    port = tmp_path / "ttyACM-by-id"
    first = peers(link=port)
    sim = Simulator(compile_file(servo_graph(write_graph, port)),
                    log=["servo.sent_deg", "servo.link_up"])
    servo = next(cb.block for cb in sim.model.blocks if cb.path == "servo")
    sim.start()
    sim.advance(3)
    assert servo._link.flush(2.0)
    # The latest command per channel: ticks the link thread had no time for coalesce.
    assert first.wait_for(b"0.02\n").endswith(b"0.02\n")
    first.disappear()
    assert run_until(sim, lambda: not servo.stats()["connected"])  # the graph keeps ticking
    down = servo.stats()
    assert down["state"] == "down" and down["faults"] == 1 and down["last_error"]
    run_stats = TickStats(sim)  # what --mode realtime prints and /api/stats serves
    assert list(run_stats.device_stats()) == ["servo"]
    assert run_stats.device_stats()["servo"]["faults"] == 1
    assert run_stats.device_stats()["servo"]["connected"] is False
    sim.advance(5)  # still ticking while the port is gone (the symlink dangles)
    second = peers(link=port)
    assert run_until(sim, lambda: servo.stats()["connected"])
    ticks = sim.next_tick
    assert servo._link.flush(2.0)
    stats = servo.stats()
    assert stats["reconnects"] == 1 and stats["opens"] == 2 and stats["down_s"] > 0
    sim.stop()
    summary = run_stats.summary()  # after stop: the closed link's last counters
    servo_line = next(line for line in summary.splitlines() if line.startswith("  servo: "))
    assert "faults 1," in servo_line and "reconnects 1," in servo_line
    assert "opens 2," in servo_line
    # The new peer gets the latest angle (resent on reconnection), then each new one.
    last = f"{(ticks - 1) * 0.01:.2f}\n".encode()
    assert second.wait_for(last).endswith(last)
    rec = sim.recorded()
    assert len(rec["servo.sent_deg"][1]) == ticks  # nothing lost in the logs
    assert list(rec["servo.sent_deg"][1]) == pytest.approx([k * 0.01 for k in range(ticks)])
    up = list(rec["servo.link_up"][1])
    assert up[:3] == [True] * 3 and False in up and up[-1]
    err = capsys.readouterr().err
    assert f"servo: serial port '{port}' lost" in err and "reconnected" in err


def test_on_link_loss_stop_ends_the_run_naming_the_port(tmp_path, peers, write_graph):
    port = tmp_path / "ttyUSB-by-id"
    peer = peers(link=port)
    sim = Simulator(compile_file(servo_graph(write_graph, port, ", on_link_loss: stop")))
    sim.start()
    sim.advance(2)
    peer.disappear()
    with pytest.raises(RunError, match=rf"servo.*serial port '{port}' lost"):
        run_until(sim, lambda: False)
    sim.stop()


# -- ServoSerial, Firmata ---------------------------------------------------------------

def test_firmata_servo_exact_bytes_handshake_config_angles_and_safe_value(peers):
    board = peers(respond=firmata_board)
    b = block("ServoSerial", port=board.name, protocol="firmata", channel=[9, 20],
              min_pulse_us=600, max_pulse_us=2400, max_deg=175, safe_angle_deg=[90, 0])
    b.start()
    assert b.firmata_version == (2, 5)
    outs = [tick(b, 0, [90.4, 45]),     # whole degrees: 90, 45
            tick(b, 1, [170.6, 45]),    # 171 = 0x01 0x2B in 7-bit halves; pin 20 unchanged
            tick(b, 2, [181, 45.5])]    # 181 -> 175 (max_deg); 45.5 rounds half up to 46
    assert [o[0] for o in outs] == [[90.0, 45.0], [171.0, 45.0], [175.0, 46.0]]
    b.stop()
    expected = bytes([
        0xF9,                                           # REPORT_VERSION query (answered 2.5)
        0xF4, 9, 0x04,                                  # SET_PIN_MODE 9 SERVO
        0xF0, 0x70, 9, 0x58, 0x04, 0x60, 0x12, 0xF7,    # SERVO_CONFIG 9, 600 us, 2400 us
        0xF4, 20, 0x04,
        0xF0, 0x70, 20, 0x58, 0x04, 0x60, 0x12, 0xF7,
        0xE9, 90, 0,                                    # ANALOG_MESSAGE pin 9: 90
        0xF0, 0x6F, 20, 45, 0, 0xF7,                    # EXTENDED_ANALOG pin 20: 45
        0xE9, 0x2B, 0x01,                               # 171
        0xE9, 0x2F, 0x01,                               # 175
        0xF0, 0x6F, 20, 46, 0, 0xF7,                    # 46
        0xE9, 90, 0,                                    # safe values: 90 and 0
        0xF0, 0x6F, 20, 0, 0, 0xF7])
    assert board.wait_for(expected[-6:]) == expected


def test_firmata_board_that_never_answers_is_an_error_naming_the_port(peers):
    silent = peers()
    b = block("ServoSerial", port=silent.name, protocol="firmata", channel=9,
              handshake_s=0.2)
    with pytest.raises(GraphError) as info:
        b.start()
    text = str(info.value)
    assert silent.name in text and "(Firmata)" in text
    assert "no Firmata version report within 0.2 s (got nothing)" in text
    assert "StandardFirmata" in text


def test_firmata_boot_report_is_accepted_before_the_query_is_answered(peers):
    # A board reset by the port opening sends its version and firmware name at boot.
    booting = peers()
    b = block("ServoSerial", port=booting.name, protocol="firmata", channel=3)
    threading.Timer(0.1, booting.send,
                    [b"\xf9\x02\x05\xf0\x79\x02\x05S\x00F\x00\xf7"]).start()
    b.start()
    assert b.firmata_version == (2, 5)
    tick(b, 0, 10)
    b.stop()
    assert booting.wait_for(b"\xe3\x0a\x00").endswith(b"\xe3\x0a\x00")


# -- StepperSerial: the ranging paper's board, as configuration ---------------------------

PAPER_BOARD = ('{cw: "a{steps}", ccw: "b{steps}"}', '{cw: "c{steps}", ccw: "d{steps}"}')


def test_stepper_paper_protocol_exact_bytes(peers):
    mcu = peers()
    b = block("StepperSerial", port=mcu.name,
              templates=[{"cw": "a{steps}", "ccw": "b{steps}"},
                         {"cw": "c{steps}", "ccw": "d{steps}"}],
              aux_on="x", aux_off="y", safe_command="y", max_steps_per_tick=50)
    b.start()
    outs = [tick(b, 0, [10, -5], None),     # right 10 cw, left 5 ccw
            tick(b, 1, [0, 3], True),       # left 3 cw; buzzer on
            tick(b, 2, [-2.6, 0], True),    # -2.6 -> -3 (0.4 carried); buzzer unchanged
            tick(b, 3, [0.5, 80], False),   # 0.5 + 0.4 -> 1; 80 clipped to 50; buzzer off
            tick(b, 4, [0.2, 0], False)]    # 0.2 - 0.1 -> 0: nothing sent
    assert [o[0] for o in outs] == [[10, -5], [10, -2], [7, -2], [8, 48], [8, 48]]
    b.stop()  # safe_command
    assert mcu.wait_for(b"y\ny\n") == (b"a10\nd5\n" b"c3\nx\n" b"b3\n" b"a1\nc50\ny\n"
                                        b"y\n")


def test_stepper_commands_piling_up_are_summed_not_lost(peers):
    mcu = peers()
    b = block("StepperSerial", port=mcu.name, templates={"cw": "+{steps};", "ccw": "-{steps};"},
              end="")
    b.start()
    with b._link._cond:  # hold the link thread: the ticks queue up behind it
        for k, s in enumerate([5, 7, -2]):
            b._clock.tick = k
            b.output(s)
            b.update(s)
    assert b._link.flush(2.0)
    b.stop()
    assert mcu.wait_for(b"+10;") == b"+10;"
    assert b.stats()["state"] == "closed"


def test_stepper_bad_templates_say_what_is_accepted():
    with pytest.raises(GraphError, match=r"templates': item 1: unknown key 'left'"):
        block("StepperSerial", port="loop://", templates=[{"cw": "a{steps}", "ccw": "b"},
                                                         {"left": "c"}])
    with pytest.raises(GraphError, match=r"uses the field \{n\}"):
        block("StepperSerial", port="loop://", templates={"cw": "a{n}", "ccw": "b{steps}"})


def test_stepper_in_a_graph_safe_command_through_the_scheduler(peers, write_graph):
    mcu = peers()
    path = write_graph(f"""
        servolink: 1
        rate: 0.1
        blocks:
          k: {{type: Constant, params: {{value: [2, -1]}}}}
          buzz: {{type: Constant, params: {{value: 1}}}}
          eyes: {{type: StepperSerial, params: {{port: "{mcu.name}",
                  templates: [{PAPER_BOARD[0]}, {PAPER_BOARD[1]}],
                  aux_on: "x", aux_off: "y", safe_command: "y"}}}}
        links:
          - k.y -> eyes.steps
          - buzz.y -> eyes.aux
        """)
    sim = Simulator(compile_file(path), log=["eyes.position"])
    assert sim.run(steps=3) == 3
    lines = mcu.wait_for(b"y\n").decode().split()
    # Ticks faster than the link thread are summed per motor: every step arrives.
    assert sum(int(c[1:]) for c in lines if c[0] == "a") == 6
    assert sum(int(c[1:]) for c in lines if c[0] == "d") == 3
    assert {c[0] for c in lines} == {"a", "d", "x", "y"}
    assert lines.count("x") == 1 and lines[-1] == "y"  # aux on change; safe_command last
    assert [list(p) for p in sim.recorded()["eyes.position"][1]] == [[2, -1], [4, -2],
                                                                     [6, -3]]


def test_stepper_steps_while_the_link_is_down_are_dropped_and_counted(tmp_path, peers):
    port = tmp_path / "ttyMCU"
    first = peers(link=port)
    b = block("StepperSerial", port=str(port), retry_s=0.02, retry_max_s=0.05)
    b.start()
    tick(b, 0, 4)
    assert first.wait_for(b"a4\n") == b"a4\n"
    first.disappear()
    k = 1
    while b.stats()["connected"] and k < 500:
        b._clock.tick = k
        b.output(1)
        b.update(1)
        time.sleep(0.005)
        k += 1
    assert b.stats()["faults"] == 1
    for _ in range(3):  # the motor cannot move: these are lost, and counted
        b._clock.tick = k
        assert b.output(2)[1] is False
        b.update(2)
        k += 1
    assert b.stats()["dropped"] >= 3
    second = peers(link=port)
    deadline = time.monotonic() + 30  # a hang guard: the loop ends on the state
    while not b.stats()["connected"] and time.monotonic() < deadline:
        time.sleep(0.01)
    assert b.stats()["reconnects"] == 1
    tick(b, k, -7)
    b.stop()
    assert second.wait_for(b"b7\n") == b"b7\n"  # nothing replayed from the outage


# -- UltrasonicSerial -------------------------------------------------------------------

def wait_reading(b, expected, timeout=30.0, valid=None):
    """Output until the distance is `expected` (and valid is `valid`, unless None); the
    timeout only guards against a hang."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = b.output()
        if out[0] == pytest.approx(expected) and valid in (None, out[1]):
            return out
        time.sleep(0.005)
    return b.output()


def test_ultrasonic_parses_lines_from_the_pty_and_keeps_the_latest(peers):
    sonar = peers()
    b = block("UltrasonicSerial", port=sonar.name, max_age_s=math.inf)
    b.start()
    assert b.output() == (0.0, False, math.inf)  # nothing read yet
    sonar.send(b"D123\r\n")
    assert wait_reading(b, 0.123)[:2] == (0.123, True)
    sonar.send(b"hello\nD0\n")  # a line that does not match; 0 is "no echo"
    assert wait_reading(b, 0.0)[:2] == (0.0, False)
    assert b.stats()["unparsed"] == 1
    sonar.send(b"D 45")  # half a line: not read until its end arrives
    time.sleep(0.05)
    assert b.output()[0] == 0.0
    sonar.send(b"6\nD2000\nD1500\n")  # only the latest counts
    assert wait_reading(b, 1.5)[:2] == (1.5, True)
    assert b.stats()["lines_read"] == 6
    b.stop()


def test_ultrasonic_centimetres_on_request_and_stale_readings(peers):
    sonar = peers(respond=lambda chunk: b"87 cm\r\n" * chunk.count(b"?"))
    b = block("UltrasonicSerial", port=sonar.name, pattern=r"(\d+) ?cm", scale=0.01,
              request="?", max_age_s=0.3)
    b.start()
    # the board answers every request, so a valid reading comes however busy the machine
    distance, valid, age = wait_reading(b, 0.87, valid=True)
    assert (distance, valid) == (0.87, True) and age <= 0.3  # valid: no older than max_age_s
    assert sonar.received().startswith(b"?")
    sonar.respond = None  # the board stops answering: the reading goes stale
    time.sleep(0.35)
    distance, valid, age = b.output()
    assert distance == 0.87 and valid is False and age > 0.3
    b.stop()


def test_ultrasonic_pattern_without_a_group_is_a_build_error():
    with pytest.raises(GraphError, match="has no group for the number"):
        block("UltrasonicSerial", port="loop://", pattern=r"D\d+")
    with pytest.raises(GraphError, match="is not a regular expression"):
        block("UltrasonicSerial", port="loop://", pattern=r"D(\d+")


def test_ultrasonic_over_loop_url_reads_what_it_requests():
    b = block("UltrasonicSerial", port="loop://", request="D321\n")  # echoed back
    b.start()
    assert wait_reading(b, 0.321)[:2] == (0.321, True)
    b.stop()


def test_ultrasonic_reader_detects_the_loss_and_reconnects(tmp_path, peers):
    port = tmp_path / "ttySONAR"
    first = peers(link=port)
    b = block("UltrasonicSerial", port=str(port), retry_s=0.02, retry_max_s=0.05,
              max_age_s=math.inf)
    b.start()
    first.send(b"D500\n")
    assert wait_reading(b, 0.5)[:2] == (0.5, True)
    first.disappear()  # no write needed: the reader sees the hang-up
    deadline = time.monotonic() + 30  # a hang guard: the loop ends on the state
    while b.stats()["connected"] and time.monotonic() < deadline:
        time.sleep(0.01)
    assert b.stats()["faults"] == 1
    assert b.output()[:2] == (0.5, False)  # the last reading, not valid while down
    second = peers(link=port)
    while not b.stats()["connected"] and time.monotonic() < deadline:
        time.sleep(0.01)
    second.send(b"D250\n")
    assert wait_reading(b, 0.25)[:2] == (0.25, True)
    assert b.stats()["reconnects"] == 1
    b.stop()


# -- Firmata over socket:// and after a reconnection --------------------------------------

def test_firmata_over_a_socket_url(tmp_path):
    import socket
    server = socket.create_server(("127.0.0.1", 0))
    got = bytearray()
    done = threading.Event()

    def board():
        conn, _ = server.accept()
        conn.settimeout(3)
        with conn:
            while not done.is_set():
                try:
                    chunk = conn.recv(4096)
                except TimeoutError:
                    break
                if not chunk:
                    break
                got.extend(chunk)
                if b"\xf9" in chunk:
                    conn.sendall(b"\xf9\x02\x05")

    thread = threading.Thread(target=board, daemon=True)
    thread.start()
    b = block("ServoSerial", port=f"socket://127.0.0.1:{server.getsockname()[1]}",
              protocol="firmata", channel=5)
    b.start()
    tick(b, 0, 33)
    b.stop()
    deadline = time.monotonic() + 30  # a hang guard: the loop ends on the state
    while not got.endswith(b"\xe5\x21\x00") and time.monotonic() < deadline:
        time.sleep(0.01)
    done.set()
    server.close()
    assert bytes(got) == (b"\xf9" b"\xf4\x05\x04" b"\xf0\x70\x05\x20\x04\x60\x12\xf7"
                          b"\xe5\x21\x00")


def test_firmata_reconnection_repeats_handshake_and_config_then_the_latest_angle(
        tmp_path, peers):
    port = tmp_path / "ttyFIRMATA"
    first = peers(respond=firmata_board, link=port)
    b = block("ServoSerial", port=str(port), protocol="firmata", channel=9,
              retry_s=0.02, retry_max_s=0.05)
    b.start()
    tick(b, 0, 60)
    assert first.wait_for(b"\xe9\x3c\x00").endswith(b"\xe9\x3c\x00")
    first.disappear()
    k = 1
    while b.stats()["connected"] and k < 500:
        b._clock.tick = k
        last = int(b.output(60 + k % 100)[0])
        b.update(60 + k % 100)
        time.sleep(0.005)
        k += 1
    second = peers(respond=firmata_board, link=port)
    deadline = time.monotonic() + 30  # a hang guard: the loop ends on the state
    while not b.stats()["connected"] and time.monotonic() < deadline:
        time.sleep(0.01)
    assert b._link.flush(2.0)
    expected = (b"\xf9" b"\xf4\x09\x04" b"\xf0\x70\x09\x20\x04\x60\x12\xf7"
                + bytes([0xE9, last & 0x7F, last >> 7]))
    assert second.wait_for(expected) == expected
    b.stop()
