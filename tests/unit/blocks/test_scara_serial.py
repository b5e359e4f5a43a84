"""ScaraSerial against a fake robot controller on a pseudo-terminal pair: the exact bytes
of moves and grips, done only after both acknowledgements, a silent controller's
timeout, an error reply, the refusals that send nothing, the safe command at the end.

The expected lines are written out by hand from the targets: the numbers are the
target times units_per_mm (units_per_deg for the roll), rounded to `decimals` (350.26 at
1 decimal is 350.3; 3502.6 at 0 decimals is 3503). Waits loop on the block's outputs
with a generous guard against a hang; nothing asserts how long anything took."""
import math
import time

import numpy as np
import pytest
from servolink.blocks.io import scara_serial
from servolink.blocks.io.scara_serial import (FAULT_CONTROLLER, FAULT_JOINT_LIMITS,
                                              FAULT_LINK, FAULT_NOT_FINITE, FAULT_TIMEOUT,
                                              FAULT_UNREACHABLE, FAULT_Z_RANGE)
from servolink.runtime.api.errors import GraphError
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator

from tests.unit.blocks.test_io_serial import block

GUARD_S = 10.0  # only against a hang: the loops end as soon as the condition holds
PICK = [350.26, -120.04, -200.0, 48.5]


class Controller:
    """The robot controller's side: `answer(line)` gives the reply text to each line
    received (None: silent); every line is kept in `lines`."""

    def __init__(self, answer=None, eol="\n"):
        self.answer, self.eol, self.buffer, self.lines = answer, eol, "", []

    def __call__(self, chunk):
        self.buffer += chunk.decode()
        replies = ""
        while self.eol in self.buffer:
            line, self.buffer = self.buffer.split(self.eol, 1)
            self.lines.append(line)
            reply = self.answer(line) if self.answer else None
            replies += reply or ""
        return replies.encode()


@pytest.fixture
def scara(peers):
    """Make ScaraSerial blocks; each is stopped before the ptys close, so that a failed
    test's block cannot reconnect to the next test's pty (pty names are reused)."""
    made = []

    def make(**params):
        made.append(block("ScaraSerial", **params))
        return made[-1]

    yield make
    for robot in made:
        robot.stop()


def always_ok(line):
    return "OK\r\n"


class Ticks:
    """Start the block, then output and update at successive ticks, with the same
    inputs."""

    def __init__(self, robot):
        self.robot, self.k = robot, 0
        robot.start()

    def once(self, target, grip, seq, reset=0.0):
        self.robot._clock.tick = self.k
        self.k += 1
        out = self.robot.output(target, grip, seq, reset)
        self.robot.update(target, grip, seq, reset)
        return out

    def until(self, condition, *inputs):
        deadline = time.monotonic() + GUARD_S
        out = self.once(*inputs)
        while not condition(out) and time.monotonic() < deadline:
            time.sleep(0.002)
            out = self.once(*inputs)
        return out


def done(n):
    return lambda out: out[2] == n


def fault(code):
    return lambda out: out[3] == code


def written_settled(peer, wait_s=0.2):
    """What the controller has received once nothing more came for wait_s (used where
    the block must send nothing: there is no event to wait for)."""
    before = None
    while before != peer.received():
        before = peer.received()
        time.sleep(wait_s)
    return before


