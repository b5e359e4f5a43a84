"""Real-time mode: pacing on the monotonic clock, counted overruns with skipped releases
(never a burst), the statistics, the safe() hook and a clean stop on SIGTERM.

The schedule itself (release times, lateness, overrun and skip counts) is checked exactly
on a virtual clock: VirtualTime stands in for the time module of runtime/run/pacing.py and
the Runner's waits advance it, so a tick's work takes exactly what the test says and the
expected numbers follow from the pacing rule (tick k released at start + k * period; a
tick ending after the next release is an overrun that skips the missed releases) by hand.
On the real clock the tests assert only what no machine load can change: a tick is never
released early, a tick that sleeps 2.5 periods always overruns, and the counters agree."""
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from servolink.runtime.api import registry
from servolink.runtime.api.block import Block, In
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run import pacing
from servolink.runtime.run.pacing import Runner, TickStats
from servolink.runtime.api.params import Param
from servolink.runtime.run.scheduler import RunError, Simulator

EVENTS: list[str] = []


class VirtualTime:
    """A monotonic clock that moves only when told to (by the waits and the blocks)."""

    def __init__(self, now=100.0):
        self.now = now

    def monotonic(self):
        return self.now

    def advance(self, seconds):
        self.now += seconds


class VirtualCondition:
    """The Runner's condition on the virtual clock: wait(timeout) returns once the clock
    has moved by timeout (plus `overshoot`, a late wake-up); nothing else wakes it."""

    def __init__(self, clock, overshoot=0.0):
        self.clock = clock
        self.overshoot = overshoot

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def wait(self, timeout=None):
        assert timeout is not None, "the Runner would wait forever (paused with no one to resume)"
        self.clock.advance(timeout + self.overshoot)
        return False

    def notify_all(self):
        pass


CLOCK = VirtualTime()


class SlowBlock(Block):
    """Sleeps `seconds` in output (an artificially slow block); notes its start times."""

    inputs = (In("u"),)
    seconds = Param("float", 0.0)

    def start(self):
        self.starts = []

    def output(self, u):
        self.starts.append(time.monotonic())
        time.sleep(self.seconds)


class VirtualWork(Block):
    """Takes `seconds` of virtual time in output (`long_seconds` at tick `long_at`); notes
    the virtual time each output starts."""

    inputs = (In("u"),)
    seconds = Param("float", 0.0)
    long_at = Param("int", -1)
    long_seconds = Param("float", 0.0)

    def start(self):
        self.starts = []

    def output(self, u):
        self.starts.append(CLOCK.monotonic())
        k = self._clock.tick
        CLOCK.advance(self.long_seconds if k == self.long_at else self.seconds)


class SafeProbe(Block):
    """An actuator stand-in: notes safe() and stop() calls in order."""

    inputs = (In("u"),)
    fail = Param("bool", False)

    def output(self, u):
        if self.fail and u >= 3:
            raise RuntimeError("link lost")

    def safe(self):
        EVENTS.append(f"safe {self.path}")

    def stop(self):
        EVENTS.append(f"stop {self.path}")


TEST_BLOCKS = (SlowBlock, VirtualWork, SafeProbe)


@pytest.fixture(autouse=True)
def register_test_blocks():
    """Register this module's test blocks for each test (docs/blocks.md lists the rest)."""
    for cls in TEST_BLOCKS:
        registry.register(cls)
    yield
    for cls in TEST_BLOCKS:
        registry._registry.pop(cls.type_name, None)


def _sim(write_graph, rate, block="SlowBlock", **params):
    text = ", ".join(f"{name}: {value}" for name, value in params.items())
    path = write_graph(f"""
        servolink: 1
        rate: {rate}
        blocks:
          c: {{type: Clock}}
          slow: {{type: {block}, params: {{{text}}}}}
        links: [c.y -> slow.u]
    """)
    return Simulator(compile_file(path))


def _run(sim, steps):
    """Run paced on the real clock; (ticks run, stats, the block's start times measured
    from just before the run started)."""
    stats = TickStats(sim)
    sim.monitor = stats.record
    runner = Runner(sim, stats, steps=steps)
    before = time.monotonic()  # the pacer's origin is later than this
    ran = runner.run()
    return ran, stats, np.array(sim.model.by_path["slow"].block.starts) - before


def _run_virtual(sim, steps, monkeypatch, overshoot=0.0):
    """Run paced on the virtual clock; (ticks run, stats, work start times from 0)."""
    global CLOCK
    CLOCK = VirtualTime()
    monkeypatch.setattr(pacing, "time", CLOCK)  # the pacer's monotonic() is CLOCK's
    stats = TickStats(sim)
    sim.monitor = stats.record
    runner = Runner(sim, stats, steps=steps)
    assert isinstance(runner._cond, type(pacing.threading.Condition()))
    runner._cond = VirtualCondition(CLOCK, overshoot)
    t0 = CLOCK.now
    ran = runner.run()
    starts = [t - t0 for t in sim.model.by_path["slow"].block.starts]
    return ran, stats, starts


