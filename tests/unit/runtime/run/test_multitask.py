"""Multi-tasking: one thread per rate group, double-buffered rate transitions, the same
logged values as single-tasking (ST-11), subrate overruns counted and skipped (ST-12)."""
import os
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



class Busy(Block):
    """y = u, after sleeping `seconds` (work that takes time; sleeping releases the GIL)."""

    family = "discrete"
    inputs = (In("u"),)
    outputs = (Out("y"),)
    seconds = Param("float", 0.0)

    def output(self, u):
        time.sleep(self.seconds)
        return u


@pytest.fixture(autouse=True)
def test_blocks():
    registry.register(Busy)
    yield
    registry._registry.pop("Busy", None)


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


def test_multi_tasking_in_real_time_matches_and_the_fast_task_is_not_held(write_graph):
    path = _graph(write_graph, sleep2=0.03, rates=("0.01", "0.05", "0.1"))
    names = default_signals(compile_file(path))
    single = Simulator(compile_file(path), log=names)
    single.run(steps=60)
    multi = MultiTaskSimulator(compile_file(path), log=names, realtime=True)
    stats = TickStats(multi)
    multi.monitor = stats.record
    multi.on_overrun = stats.subrate_overrun
    start = time.monotonic()
    Runner(multi, stats, steps=60).run()
    elapsed = time.monotonic() - start
    # the slow group's 30 ms of work per 100 ms runs beside the 10 ms fast ticks
    assert elapsed < 1.5
    if not any(multi.overruns):  # a loaded machine may overrun; then values may differ
        assert _log(single) == _log(multi)
    assert stats.snapshot()[0]["median_ms"] < 10


def test_a_subrate_overrun_is_counted_and_its_release_skipped(write_graph):
    path = write_graph("""
        servolink: 1
        rate: 0.01
        blocks:
          c: {type: Clock}
          to_slow: {type: RateTransition, rate: 0.05}
          work: {type: Busy, rate: 0.05, params: {seconds: 0.12}}
          back: {type: RateTransition, rate: 0.01}
        links: [c.y -> to_slow.in, to_slow.out -> work.u, work.y -> back.in]
    """)
    multi = MultiTaskSimulator(compile_file(path), log=["back.out", "c.y"], realtime=True)
    stats = TickStats(multi)
    multi.monitor = stats.record
    multi.on_overrun = stats.subrate_overrun
    start = time.monotonic()
    assert Runner(multi, stats, steps=50).run() == 50
    elapsed = time.monotonic() - start
    # 10 slow releases, each instance takes 2.4 slow periods: most releases are skipped,
    # while the fast task keeps its pace (no burst, no waiting for the slow one)
    assert 3 <= multi.overruns[1] <= 9
    assert stats.snapshot()[1]["overruns"] == multi.overruns[1]
    assert multi.overruns[0] == 0
    assert elapsed < 0.5 + 0.12 + 0.5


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

    family = "discrete"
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