def test_move_then_grip_exact_bytes_done_only_after_both_acknowledgements(scara, peers):
    robot_side = peers()  # silent: the test sends each acknowledgement itself
    robot = scara(port=robot_side.name, initial_pose=[300, 400, 0, 18])
    ticks = Ticks(robot)
    pose, gripper, done_seq, code = ticks.once(PICK, 1, 0)  # seq 0 is no command
    assert list(pose) == [300, 400, 0, 18] and (gripper, done_seq, code) == (0.0, 0, 0)
    ticks.once(PICK, 1, 1)
    move = b"MOVE 350.3 -120.0 -200.0 48.5\n"
    assert robot_side.wait_for(move) == move
    for _ in range(20):  # no acknowledgement yet: nothing completes, pose unchanged
        pose, gripper, done_seq, code = ticks.once(PICK, 1, 1)
        assert list(pose) == [300, 400, 0, 18] and (gripper, done_seq, code) == (0.0, 0, 0)
    robot_side.send(b"OK\r\n")
    assert robot_side.wait_for(move + b"GRIP CLOSE\n") == move + b"GRIP CLOSE\n"
    pose, gripper, done_seq, code = ticks.once(PICK, 1, 1)
    assert list(pose) == [350.3, -120.0, -200.0, 48.5]  # the target as written
    assert (gripper, done_seq) == (0.0, 0)  # the grip is not acknowledged yet
    robot_side.send(b"OK\n")
    pose, gripper, done_seq, code = ticks.until(done(1), PICK, 1, 1)
    assert (gripper, done_seq, code) == (1.0, 1, 0)
    # -219.96 is written -220.0 (at z_min, allowed); -0.04 deg is written 0.0, not -0.0
    place = [-80.0, 400.0, -219.96, -0.04]
    ticks.once(place, 0, 2)
    assert robot_side.wait_for(b"MOVE -80.0 400.0 -220.0 0.0\n").endswith(
        b"MOVE -80.0 400.0 -220.0 0.0\n")
    robot_side.send(b"OK\n")
    assert robot_side.wait_for(b"GRIP OPEN\n").endswith(b"GRIP OPEN\n")
    robot_side.send(b"OK\n")
    pose, gripper, done_seq, code = ticks.until(done(2), place, 0, 2)
    assert list(pose) == [-80.0, 400.0, -220.0, 0.0] and (gripper, code) == (0.0, 0)
    robot.stop()  # no safe_command: nothing more
    assert written_settled(robot_side) == (move + b"GRIP CLOSE\n"
                                           b"MOVE -80.0 400.0 -220.0 0.0\nGRIP OPEN\n")
    stats = robot.stats()
    assert stats["completed"] == 2 and stats["robot_commands"] == 2
    assert stats["state"] == "closed"


def test_robot_units_whole_numbers_templates_with_seq_and_cr_lines(scara, peers):
    controller = Controller(lambda line: f"A{line.split()[1]}\r" if line[0] in "MCO"
                            else None, eol="\r")
    robot_side = peers(respond=controller)
    robot = scara(port=robot_side.name, units_per_mm=10, units_per_deg=100,
                  decimals=0, move="M {seq} {x},{y},{z},{r}", grip_close="C {seq}",
                  grip_open="O {seq}", eol="\r", ack="A{seq}", reply_eol="\r")
    ticks = Ticks(robot)
    pose, gripper, _, code = ticks.until(done(7), PICK, 1, 7)
    # 350.26 mm x 10 = 3502.6 -> 3503; -1200.4 -> -1200; 48.5 deg x 100 = 4850
    assert controller.lines == ["M 7 3503,-1200,-2000,4850", "C 7"]
    assert list(pose) == [350.3, -120.0, -200.0, 48.5] and (gripper, code) == (1.0, 0)
    robot.stop()
    assert robot_side.received() == b"M 7 3503,-1200,-2000,4850\rC 7\r"


def test_position_query_at_start_and_after_each_command_sets_pose(scara, peers):
    reported = iter(["POS 3000 4000 0 1800", "POS 3501 -1199 -2000 4849"])

    def answer(line):
        return f"{next(reported)}\n" if line == "WHERE" else "OK\n"

    controller = Controller(answer)
    robot = scara(port=peers(respond=controller).name, query="WHERE",
                  units_per_mm=10, units_per_deg=100, decimals=0)
    ticks = Ticks(robot)
    # robot units / units_per: 3000 / 10 = 300 mm, 1800 / 100 = 18 deg
    pose = ticks.until(lambda out: list(out[0]) == [300, 400, 0, 18], PICK, 1, 0)[0]
    assert list(pose) == [300, 400, 0, 18]
    measured = [350.1, -119.9, -200.0, 48.49]
    pose, _, done_seq, _ = ticks.until(lambda out: list(out[0]) == pytest.approx(measured),
                                       PICK, 1, 1)
    assert list(pose) == pytest.approx(measured) and done_seq == 1
    assert controller.lines == ["WHERE", "MOVE 3503 -1200 -2000 4850", "GRIP CLOSE", "WHERE"]
    robot.stop()