def test_ticks_are_released_on_schedule(write_graph, monkeypatch):
    # Work of 5 ms every 20 ms period: tick k starts exactly at k * 20 ms, no lateness,
    # no overrun; the run ends after tick 25 (started at 0.5 s) takes its 5 ms.
    sim = _sim(write_graph, 0.02, block="VirtualWork", seconds=0.005)
    ran, stats, starts = _run_virtual(sim, 26, monkeypatch)
    assert ran == 26 and stats.ticks == 26
    assert starts == pytest.approx([0.02 * k for k in range(26)], abs=1e-9)
    assert len(stats.lateness) == 26 and max(np.array(stats.lateness)) < 1e-9
    assert stats.overruns == [0] and stats.skipped == 0
    assert stats.snapshot()[0]["median_ms"] is not None
    assert "lateness median" in stats.summary()


def test_late_wake_ups_are_lateness_and_do_not_drift(write_graph, monkeypatch):
    # Every wait wakes 4 ms late: each tick after the first starts 4 ms after its release
    # (lateness 4 ms), yet the releases stay on the grid k * 10 ms (no drift), and a tick
    # of 1 ms that starts 4 ms late still ends before the next release: no overrun.
    sim = _sim(write_graph, 0.01, block="VirtualWork", seconds=0.001)
    ran, stats, starts = _run_virtual(sim, 20, monkeypatch, overshoot=0.004)
    assert ran == 20
    assert starts == pytest.approx([0.0] + [0.01 * k + 0.004 for k in range(1, 20)],
                                   abs=1e-9)
    assert np.array(stats.lateness) == pytest.approx([0.0] + [0.004] * 19, abs=1e-9)
    assert stats.max_lateness == pytest.approx(0.004, abs=1e-9)
    assert stats.overruns == [0] and stats.skipped == 0


def test_a_slow_block_overruns_and_skips_releases_never_bursts(write_graph, monkeypatch):
    # Each tick takes 25 ms of a 10 ms period: tick k ends 15 ms after release k + 1, so
    # it overruns and releases k + 1 and k + 2 are skipped (floor(15 / 10) + 1 = 2); the
    # next tick waits for release k + 3. Ticks start every 30 ms, never back to back.
    sim = _sim(write_graph, 0.01, block="VirtualWork", seconds=0.025)
    ran, stats, starts = _run_virtual(sim, 12, monkeypatch)
    assert ran == 12
    assert starts == pytest.approx([0.03 * k for k in range(12)], abs=1e-9)
    assert stats.snapshot()[0]["overruns"] == 12 and stats.skipped == 24
    assert max(np.array(stats.lateness)) < 1e-9
    assert sim.clock.time_of(sim.next_tick - 1) == pytest.approx(0.11)  # model time


def test_one_long_tick_skips_the_releases_it_missed(write_graph, monkeypatch):
    # 1 ms ticks every 10 ms, but tick 3 takes 35 ms: it starts at 30 ms and ends at
    # 65 ms, 25 ms after release 4: releases 4, 5 and 6 are skipped (floor(25/10) + 1),
    # the next tick starts at release 7 (70 ms), and the grid goes on from there.
    sim = _sim(write_graph, 0.01, block="VirtualWork", seconds=0.001, long_at=3,
               long_seconds=0.035)
    ran, stats, starts = _run_virtual(sim, 8, monkeypatch)
    assert ran == 8
    assert starts == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.07, 0.08, 0.09, 0.10],
                                   abs=1e-9)
    assert stats.overruns == [1] and stats.skipped == 3


def test_fps_is_the_tick_rate_over_the_last_50_ticks(write_graph, monkeypatch):
    # record() stamps each tick on the pacer's clock: 10 ticks 1 s apart, then 50 ticks
    # 0.1 s apart: the last 50 stamps span 4.9 s for 49 intervals, 10 ticks a second;
    # 2 s after the last tick the rate is 0 (nothing is running).
    clock = VirtualTime()
    monkeypatch.setattr(pacing, "time", clock)
    stats = TickStats(_sim(write_graph, 0.1, block="VirtualWork"))
    for k in range(60):
        stats.record(k, 0.001)
        clock.advance(1.0 if k < 10 else 0.1)
    assert stats.ticks == 60
    assert stats.fps() == pytest.approx(10.0, rel=1e-12)
    clock.advance(1.95)  # 2.05 s after the last tick
    assert stats.fps() == 0.0


def test_on_the_real_clock_ticks_are_never_released_early(write_graph):
    # Tick k is released at k * 20 ms after the first, or later after skipped releases
    # (a busy machine); never earlier. Only lower bounds hold whatever the load.
    sim = _sim(write_graph, 0.02)
    ran, stats, starts = _run(sim, 26)
    assert ran == 26
    assert np.all(starts >= np.arange(26) * 0.02)
    assert stats.ticks == 26 and len(stats.lateness) == 26
    assert min(np.array(stats.lateness)) >= 0.0
    assert stats.skipped >= stats.overruns[0]  # each overrun skips one release or more


