"""Multi-tasking: one thread per rate group, double-buffered rate transitions, the same
logged values as single-tasking (ST-11), subrate overruns counted and skipped (ST-12).

No test here depends on how fast the machine is. Equivalence with single-tasking is
checked in simulation mode (realtime=False), where a slower task that is still running at
its next release is waited for, never skipped. Real-time behaviour (realtime=True: an
overrunning release is counted and skipped) is checked with counters, on slow instances
that are held by the test's own events (the Gate and WaitForFast blocks below), not by
sleeping and hoping; the waits' timeouts only turn a hang into a failure."""
import threading
import time

import numpy as np
import pytest
import yaml

from servolink.runtime.api import registry
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.app.cli import main
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api.errors import GraphError
from servolink.runtime.run.multitask import MultiTaskSimulator
from servolink.runtime.run.pacing import Runner, TickStats
from servolink.runtime.api.params import Param
from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.run.signal_log import default_signals
from tests.paths import GRAPHS

HANG_S = 30.0  # a wait longer than this is a hang (a bug), reported as a failure


class Busy(Block):
    """y = u, after sleeping `seconds` (work that takes time; sleeping releases the GIL)."""

    inputs = (In("u"),)
    outputs = (Out("y"),)
    seconds = Param("float", 0.0)

    def output(self, u):
        time.sleep(self.seconds)
        return u


class Progress:
    """What the fast task has done, shared with the slower tasks' test blocks."""

    def __init__(self):
        self.cond = threading.Condition()
        self.fast_tick = -1  # the last tick FastMark ran
        self.gate_open = False

    def wait(self, predicate, what):
        with self.cond:
            if not self.cond.wait_for(predicate, HANG_S):
                raise RuntimeError(f"still waiting for {what} after {HANG_S} s")


PROGRESS = Progress()


class FastMark(Block):
    """y = u; notes the tick it ran (a block of the fastest task)."""

    inputs = (In("u"),)
    outputs = (Out("y"),)
    open_gate_at = Param("int", -1, doc="the tick at which it opens the Gate (-1: never)")

    def output(self, u):
        k = self._clock.tick
        with PROGRESS.cond:
            PROGRESS.fast_tick = k
            if k == self.open_gate_at:
                PROGRESS.gate_open = True
            PROGRESS.cond.notify_all()
        return u


class WaitForFast(Block):
    """y = u, once the fast task has run tick k + `ahead` (k: this instance's tick), the
    last fast tick before this rate's next release when `ahead` is the ratio - 1. It
    finishes only if the fast task runs beside it; ahead 0 does not wait."""

    inputs = (In("u"),)
    outputs = (Out("y"),)
    ahead = Param("int", 0)

    def start(self):
        self.seen = []  # (own tick, fast tick seen on leaving)

    def output(self, u):
        k = self._clock.tick
        if self.ahead:
            PROGRESS.wait(lambda: PROGRESS.fast_tick >= k + self.ahead,
                          f"fast tick {k + self.ahead} in the instance of tick {k}")
        self.seen.append((k, PROGRESS.fast_tick))
        return u


class Gate(Block):
    """y = u; its first instance waits until FastMark opens the gate."""

    inputs = (In("u"),)
    outputs = (Out("y"),)

    def start(self):
        self.ran = []  # the ticks of the instances that ran

    def output(self, u):
        if not self.ran:
            PROGRESS.wait(lambda: PROGRESS.gate_open, "the gate to open")
        self.ran.append(self._clock.tick)
        return u


TEST_BLOCKS = (Busy, FastMark, WaitForFast, Gate)


@pytest.fixture(autouse=True)
def register_test_blocks():
    """Register this module's test blocks (and a fresh Progress) for each test."""
    global PROGRESS
    PROGRESS = Progress()
    for cls in TEST_BLOCKS:
        registry.register(cls)
    yield
    for cls in TEST_BLOCKS:
        registry._registry.pop(cls.type_name, None)