def test_a_seq_that_changes_while_busy_runs_next_with_its_tick_s_target(scara, peers):
    robot_side = peers()
    robot = scara(port=robot_side.name)
    ticks = Ticks(robot)
    ticks.once(PICK, 1, 1)
    move = b"MOVE 350.3 -120.0 -200.0 48.5\n"
    assert robot_side.wait_for(move) == move
    ticks.once([1.0, 2.0, -3.0, 4.0], 0, 2)  # busy: seq 2 waits, and is then overtaken
    ticks.once([5.0, 6.0, -7.0, 8.0], 0, 3)
    robot_side.send(b"OK\n")
    assert robot_side.wait_for(move + b"GRIP CLOSE\n") == move + b"GRIP CLOSE\n"
    robot_side.send(b"OK\n")
    assert ticks.until(done(1), [5.0, 6.0, -7.0, 8.0], 0, 3)[2] == 1
    ticks.once([5.0, 6.0, -7.0, 8.0], 0, 3)  # idle: seq 3 is taken, with this tick's target
    assert robot_side.wait_for(b"MOVE 5.0 6.0 -7.0 8.0\n").endswith(b"MOVE 5.0 6.0 -7.0 8.0\n")
    robot_side.send(b"OK\n")
    assert robot_side.wait_for(b"GRIP OPEN\n").endswith(b"GRIP OPEN\n")
    robot_side.send(b"OK\n")
    assert ticks.until(done(3), [5.0, 6.0, -7.0, 8.0], 0, 3)[2:] == (3, 0)
    assert robot_side.received() == move + b"GRIP CLOSE\nMOVE 5.0 6.0 -7.0 8.0\nGRIP OPEN\n"


def test_a_silent_controller_times_out_nothing_is_resent_later_seqs_wait_for_reset(
        scara, peers, capsys):
    robot_side = peers()
    robot = scara(port=robot_side.name, ack_timeout_s=0.2)
    ticks = Ticks(robot)
    ticks.once(PICK, 1, 1)
    move = b"MOVE 350.3 -120.0 -200.0 48.5\n"
    _, _, done_seq, code = ticks.until(fault(FAULT_TIMEOUT), PICK, 1, 1)
    assert (done_seq, code) == (0, FAULT_TIMEOUT)
    err = capsys.readouterr().err
    assert "fault 6: no reply to command 1's move line 'MOVE 350.3 -120.0 -200.0 48.5' " \
           "within 0.2 s; not resent, later commands are refused until the reset input " \
           "rises" in err
    # a later seq is refused while the fault is latched, and nothing is sent for it
    for _ in range(5):
        _, _, done_seq, code = ticks.once(PICK, 0, 2)
    assert (done_seq, code) == (0, FAULT_TIMEOUT)
    assert "command 2 refused: fault 6 is latched" in capsys.readouterr().err
    robot_side.send(b"OK\n")  # the acknowledgement, too late: dropped
    stats = robot.stats()
    deadline = time.monotonic() + GUARD_S
    while stats["late_replies"] == 0 and time.monotonic() < deadline:
        time.sleep(0.005)
        stats = robot.stats()
    assert stats["late_replies"] == 1 and stats["timeouts"] == 1 and stats["latched"]
    assert ticks.once(PICK, 0, 2)[2:] == (0, FAULT_TIMEOUT)
    assert written_settled(robot_side) == move  # no grip line, nothing resent
    # the reset input rising clears it; the refused seq 2 is not run, a new seq 3 is
    assert ticks.once(PICK, 0, 2, 1.0)[2:] == (0, FAULT_TIMEOUT)  # cleared in update
    assert ticks.once(PICK, 0, 2, 1.0)[2:] == (0, 0)
    assert written_settled(robot_side) == move
    ticks.once(PICK, 0, 3, 1.0)
    assert robot_side.wait_for(move * 2) == move * 2
    robot_side.send(b"OK\n")
    assert robot_side.wait_for(b"GRIP OPEN\n").endswith(b"GRIP OPEN\n")
    robot_side.send(b"OK\n")
    assert ticks.until(done(3), PICK, 0, 3, 1.0)[2:] == (3, 0)
    robot.stop()