def test_on_the_real_clock_a_block_sleeping_2_5_periods_always_overruns(write_graph):
    # time.sleep(25 ms) takes at least 25 ms, so every tick ends at least 15 ms after the
    # next release: every tick is an overrun skipping 2 releases or more, whatever the
    # machine does, and the next tick is never started before the sleep is over.
    sim = _sim(write_graph, 0.01, seconds=0.025)
    ran, stats, starts = _run(sim, 12)
    assert ran == 12
    assert stats.snapshot()[0]["overruns"] == 12 and stats.skipped >= 24
    assert np.all(np.diff(starts) >= 0.025)
    assert sim.clock.time_of(sim.next_tick - 1) == pytest.approx(0.11)


def test_safe_is_called_before_stop_at_the_end_and_on_failure(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 1
        blocks:
          c: {type: Clock}
          a: {type: SafeProbe}
          b: {type: SafeProbe, params: {fail: true}}
        links: [c.y -> a.u, c.y -> b.u]
    """)
    EVENTS.clear()
    Simulator(compile_file(path)).run(steps=2)
    assert EVENTS == ["safe a", "safe b", "stop a", "stop b"]
    EVENTS.clear()
    with pytest.raises(RunError, match="link lost"):
        Simulator(compile_file(path)).run(steps=10)
    assert EVENTS == ["safe a", "safe b", "stop a", "stop b"]


def test_the_stats_are_signals_in_the_log(write_graph, tmp_path):
    from servolink.runtime.app.cli import main

    graph = write_graph("""
        servolink: 1
        rate: 0.01
        blocks:
          c: {type: Clock}
          slow: {type: SlowBlock, params: {seconds: 0.0}}
        links: [c.y -> slow.u]
    """)
    log = tmp_path / "run.npz"
    assert main(["run", graph, "--mode", "realtime", "--steps", "20", "--log", str(log)]) == 0
    data = np.load(log)
    assert data["@run.tick_time"].shape == (20,)
    assert data["@run.lateness"].shape == (20,)
    assert data["@run.overruns"].shape == (20, 1)
    assert np.all(data["time:@run.overruns"] == data["time:c.y"])


SCRIPT = """
import sys
from servolink.runtime.api import registry
from servolink.runtime.api.block import Block, In
from servolink.runtime.app.cli import main

class ServoProbe(Block):
    '''An actuator stand-in: files its start, output (tick), safe and stop calls.'''
    inputs = (In("u"),)

    def start(self):
        self._note("start")

    def output(self, u):
        self._note("tick")

    def safe(self):
        self._note("safe")

    def stop(self):
        self._note("stop")

    def _note(self, what):
        with open(sys.argv[1], "a") as handle:
            handle.write(what + "\\n")

registry.register(ServoProbe)
sys.exit(main(sys.argv[2:]))
"""


def test_sigterm_stops_a_realtime_run_cleanly(tmp_path):
    cv2 = pytest.importorskip("cv2")
    graph = tmp_path / "graph.yaml"
    video = tmp_path / "out.avi"
    graph.write_text(textwrap.dedent(f"""
        servolink: 1
        rate: 0.05
        blocks:
          rig: {{type: SyntheticStereo, params: {{resolution: [64, 48]}}}}
          video: {{type: VideoWriter, params: {{file: {video}}}}}
          c: {{type: Clock}}
          servo: {{type: ServoProbe}}
        links: [rig.left -> video.frame, c.y -> servo.u]
    """))
    (tmp_path / "probe.py").write_text(SCRIPT)
    notes = tmp_path / "notes.txt"
    log = tmp_path / "run.csv"
    proc = subprocess.Popen([sys.executable, str(tmp_path / "probe.py"), str(notes), "run",
                             str(graph), "--mode", "realtime", "--log", str(log)],
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30  # a hang guard, not a speed requirement
        while not (notes.exists() and notes.read_text().split().count("tick") >= 5):
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "the run did not reach 5 ticks in 30 s"
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)  # after 5 ticks or more, however long they took
        err = proc.communicate(timeout=30)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "stopped by signal 15" in err and "real time:" in err
    calls = notes.read_text().split()
    ticks = calls.count("tick")
    assert ticks >= 5 and calls == ["start"] + ["tick"] * ticks + ["safe", "stop"]
    # the tick running when the signal came was finished: every tick is in the log and
    # in the video
    rows = log.read_text().splitlines()
    assert rows[0] == "signal,time,value"
    assert sum(r.startswith("c.y,") for r in rows) == ticks
    capture = cv2.VideoCapture(str(video))
    frames = 0
    while capture.read()[0]:
        frames += 1
    assert frames == ticks


def test_statistics_window_keeps_the_last_values_in_a_ring():
    from servolink.runtime.run.pacing import Window
    window = Window(3)
    assert len(window) == 0 and np.array(window).shape == (0,)
    for value in (1.0, 2.0, 3.0, 4.0, 5.0):
        window.append(value)
    assert len(window) == 3
    assert sorted(np.array(window, dtype=float)) == [3.0, 4.0, 5.0]
    assert np.median(window) == 4.0
