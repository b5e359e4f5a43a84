"""Real-time mode: pacing on the monotonic clock, counted overruns with skipped releases
(never a burst), the statistics, the safe() hook and a clean stop on SIGTERM."""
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
from servolink.runtime.run.pacing import Runner, TickStats
from servolink.runtime.api.params import Param
from servolink.runtime.run.scheduler import RunError, Simulator

EVENTS: list[str] = []


class SlowBlock(Block):
    """Sleeps `seconds` in output (an artificially slow block); notes its start times."""

    family = "sinks"
    inputs = (In("u"),)
    seconds = Param("float", 0.0)

    def start(self):
        self.starts = []

    def output(self, u):
        self.starts.append(time.monotonic())
        time.sleep(self.seconds)


class SafeProbe(Block):
    """An actuator stand-in: notes safe() and stop() calls in order."""

    family = "sinks"
    inputs = (In("u"),)
    fail = Param("bool", False)

    def output(self, u):
        if self.fail and u >= 3:
            raise RuntimeError("link lost")

    def safe(self):
        EVENTS.append(f"safe {self.path}")

    def stop(self):
        EVENTS.append(f"stop {self.path}")


@pytest.fixture(autouse=True)
def test_blocks():
    """The test blocks, registered for this module only (docs/blocks.md lists the rest)."""
    for cls in (SlowBlock, SafeProbe):
        registry.register(cls)
    yield
    for cls in (SlowBlock, SafeProbe):
        registry._registry.pop(cls.type_name, None)


def _sim(write_graph, rate, seconds=0.0):
    path = write_graph(f"""
        servolink: 1
        rate: {rate}
        blocks:
          c: {{type: Clock}}
          slow: {{type: SlowBlock, params: {{seconds: {seconds}}}}}
        links: [c.y -> slow.u]
    """)
    return Simulator(compile_file(path))


def _run(sim, steps):
    stats = TickStats(sim)
    sim.monitor = stats.record
    runner = Runner(sim, stats, steps=steps)
    start = time.monotonic()
    ran = runner.run()
    return ran, stats, time.monotonic() - start


def test_ticks_are_released_on_schedule(write_graph):
    sim = _sim(write_graph, 0.02)
    ran, stats, elapsed = _run(sim, 26)
    assert ran == 26
    # tick 25 is released at 0.5 s: not before, and not much later on a shared machine
    assert 0.49 <= elapsed < 1.5
    starts = np.array(sim.model.by_path["slow"].block.starts) - sim.model.by_path[
        "slow"].block.starts[0]
    assert np.all(starts >= np.arange(26) * 0.02 - 1e-3)  # never released early
    assert stats.ticks == 26 and len(stats.lateness) == 26
    assert np.median(stats.lateness) < 0.02
    assert stats.snapshot()[0]["median_ms"] is not None
    assert "lateness median" in stats.summary()


def test_a_slow_block_overruns_and_skips_releases_never_bursts(write_graph):
    sim = _sim(write_graph, 0.01, seconds=0.025)  # each tick takes 2.5 periods
    ran, stats, elapsed = _run(sim, 12)
    assert ran == 12
    overruns = stats.snapshot()[0]["overruns"]
    assert overruns >= 10 and stats.skipped >= 2 * overruns - 2
    starts = np.diff(sim.model.by_path["slow"].block.starts)
    # after an overrun the next tick waits for the next release on the grid: no catch-up
    assert np.all(starts >= 0.025)
    assert elapsed >= 12 * 0.025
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
    '''An actuator stand-in: files its start, safe and stop calls.'''
    family = "sinks"
    inputs = (In("u"),)

    def start(self):
        self._note("start")

    def output(self, u):
        pass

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
        deadline = time.monotonic() + 30
        while not (notes.exists() and "start" in notes.read_text()):
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(1.0)  # about 20 ticks
        proc.send_signal(signal.SIGTERM)
        err = proc.communicate(timeout=30)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "stopped by signal 15" in err and "real time:" in err
    assert notes.read_text().split() == ["start", "safe", "stop"]
    rows = log.read_text().splitlines()
    assert rows[0] == "signal,time,value"
    assert sum(r.startswith("c.y,") for r in rows) >= 5
    capture = cv2.VideoCapture(str(video))
    frames = 0
    while capture.read()[0]:
        frames += 1
    assert frames >= 5


def test_statistics_window_keeps_the_last_values_in_a_ring():
    from servolink.runtime.run.pacing import Window
    window = Window(3)
    assert len(window) == 0 and np.array(window).shape == (0,)
    for value in (1.0, 2.0, 3.0, 4.0, 5.0):
        window.append(value)
    assert len(window) == 3
    assert sorted(np.array(window, dtype=float)) == [3.0, 4.0, 5.0]
    assert np.median(window) == 4.0