def test_retries_resend_the_line_then_fault_and_next_seq_recovery(scara, peers):
    controller = Controller()  # silent at first
    robot_side = peers(respond=controller)
    robot = scara(port=robot_side.name, ack_timeout_s=0.2, retries=1,
                  recovery="next_seq")
    ticks = Ticks(robot)
    ticks.once(PICK, 1, 1)
    assert ticks.until(fault(FAULT_TIMEOUT), PICK, 1, 1)[2:] == (0, FAULT_TIMEOUT)
    move = "MOVE 350.3 -120.0 -200.0 48.5"
    assert controller.lines == [move, move]  # sent, resent once, then given up
    assert robot.stats()["resent"] == 1 and not robot.stats()["latched"]
    controller.answer = always_ok
    # recovery next_seq: the next new seq runs without a reset (seq 1 is not resent)
    assert ticks.until(done(2), PICK, 0, 2)[2:] == (2, 0)
    assert controller.lines == [move, move, move, "GRIP OPEN"]
    robot.stop()


def test_an_error_reply_is_fault_5_with_the_reply_in_the_messages(scara, peers, capsys):
    controller = Controller(lambda line: "ERR 12 out of reach\r\n" if line.startswith(
        "MOVE 640") else "OK\n")
    robot = scara(port=peers(respond=controller).name)
    ticks = Ticks(robot)
    far = [640.0, 640.0, -100.0, 0.0]  # inside the box, outside the arm's reach
    assert ticks.until(fault(FAULT_CONTROLLER), far, 1, 1)[2:] == (0, FAULT_CONTROLLER)
    err = capsys.readouterr().err
    assert ("test_scaraserial: fault 5: the controller replied 'ERR 12 out of reach' to "
            "command 1's move line 'MOVE 640.0 640.0 -100.0 0.0'") in err
    assert robot.stats()["last_reply"] == "ERR 12 out of reach"
    assert robot.stats()["error_replies"] == 1
    assert controller.lines == ["MOVE 640.0 640.0 -100.0 0.0"]  # no grip line after it
    # the controller answered, so the next new seq is tried
    pose, gripper, done_seq, code = ticks.until(done(2), PICK, 1, 2)
    assert (gripper, done_seq, code) == (1.0, 2, 0)
    robot.stop()


@pytest.mark.parametrize("target, grip, code, reason", [
    ([math.nan, 0.0, -100.0, 0.0], 1, FAULT_NOT_FINITE,
     "target [nan, 0.0, -100.0, 0.0], grip 1 are not finite"),
    ([300.0, 300.0, -100.0, 0.0], math.inf, FAULT_NOT_FINITE,
     "target [300.0, 300.0, -100.0, 0.0], grip inf are not finite"),
    ([300.0, 300.0, -220.5, 0.0], 1, FAULT_Z_RANGE, "Z -220.5 mm is below z_min_mm -220"),
    ([300.0, 300.0, -249.0, 0.0], 0, FAULT_Z_RANGE, "Z -249 mm is below z_min_mm -220"),
    ([300.0, 300.0, 5.0, 0.0], 1, FAULT_Z_RANGE, "Z 5 mm is outside [-220, 0] mm"),
    ([700.0, 300.0, -100.0, 0.0], 1, FAULT_UNREACHABLE,
     "X 700 mm is outside [-650, 650] mm"),
    ([300.0, -651.0, -100.0, 0.0], 1, FAULT_UNREACHABLE,
     "Y -651 mm is outside [-650, 650] mm"),
    ([300.0, 300.0, -100.0, 190.0], 1, FAULT_JOINT_LIMITS,
     "roll 190 deg is outside [-180, 180] deg"),
])
def test_refused_commands_send_nothing(scara, peers, capsys, target, grip, code, reason):
    robot_side = peers(respond=Controller(always_ok))
    robot = scara(port=robot_side.name)
    ticks = Ticks(robot)
    for _ in range(3):
        _, _, done_seq, got = ticks.once(target, grip, 1)
    assert (done_seq, got) == (0, code)
    assert written_settled(robot_side) == b""
    err = capsys.readouterr().err
    assert f"command 1 refused, nothing sent (fault {code}): {reason}" in err
    assert err.count("refused") == 1  # once per seq, not per tick
    assert ticks.until(done(2), PICK, 1, 2)[2:] == (2, 0)  # the next seq runs
    robot.stop()