# Three rates, rate transitions both ways between each pair, a loop through them, state
# in every group, a clock per group (each task reads its own time) and slow work.
MULTIRATE = """
servolink: 1
rate: FAST
blocks:
  wave: {type: Sine, params: {amplitude: 1.0, frequency: 3.0}}
  t_fast: {type: Clock}
  fast_sum: {type: Sum, params: {signs: "+++"}}
  fast_delay: {type: UnitDelay}
  to_mid: {type: RateTransition, rate: MID}
  mid_int: {type: DiscreteIntegrator, rate: MID}
  mid_work: {type: Busy, rate: MID, params: {seconds: SLEEP}}
  t_mid: {type: Clock, rate: MID}
  mid_sum: {type: Sum, rate: MID, params: {signs: "+++"}}
  to_slow: {type: RateTransition, rate: SLOW}
  slow_avg: {type: MovingAverage, rate: SLOW, params: {window: 3}}
  slow_work: {type: Busy, rate: SLOW, params: {seconds: SLEEP2}}
  t_slow: {type: Clock, rate: SLOW}
  slow_sum: {type: Sum, rate: SLOW, params: {signs: "++"}}
  slow_to_mid: {type: RateTransition, rate: MID, params: {initial: 0.25}}
  slow_to_fast: {type: RateTransition, rate: FAST, params: {initial: -1.0}}
  mid_to_fast: {type: RateTransition, rate: FAST, params: {initial: 0.5}}
  fast_to_slow: {type: RateTransition, rate: SLOW}
links:
  - wave.y -> fast_sum.u1
  - slow_to_fast.out -> fast_sum.u2
  - mid_to_fast.out -> fast_sum.u3
  - fast_sum.y -> fast_delay.u, to_mid.in
  - fast_delay.y -> fast_to_slow.in
  - to_mid.out -> mid_int.u
  - mid_int.y -> mid_work.u
  - mid_work.y -> mid_sum.u1
  - slow_to_mid.out -> mid_sum.u2
  - t_mid.y -> mid_sum.u3
  - mid_sum.y -> to_slow.in, mid_to_fast.in
  - to_slow.out -> slow_avg.u
  - slow_avg.y -> slow_work.u
  - slow_work.y -> slow_sum.u1
  - fast_to_slow.out -> slow_sum.u2
  - slow_sum.y -> slow_to_mid.in, slow_to_fast.in
"""


def _graph(write_graph, sleep=0.0, sleep2=0.0, rates=("0.1", "0.5", "1.0")):
    text = MULTIRATE.replace("SLEEP2", str(sleep2)).replace("SLEEP", str(sleep))
    for key, rate in zip(("FAST", "MID", "SLOW"), rates):
        text = text.replace(f"rate: {key}", f"rate: {rate}")
    return write_graph(text)


def _log(sim):
    return {name: (list(t), list(v)) for name, (t, v) in sim.recorded().items()}


def test_single_and_multi_tasking_log_identical_values(write_graph):
    path = _graph(write_graph, sleep=0.002, sleep2=0.004)
    model = compile_file(path)
    names = default_signals(model)
    assert "slow_to_fast.out" in names and "t_slow.y" in names
    single = Simulator(model, log=names)
    single.run(steps=95)
    model = compile_file(path)
    multi = MultiTaskSimulator(model, log=names)
    assert multi.run(steps=95) == 95
    a, b = _log(single), _log(multi)
    assert a.keys() == b.keys()
    for name in a:
        assert a[name][0] == pytest.approx(b[name][0], abs=0), name
        assert a[name][1] == b[name][1], name  # exact
    # not vacuous: the transitions carry changing values, with their delays
    values = a["slow_to_fast.out"][1]
    assert values[:10] == [-1.0] * 10 and len(set(values)) > 5
    assert a["t_slow.y"][1] == [float(j) for j in range(10)]
    assert multi.overruns == [0, 0, 0]


# Two rates, the slow one every 5 base ticks: the fast task marks its ticks, the slow
# instance of tick k waits for the fast tick k + 4 (ahead: 4), a round trip through
# both kinds of rate transition.
BESIDE = """
servolink: 1
rate: 0.005
blocks:
  c: {type: Clock}
  mark: {type: FastMark}
  to_slow: {type: RateTransition, rate: 0.025}
  work: {type: WaitForFast, rate: 0.025, params: {ahead: 4}}
  back: {type: RateTransition, rate: 0.005, params: {initial: -1.0}}
links: [c.y -> mark.u, mark.y -> to_slow.in, to_slow.out -> work.u, work.y -> back.in]
"""