def test_a_value_rounded_below_z_min_is_refused_as_written(scara, peers, capsys):
    robot_side = peers(respond=Controller(always_ok))
    robot = scara(port=robot_side.name, z_min_mm=-219.96)
    ticks = Ticks(robot)
    # -219.96 is at z_min, but written with 1 decimal it is -220.0, below it
    assert ticks.once([300, 300, -219.96, 0], 1, 1)[3] == 0
    assert ticks.once([300, 300, -219.96, 0], 1, 1)[3] == FAULT_Z_RANGE
    assert "Z -220 mm as written is below z_min_mm -219.96 mm" in capsys.readouterr().err
    assert written_settled(robot_side) == b""
    robot.stop()


def test_the_port_lost_mid_command_is_fault_7_and_latched(scara, tmp_path, peers):
    port = tmp_path / "ttyROBOT"
    robot_side = peers(link=port)
    robot = scara(port=str(port), retry_s=0.02, retry_max_s=0.05)
    ticks = Ticks(robot)
    ticks.once(PICK, 1, 1)
    assert robot_side.wait_for(b"\n").endswith(b"\n")
    robot_side.disappear()
    assert ticks.until(fault(FAULT_LINK), PICK, 1, 1)[2:] == (0, FAULT_LINK)
    assert robot.stats()["latched"]
    robot.stop()


def test_a_profile_binds_the_graphs_scara_plant_to_the_serial_robot_in_a_sequencer_loop(
        peers, write_graph):
    controller = Controller(always_ok)
    robot_side = peers(respond=controller)
    # seq = done + 1: a new command as soon as one is done, read and set in one tick
    # (the inputs are not feedthrough, as the plant's: no algebraic loop)
    graph = write_graph("""
        servolink: 1
        rate: 0.01
        blocks:
          target: {type: Constant, params: {value: [300.0, 420.5, -150.0, 18.0]}}
          grip: {type: Constant, params: {value: 1}}
          one: {type: Constant, params: {value: 1}}
          next: {type: Sum}
          robot: {type: ScaraPlant}
        links:
          - target.y -> robot.target
          - grip.y -> robot.grip
          - robot.done -> next.u1
          - one.y -> next.u2
          - next.y -> robot.seq
        """)
    profile = write_graph(f"""
        servolink_target: 1
        bind:
          robot: {{type: ScaraSerial, params: {{port: "{robot_side.name}",
                   safe_command: HALT}}}}
        """, name="cell.yaml")
    sim = Simulator(compile_file(graph, target=profile))
    robot = next(cb.block for cb in sim.model.blocks if cb.path == "robot")
    assert type(robot).__name__ == "ScaraSerial"
    sim.start()
    deadline = time.monotonic() + GUARD_S
    while robot.stats()["done"] < 3 and time.monotonic() < deadline:
        sim.advance(1)
        time.sleep(0.002)
    sim.stop()  # Block.safe: the safe command, then the port closes
    pick = "MOVE 300.0 420.5 -150.0 18.0"
    assert robot.stats()["done"] >= 3
    assert controller.lines[:6] == [pick, "GRIP CLOSE"] * 3
    assert robot_side.wait_for(b"HALT\n").endswith(b"HALT\n")  # the last line sent


def test_safe_command_is_sent_once_on_stop(scara, peers):
    robot_side = peers()
    robot = scara(port=robot_side.name, safe_command="HOME", eol="\r\n")
    robot.start()
    robot.safe()
    robot.stop()
    assert written_settled(robot_side) == b"HOME\r\n"


def test_bad_parameters_name_the_parameter_and_what_is_accepted():
    def refusal(**params):
        with pytest.raises(GraphError) as info:
            block("ScaraSerial", port="loop://", **params)
        return info.value

    err = refusal(move="MOVE {x} {y} {z} {roll}")
    assert "parameter 'move'" in str(err) and "{x}, {y}, {z}, {r}, {seq}" in err.hint
    err = refusal(move="MOVE {x:.2f} {y} {z} {r}")  # the fields are text
    assert "parameter 'move'" in str(err)
    err = refusal(ack="")
    assert "parameter 'ack': is empty" in str(err) and "OK" in err.hint
    err = refusal(z_min_mm=-100, z_max_mm=-150)
    assert "z_min_mm -100 is above z_max_mm -150" in str(err)
    err = refusal(z_min_mm=-250)
    assert "parameter 'z_min_mm'" in str(err) and "[-249, 0]" in err.hint
    err = refusal(query="WHERE", pose_reply=r"POS (\S+) (\S+)")
    assert "parameter 'pose_reply'" in str(err) and "has 2 groups" in str(err)
    err = refusal(safe_command="HALT {seq}")
    assert "parameter 'safe_command'" in str(err) and "no {} field" in err.hint


def test_a_target_that_is_not_four_numbers_names_the_block_and_the_shape(scara):
    robot = scara(port="loop://")
    robot.start()
    with pytest.raises(GraphError, match=r"test_scaraserial.*input 'target' has 3 values"):
        robot.update([1.0, 2.0, 3.0], 1, 1)
    robot.stop()


def test_named_pose_reply_groups_in_any_order(scara):
    robot = scara(port="loop://", query="WHERE",
                  pose_reply=r"R=(?P<r>\S+) X=(?P<x>\S+) Y=(?P<y>\S+) Z=(?P<z>\S+)")
    robot.start()
    # loop:// reads back what is written: the query itself is not a pose, then a reply
    robot._link._port.write(b"R=18 X=300 Y=400 Z=-5\n")
    deadline = time.monotonic() + GUARD_S
    while list(robot.output(PICK, 1, 0)[0]) != [300, 400, -5, 18] and \
            time.monotonic() < deadline:
        time.sleep(0.005)
    assert list(robot.output(PICK, 1, 0)[0]) == [300, 400, -5, 18]
    robot.stop()


def test_ports_and_fault_codes_match_scara_plant_so_a_profile_can_bind_one_for_the_other():
    from servolink.blocks.sim import scara_plant
    from servolink.runtime.api import registry
    serial, plant = registry.get("ScaraSerial"), registry.get("ScaraPlant")

    def ports(ports):
        return {p.name: (p.kind, p.dtype, getattr(p, "feedthrough", None)) for p in ports}

    plant_ins, serial_ins = ports(plant.inputs), ports(serial.inputs)
    assert serial_ins == {**plant_ins, "reset": ("scalar", "float", False)}  # reset: optional
    assert ports(serial.outputs) == {name: port for name, port in ports(plant.outputs).items()
                                     if name != "joints"}  # no joint angles from the line
    for name in ("FAULT_UNREACHABLE", "FAULT_JOINT_LIMITS", "FAULT_Z_RANGE", "FAULT_NOT_FINITE"):
        assert getattr(scara_serial, name) == getattr(scara_plant, name), name
    assert np.array_equal(block("ScaraSerial", port="loop://").initial_pose,
                          block("ScaraPlant").initial_pose)  # parked at the same place
    assert block("ScaraSerial", port="loop://").z_min_mm == block("ScaraPlant").z_min_mm