def test_in_simulation_the_fast_task_runs_beside_a_slow_instance_and_values_match(
        write_graph):
    # Each slow instance finishes only once the fast task has run the four ticks after
    # its release (it would wait forever if the fast task waited for it); the driver then
    # waits for it at the next slow hit (simulation), so nothing is skipped and the
    # values are single-tasking's, here worked out by hand: back.out is the ZOH of
    # c.y = 0.005 k one slow period late, -1 during the first.
    path = write_graph(BESIDE)
    names = ["back.out", "work.y"]
    single = Simulator(compile_file(path, {"work.ahead": 0}), log=names)
    single.run(steps=60)
    multi = MultiTaskSimulator(compile_file(path), log=names)
    assert multi.run(steps=60) == 60
    assert multi.overruns == [0, 0]
    assert _log(single) == _log(multi)
    back = _log(multi)["back.out"][1]
    assert back == [-1.0] * 5 + [5 * (k // 5 - 1) / 200 for k in range(5, 60)]  # t = k/200
    seen = multi.model.by_path["work"].block.seen
    assert [k for k, _ in seen] == list(range(0, 60, 5))
    assert all(fast >= k + 4 for k, fast in seen)


def test_in_real_time_every_slow_hit_is_run_or_counted_as_an_overrun(write_graph):
    # The same graph paced in real time (realtime=True). Whether a slow instance is still
    # running at its next release depends on the machine, so the test counts instead:
    # every one of the 12 slow hits of ticks 0..59 is either released (and its instance
    # runs, always after the four fast ticks that follow it: the fast task is never
    # held) or skipped and counted; the fast task runs all 60 ticks.
    path = write_graph(BESIDE)
    multi = MultiTaskSimulator(compile_file(path), log=["back.out", "c.y"], realtime=True)
    stats = TickStats(multi)
    multi.monitor = stats.record
    multi.on_overrun = stats.subrate_overrun
    assert Runner(multi, stats, steps=60).run() == 60
    seen = multi.model.by_path["work"].block.seen
    ran = [k for k, _ in seen]
    assert len(ran) + multi.overruns[1] == 12
    assert multi.overruns[0] == 0 and ran[0] == 0
    assert set(ran) <= set(range(0, 60, 5)) and ran == sorted(ran)
    assert all(fast >= k + 4 for k, fast in seen)
    assert stats.ticks == 60
    # the pacer's own overruns (late ticks) are added to these, never the other way
    assert stats.snapshot()[1]["overruns"] >= multi.overruns[1]
    assert stats.skipped >= multi.overruns[1]
    # integrity: back.out only ever holds a value that c.y had at a released slow hit
    log = _log(multi)
    sampled = {k / 200 for k in ran}  # c.y = t = k / 200 s
    assert set(log["back.out"][1]) <= sampled | {-1.0}


@pytest.mark.parametrize("paced", [False, True], ids=["back_to_back", "paced"])
def test_a_subrate_overrun_is_counted_and_its_release_skipped(write_graph, paced):
    # The slow instance released at tick 0 is held until the fast task opens the gate at
    # tick 49, the last of the run: the slow hits at ticks 5, 10, ..., 45 all find it
    # running, so exactly 9 releases are skipped and counted (real time), while the fast
    # task runs every tick (it never waits for the slow one). The instance finishes when
    # the run stops; its value never reached back.out, which keeps its initial 0.
    path = write_graph("""
        servolink: 1
        rate: 0.005
        blocks:
          c: {type: Clock}
          mark: {type: FastMark, params: {open_gate_at: 49}}
          to_slow: {type: RateTransition, rate: 0.025}
          work: {type: Gate, rate: 0.025}
          back: {type: RateTransition, rate: 0.005}
        links: [c.y -> mark.u, mark.y -> to_slow.in, to_slow.out -> work.u, work.y -> back.in]
    """)
    multi = MultiTaskSimulator(compile_file(path), log=["back.out", "c.y"], realtime=True)
    stats = TickStats(multi)
    multi.monitor = stats.record
    multi.on_overrun = stats.subrate_overrun
    assert Runner(multi, stats, steps=50, paced=paced).run() == 50
    assert multi.overruns == [0, 9]
    assert multi.model.by_path["work"].block.ran == [0]
    log = _log(multi)
    assert log["back.out"][1] == [0.0] * 50
    assert log["c.y"][1] == [k / 200 for k in range(50)]  # every fast tick ran
    if not paced:  # back to back, the pacer has no overruns of its own to add
        assert stats.snapshot()[1]["overruns"] == 9 and stats.skipped == 9
        assert stats.snapshot()[0]["overruns"] == 0
    else:
        assert stats.snapshot()[1]["overruns"] >= 9 and stats.skipped >= 9


def test_a_nondeterministic_transfer_is_rejected(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 0.1
        blocks:
          c: {type: Clock}
          rt: {type: RateTransition, rate: 1.0, params: {transfer: latest}}
          slow: {type: Gain, rate: 1.0}
        links: [c.y -> rt.in, rt.out -> slow.u]
    """)
    with pytest.raises(GraphError, match="without a deterministic Rate Transition"):
        MultiTaskSimulator(compile_file(path))


def test_the_command_line_runs_multi_tasking(write_graph, tmp_path):
    path = _graph(write_graph)
    logs = {}
    for tasking in ("single", "multi"):
        log = tmp_path / f"{tasking}.npz"
        assert main(["run", path, "--tasking", tasking, "--steps", "40", "--log", str(log)]) == 0
        logs[tasking] = dict(np.load(log))
    assert logs["single"].keys() == logs["multi"].keys()
    for name, values in logs["single"].items():
        np.testing.assert_array_equal(values, logs["multi"][name])


def test_thesis_graph_from_a_recording_single_equals_multi(tmp_path):
    pytest.importorskip("cv2")
    with open(f"{GRAPHS}/red_object_localization.yaml") as handle:
        thesis = yaml.safe_load(handle)
    frames = tmp_path / "frames"
    render = {"servolink": 1, "rate": 0.1, "blocks": {
        "rig": thesis["blocks"]["rig"],
        "left": {"type": "ImageWriter", "params": {"folder": str(frames),
                                                   "pattern": "left_{:04d}.png"}},
        "right": {"type": "ImageWriter", "params": {"folder": str(frames),
                                                    "pattern": "right_{:04d}.png"}}},
        "parameters": thesis["parameters"],
        "links": ["rig.left -> left.image", "rig.right -> right.image"]}
    (tmp_path / "render.yaml").write_text(yaml.safe_dump(render))
    n = 32
    assert main(["run", str(tmp_path / "render.yaml"), "--steps", str(n)]) == 0
    graph = dict(thesis)
    blocks = dict(thesis["blocks"])
    blocks["rig"] = {"type": "ImageSequence", "params": {"folder": str(frames)}}
    del blocks["report"]
    for name, block in blocks.items():
        if "subsystem" in block:
            blocks[name] = {**block, "subsystem": f"{GRAPHS}/{block['subsystem']}"}
    blocks["video"] = {"type": "VideoWriter", "params": {"file": str(tmp_path / "v.avi")}}
    blocks["snapshot"]["params"] = {**blocks["snapshot"]["params"], "folder": str(tmp_path)}
    graph["blocks"] = blocks
    links = []
    for link in thesis["links"]:
        source, targets = (part.strip() for part in link.split("->"))
        kept = [t.strip() for t in targets.split(",") if not t.strip().startswith("report.")]
        if kept and not source.startswith("rig.truth"):
            links.append(f"{source} -> {', '.join(kept)}")
    graph["links"] = links
    (tmp_path / "replay.yaml").write_text(yaml.safe_dump(graph))
    logs = {}
    for tasking in ("single", "multi"):
        log = tmp_path / f"{tasking}.npz"
        assert main(["run", str(tmp_path / "replay.yaml"), "--tasking", tasking,
                     "--duration", "100", "--log", str(log),
                     "--signals", "localize.xyz,counter.count,fast_in.out,rig.index"]) == 0
        logs[tasking] = dict(np.load(log))
    single, multi = logs["single"], logs["multi"]
    assert single["rig.index"].tolist() == list(range(n))  # every frame, then EndOfRun
    assert single.keys() == multi.keys()
    for name in single:
        np.testing.assert_array_equal(single[name], multi[name], err_msg=name)
    assert len(set(single["counter.count"].tolist())) >= 2  # the counter did count
    assert np.isfinite(single["localize.xyz"]).any()


class FailsAt(Block):
    """Raises at t >= `at` (a slow-group failure)."""

    inputs = (In("u"),)
    outputs = (Out("y"),)
    at = Param("float", 1.0)

    def output(self, u):
        if self.time >= self.at:
            raise RuntimeError("slow work failed")
        return u


def test_a_failure_in_a_slower_task_names_the_block_and_time(write_graph):
    from servolink.runtime.run.scheduler import RunError

    registry.register(FailsAt)
    try:
        path = write_graph("""
            servolink: 1
            rate: 0.1
            blocks:
              c: {type: Clock}
              to_slow: {type: RateTransition, rate: 1.0}
              bad: {type: FailsAt, rate: 1.0, params: {at: 2.0}}
            links: [c.y -> to_slow.in, to_slow.out -> bad.u]
        """)
        with pytest.raises(RunError, match=r"bad: failed at tick 20 \(t = 2 s\).*slow work"):
            MultiTaskSimulator(compile_file(path)).run(steps=25)
        with pytest.raises(RunError, match="slow work"):  # after the driver's last tick
            MultiTaskSimulator(compile_file(path)).run(steps=21)
    finally:
        registry._registry.pop("FailsAt", None)
