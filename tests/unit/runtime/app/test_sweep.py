"""servolink sweep (runtime/app/sweep.py): the sweep file and its schema, clear errors,
the expansion into runs and seeds, the metrics, re-parameterisation through
Simulator.stage, and sweeps through a local process pool (killed workers, failed runs,
Ctrl-C, --resume). The Dask tests are in tests/integration/test_sweep_dask.py (slow)."""
from __future__ import annotations

import json
import math
import os
import signal
import sys
import textwrap

import numpy as np
import pytest
import yaml

from servolink.runtime.api.block import Block, In
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.params import Param
from servolink.runtime.app import sweep as sw
from servolink.runtime.app.cli import main
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator
from tests.paths import REPO

PID = os.path.join(REPO, "graphs", "pid_first_order.yaml")
NONDET = set(sw.NONDETERMINISTIC)


def write(tmp_path, text: str, name: str = "study.yaml") -> str:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return str(path)


PID_SWEEP = f"""
sweep: 1
graph: {PID}
seed: 7
duration: 6.0
grid:
  pid.P: {{values: [0.6, 2.4]}}
  pid.I: {{values: [1.0, 3.0]}}
metrics:
  overshoot: {{overshoot: plant.y, target: 1.0, initial: 0.0}}
  settling_time: {{settling_time: plant.y, target: 1.0, band: 0.02, from: 0.5}}
"""


def hand_step_metrics(p_gain: float, i_gain: float) -> tuple[float, float]:
    """The graph run directly with the gains, its plant.y measured by plain loops:
    percent overshoot of the unit step, and the time from 0.5 s of the first sample from
    which every later sample is within 1 +- 0.02."""
    sim = Simulator(compile_file(PID, {"pid.P": p_gain, "pid.I": i_gain}), log=["plant.y"])
    sim.run(steps=sim.steps_for(6.0))
    times, values = sim.recorded()["plant.y"]
    peak = max(values)
    overshoot = max(peak - 1.0, 0.0) * 100.0
    settle = None
    for t, y in zip(times, values):
        if t < 0.5 - 1e-9:
            continue
        if abs(y - 1.0) <= 0.02:
            if settle is None:
                settle = t
        else:
            settle = None
    return overshoot, (math.nan if settle is None else settle - 0.5)


def comparable(rows):
    """Rows without the columns that differ between executors; NaN as a string."""
    return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
             for k, v in r.items() if k not in NONDET} for r in sorted(rows,
                                                                     key=lambda r: r["run"])]


# -- the file and its schema -------------------------------------------------------------

def test_schema_is_a_valid_json_schema_and_sweep_files_follow_it():
    jsonschema = pytest.importorskip("jsonschema")
    schema = sw.json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    files = sorted(os.listdir(os.path.join(REPO, "sweeps")))
    assert "pid_gains.yaml" in files
    for name in files:
        path = os.path.join(REPO, "sweeps", name)
        with open(path) as handle:
            jsonschema.validate(yaml.safe_load(handle), schema)
        loaded = sw.load_sweep(path)
        assert loaded.runs


def test_the_schema_command_prints_the_declaration(capsys):
    assert main(["sweep", "--schema"]) == 0
    assert json.loads(capsys.readouterr().out) == sw.json_schema()


BAD = [
    # (text, line, what the message says)
    ("sweep: 1\ngraph: G\nduration: 1\nmetric: {a: {final: plant.y}}\n", 4,
     ["unknown key 'metric'", "did you mean 'metrics'"]),
    ("sweep: 1\ngraph: G\nmetrics: {a: {final: plant.y}}\n", 1,
     ["none of duration, steps given"]),
    ("sweep: 1\ngraph: G\nduration: 1\nsteps: 5\nmetrics: {a: {final: plant.y}}\n", 1,
     ["more than one of duration, steps"]),
    ("sweep: 2\ngraph: G\nduration: 1\nmetrics: {a: {final: plant.y}}\n", 1,
     ["sweep: 2 is not accepted", "the format version, 1"]),
    ("sweep: 1\ngraph: G\nduration: 1\nmetrics:\n  a: {final: plant.y}\n"
     "  b: {peak: plant.y}\n", 6,
     ["metrics.b", "none of final, mean, max", "exactly one of"]),
    ("sweep: 1\ngraph: G\nduration: 1\ngrid:\n  pid.P: {values: [1], range: [0, 1]}\n"
     "metrics: {a: {final: plant.y}}\n", 5, ["grid.pid.P", "more than one of values, range"]),
    ("sweep: 1\ngraph: G\nduration: 1\ngrid:\n  pid.P: {range: [0, 1], num: 3, step: 1}\n"
     "metrics: {a: {final: plant.y}}\n", 5, ["more than one of num, step"]),
    ("sweep: 1\ngraph: G\nduration: 1\ngrid:\n  pid.P: {log_range: [0, 1], num: 3}\n"
     "metrics: {a: {final: plant.y}}\n", 5, ["grid.pid.P.log_range[0]", "is not above 0"]),
    ("sweep: 1\ngraph: G\nduration: -1\nmetrics: {a: {final: plant.y}}\n", 3,
     ["duration", "-1 is below 0", "simulated seconds"]),
    ("sweep: 1\ngraph: G\nduration: 1\nmetrics:\n  s: {settling_time: plant.y, target: 1}\n",
     5, ["metrics.s", "'band' is missing", "half-width"]),
    ("sweep: 1\ngraph: G\nduration: 1\nmetrics:\n  2x: {final: plant.y}\n", 5,
     ["'2x' is not a name"]),
    ("sweep: 1\ngraph: G\nduration: 1\nrepeats: two\nmetrics: {a: {final: plant.y}}\n", 4,
     ["repeats", "'two' is not a integer"]),
    ("sweep: 1\ngraph: G\nduration: 1\nmetrics: {a: {final: plant.y}}\nkeep: everything\n", 5,
     ["keep", "metrics (only the table)"]),
]


@pytest.mark.parametrize("text,line,says", BAD)
def test_bad_files_name_file_line_key_and_what_is_accepted(tmp_path, text, line, says):
    path = write(tmp_path, text.replace("graph: G", f"graph: {PID}"))
    with pytest.raises(GraphError) as info:
        sw.load_sweep(path)
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: "), message
    for part in says:
        assert part in message, message


def test_the_checker_and_jsonschema_refuse_the_same_files(tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    validator = jsonschema.Draft202012Validator(sw.json_schema())
    for text, _line, _says in BAD:
        assert not validator.is_valid(yaml.safe_load(text)), text


SEMANTIC = [
    ("grid:\n  pid.Q: {values: [1]}\n", 6, ["grid.pid.Q", "no parameter 'pid.Q'",
                                            "did you mean 'pid.P'"]),
    ("grid:\n  pid.P: {values: [1, 2]}\n  pid.I: {values: [1]}\ncombine: zip\n", 7,
     ["grid.pid.I", "combine: zip needs lists of one length: pid.P has 2 values, pid.I 1"]),
    ("metrics:\n  m: {max: plant.z}\n", 6, ["metrics.m", "no signal 'plant.z'",
                                             "did you mean 'plant.y'"]),
    ("metrics:\n  c: {count: 'abs(w) > 1', signals: {y: plant.y}}\n", 6,
     ["metrics.c.count", "'w'", "names: y"]),
    ("metrics:\n  a: {max: plant.y}\n  b: {expr: 'a - c'}\n", 7, ["metrics.b.expr", "'c'"]),
    ("seed_parameters: [pid.X]\n", 5, ["seed_parameters.pid.X", "no parameter"]),
]


@pytest.mark.parametrize("extra,line,says", SEMANTIC)
def test_names_the_graph_does_not_have_are_reported_at_their_line(tmp_path, extra, line,
                                                                   says):
    head = f"sweep: 1\ngraph: {PID}\nduration: 1\n"
    text = head + ("metrics: {m0: {final: plant.y}}\n" + extra if not
                   extra.startswith("metrics") else "# -\n" + extra)
    path = write(tmp_path, text)
    with pytest.raises(GraphError) as info:
        sw.load_sweep(path)
    message = str(info.value)
    assert message.startswith(f"{path}:{line}: "), message
    for part in says:
        assert part in message, message


def test_yaml_mistakes_come_from_the_line_aware_loader(tmp_path):
    path = write(tmp_path, f"sweep: 1\ngraph: {PID}\nduration: 1\nduration: 2\n")
    with pytest.raises(GraphError, match=r":4: key 'duration' is given twice"):
        sw.load_sweep(path)


# -- expansion, seeds --------------------------------------------------------------------

def test_grids_cross_zip_ranges_random_draws_and_seeds(tmp_path):
    path = write(tmp_path, f"""
        sweep: 1
        graph: {PID}
        seed: 99
        steps: 10
        repeats: 2
        grid:
          pid.P: {{range: [1, 2], num: 3}}
          pid.I: {{log_range: [0.1, 10], num: 3}}
          pid.D: {{range: [0, 1], step: 0.5}}
        combine: zip
        random:
          samples: 4
          parameters:
            tau_s: {{uniform: [0.4, 0.6]}}
            plant_gain: {{choice: [1.5, 2.5]}}
        metrics: {{y: {{final: plant.y}}}}
    """)
    s = sw.load_sweep(path)
    points = [(1.0, 0.1, 0.0), (1.5, 1.0, 0.5), (2.0, 10.0, 1.0)]
    # the random draws: the first child of SeedSequence(99), in the file's order
    rng = np.random.default_rng(np.random.SeedSequence(99).spawn(1)[0])
    taus = rng.uniform(0.4, 0.6, size=4)
    gains = [[1.5, 2.5][i] for i in rng.integers(0, 2, size=4)]
    assert len(s.runs) == 3 * 4 * 2
    seeds = np.random.SeedSequence(99).spawn(2)[1].spawn(len(s.runs))
    for run in s.runs:
        p, k = divmod(run.point, 4)
        params = dict(run.params)
        assert (params["pid.P"], params["pid.I"], params["pid.D"]) == pytest.approx(points[p])
        assert params["tau_s"] == taus[k] and params["plant_gain"] == gains[k]
        assert run.repeat == run.run % 2 and run.point == run.run // 2
        assert run.seed == int(seeds[run.run].generate_state(1)[0])
    assert s.parameters == ["pid.P", "pid.I", "pid.D", "tau_s", "plant_gain"]
    assert s.study.tunable == {"pid.P", "pid.I", "pid.D", "tau_s", "plant_gain"}
    assert sw.load_sweep(path).study.fingerprint == s.study.fingerprint


def test_a_seed_workspace_parameter_receives_each_runs_seed(tmp_path):
    graph = tmp_path / "seeded.yaml"
    graph.write_text(textwrap.dedent("""
        servolink: 1
        name: seeded
        rate: 0.1
        parameters: {seed: 0}
        blocks:
          c: {type: Constant, params: {value: "$seed"}}
          g: {type: Gain, params: {k: 1}}
        links: [c.y -> g.u]
    """))
    path = write(tmp_path, """
        sweep: 1
        graph: seeded.yaml
        seed: 5
        steps: 2
        repeats: 3
        metrics: {seen: {final: g.y}, mean: {mean: g.y}, low: {min: g.y}}
    """)
    s = sw.load_sweep(path)
    assert s.seed_parameters == ["seed"]
    rows = [sw.run_job(sw.Job(s.study, run, ("seed",))) for run in s.runs]
    assert [r["seen"] for r in rows] == [float(sw.run_seed(5, i)) for i in range(3)]
    # the constant signal holds the run's seed from its first sample (not the graph's 0)
    assert [r["low"] for r in rows] == [r["mean"] for r in rows] == [r["seen"] for r in rows]
    assert len({r["seen"] for r in rows}) == 3


# -- metrics ------------------------------------------------------------------------------

def test_metrics_against_hand_computed_values():
    t = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    y = [0.0, 0.5, 1.3, 0.9, 1.05, 1.01]
    r = [0.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    recorded = {"a.y": (t, y), "b.y": (t[::2], r[::2]), "v.y": (t, [[v, -v] for v in y])}
    M = sw.Metric
    metrics = [
        M("final", "final", "a.y"), M("mean", "mean", "a.y", (("window", [0.2, 0.4]),)),
        M("max", "max", "a.y"), M("min", "min", "a.y", (("window", [0.1, None]),)),
        M("rms", "rms", "a.y", (("window", [None, 0.2]),)),
        M("over", "overshoot", "a.y", (("target", 1.0),)),
        M("settle", "settling_time", "a.y", (("target", 1.0), ("band", 0.1),
                                             ("from", 0.1))),
        M("never", "settling_time", "a.y", (("target", 1.0), ("band", 0.001))),
        M("err", "error", "a.y", (("against", "b.y"), ("measure", "max_abs"))),
        M("err_rms", "error", "a.y", (("against", 1.0),)),
        M("count", "count", "abs(x - 1) > 0.2", (("signals", {"x": "a.y"}),)),
        M("neg", "max", "v.y", (("index", 1),)),
        M("double", "expr", "2 * over"),
    ]
    got = sw.compute_metrics(metrics, recorded)
    assert got["final"] == 1.01
    assert got["mean"] == pytest.approx((1.3 + 0.9 + 1.05) / 3)
    assert got["max"] == 1.3 and got["min"] == 0.5
    assert got["rms"] == pytest.approx(math.sqrt((0 + 0.25 + 1.69) / 3))
    assert got["over"] == pytest.approx(30.0)
    assert got["settle"] == pytest.approx(0.3 - 0.1)  # inside from t = 0.3 on
    assert math.isnan(got["never"])
    # b.y is held: at 0.1 it is still 0 (its sample at 0.0), at 0.3 it is 1 (from 0.2)
    assert got["err"] == pytest.approx(max(abs(0.0), 0.5, 0.3, 0.1, 0.05, 0.01))
    assert got["err_rms"] == pytest.approx(math.sqrt(np.mean((np.array(y) - 1) ** 2)))
    assert got["count"] == 3  # 0.0, 0.5 and 1.3
    assert got["neg"] == 0.0
    assert got["double"] == pytest.approx(60.0)


def test_array_signals_with_rows_that_come_and_go():
    """A K x 3 list of positions, K = 1, 0, 1: element 0 is NaN where there is no row;
    skip_nan leaves those samples out, and `x == x` counts the samples that have one."""
    t = np.array([0.0, 0.1, 0.2])
    xyz = [np.array([[1.0, 2.0, 3.0]]), np.zeros((0, 3)), np.array([[4.0, 5.0, 6.0]])]
    M = sw.Metric
    got = sw.compute_metrics([
        M("mean", "mean", "l.xyz", (("index", 0),)),
        M("mean_x", "mean", "l.xyz", (("index", 0), ("skip_nan", True))),
        M("mean_z", "mean", "l.xyz", (("index", 2), ("skip_nan", True))),
        M("found", "count", "x == x", (("signals", {"x": "l.xyz"}), ("index", 0))),
        M("beyond", "max", "l.xyz", (("index", 3), ("skip_nan", True))),
    ], {"l.xyz": (t, xyz)})
    assert math.isnan(got["mean"])
    assert got["mean_x"] == 2.5 and got["mean_z"] == 4.5 and got["found"] == 2
    assert math.isnan(got["beyond"])
    with pytest.raises(GraphError, match="is an array"):
        sw.compute_metrics([M("m", "mean", "l.xyz")], {"l.xyz": (t, xyz)})


# -- runs in a worker ---------------------------------------------------------------------

def test_staged_runs_equal_fresh_builds_and_the_model_is_compiled_once(tmp_path):
    s = sw.load_sweep(write(tmp_path, PID_SWEEP.replace("metrics:", "keep: {signals: "
                                                        "[plant.y]}\nmetrics:")))
    sw._LOCAL.__dict__.clear()
    first = sw.simulate(s.study, {"pid.P": 2.4, "pid.I": 3.0})
    sw.simulate(s.study, {"pid.P": 0.6, "pid.I": 1.0})
    again = sw.simulate(s.study, {"pid.P": 2.4, "pid.I": 3.0})
    assert sw._LOCAL.compiles == 1
    sim = Simulator(compile_file(PID, {"pid.P": 2.4, "pid.I": 3.0}), log=["plant.y"])
    sim.run(steps=sim.steps_for(6.0))
    direct = sim.recorded()["plant.y"]
    for run in (first, again):
        assert list(run["plant.y"][1]) == list(direct[1])
        assert list(run["plant.y"][0]) == list(direct[0])


def test_structural_parameters_are_built_in(tmp_path):
    path = write(tmp_path, PID_SWEEP.replace("  pid.I: {values: [1.0, 3.0]}",
                                             "  pid.anti_windup: {values: [none, clamping]}")
                 .replace("pid.P: {values: [0.6, 2.4]}", "pid.P: {values: [4.8]}"))
    s = sw.load_sweep(path)
    assert s.study.tunable == {"pid.P"}
    sw._LOCAL.__dict__.clear()
    for run in s.runs:
        values = dict(run.params)
        got = sw.simulate(s.study, values)["plant.y"][1]
        sim = Simulator(compile_file(PID, values), log=["plant.y"])
        sim.run(steps=sim.steps_for(6.0))
        assert list(got) == list(sim.recorded()["plant.y"][1])
    assert sw._LOCAL.compiles == 2


# -- sweeps on a process pool ---------------------------------------------------------------

def test_pool_sweep_gives_the_hand_computed_metrics(tmp_path):
    pytest.importorskip("pyarrow", reason="servolink sweep writes Parquet: pip install -e "
                                          "'.[sweep]'")
    s = sw.load_sweep(write(tmp_path, PID_SWEEP), str(tmp_path / "out"))
    outcome = sw.run_sweep(s, sw.Executors(jobs=2))
    assert outcome.done == 4 and outcome.failed == 0 and not outcome.interrupted
    rows = {(r["pid.P"], r["pid.I"]): r for r in outcome.rows}
    for gains in [(0.6, 3.0), (2.4, 3.0)]:
        overshoot, settling = hand_step_metrics(*gains)
        assert rows[gains]["overshoot"] == pytest.approx(overshoot, abs=1e-12)
        assert rows[gains]["settling_time"] == pytest.approx(settling, abs=1e-12)
    assert rows[(0.6, 3.0)]["overshoot"] > 5  # the grid is not trivial
    # P = 2.4, I = 1.0 creeps up: still outside the band at 6 s, so NaN (never settled)
    assert math.isnan(hand_step_metrics(2.4, 1.0)[1])
    assert math.isnan(rows[(2.4, 1.0)]["settling_time"])
    # the written tables hold the same rows
    pq = pytest.importorskip("pyarrow.parquet")
    assert comparable(pq.read_table(outcome.files[0]).to_pylist()) == comparable(outcome.rows)
    with open(outcome.files[1]) as handle:
        lines = handle.read().splitlines()
    assert lines[0] == ",".join(s.columns) and len(lines) == 5
    # one process gives the same table
    one = sw.run_sweep(sw.load_sweep(write(tmp_path, PID_SWEEP), str(tmp_path / "one")),
                       sw.Executors(jobs=1))
    assert comparable(one.rows) == comparable(outcome.rows)


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    pytest.importorskip("pyarrow")
    path = write(tmp_path, PID_SWEEP.replace("pid.I: {values: [1.0, 3.0]}",
                                             "pid.N: {values: [20, -1]}"))
    outcome = sw.run_sweep(sw.load_sweep(path, str(tmp_path / "o")), sw.Executors(jobs=2))
    failed = [r for r in outcome.rows if r["status"] != "ok"]
    assert [r["pid.N"] for r in failed] == [-1, -1]
    assert all("pid" in r["error"] and "N" in r["error"] for r in failed), failed
    assert all(math.isnan(r["overshoot"]) for r in failed)
    assert sum(r["status"] == "ok" for r in outcome.rows) == 2


def test_ctrl_c_keeps_what_finished_and_resume_does_the_rest(tmp_path):
    pytest.importorskip("pyarrow")
    path = write(tmp_path, PID_SWEEP)
    out = str(tmp_path / "o")
    seen = []

    def interrupt(row):
        seen.append(row["run"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    first = sw.run_sweep(sw.load_sweep(path, out), sw.Executors(jobs=1), on_row=interrupt)
    assert first.interrupted and len(first.rows) == 2
    assert sorted(r["run"] for r in sw.read_results(out)) == sorted(seen)
    rest = sw.run_sweep(sw.load_sweep(path, out), sw.Executors(jobs=2), resume=True)
    assert rest.skipped == 2 and rest.done == 2
    whole = sw.run_sweep(sw.load_sweep(path, str(tmp_path / "whole")), sw.Executors(jobs=2))
    assert comparable(rest.rows) == comparable(whole.rows)
    assert comparable(sw.read_results(out)) == comparable(whole.rows)
    # another sweep into the same folder is refused with --resume
    changed = write(tmp_path, PID_SWEEP.replace("[0.6, 2.4]", "[0.6, 2.5]"))
    with pytest.raises(GraphError, match="made by another sweep"):
        sw.run_sweep(sw.load_sweep(changed, out), sw.Executors(jobs=1), resume=True)


def test_closing_the_pool_ends_a_worker_that_never_takes_its_sentinel():
    """sweep._close after the last run: a worker that cannot take its end-of-work
    sentinel (here stopped with SIGSTOP; in a sweep, one waiting on the task queue's lock
    that a killed worker held) is killed after the grace time, where shutdown(wait=True)
    would wait for it for ever."""
    executor = sw.Executors(jobs=2).make()
    assert executor.submit(os.getpid).result() > 0
    processes = list(executor._processes.values())
    assert len(processes) == 2
    os.kill(processes[0].pid, signal.SIGSTOP)
    sw._close(executor, grace_s=0.5)
    # gone and reaped: no /proc entry (not Process.is_alive(), which can say True for a
    # child another thread of the pool has just reaped: its waitpid gets ECHILD). The
    # other worker ends by its sentinel, or is killed too when the stopped one held the
    # queue's lock (idle workers take turns holding it).
    assert [p.pid for p in processes if os.path.exists(f"/proc/{p.pid}")] == []


def test_a_pool_worker_killed_during_a_sweep_loses_no_run(tmp_path):
    pytest.importorskip("pyarrow")
    # 16 runs, so that work is still queued or running when the first row comes back
    # and the worker that sent it is killed (with 4, a loaded machine could finish them
    # all before the kill: nothing broke, and the test failed)
    path = write(tmp_path, PID_SWEEP.replace("duration: 6.0", "duration: 20.0")
                 .replace("[0.6, 2.4]", "[0.6, 1.2, 1.8, 2.4]")
                 .replace("[1.0, 3.0]", "[1.0, 1.5, 2.0, 3.0]"))
    killed = []

    def kill_one(row):
        if not killed:
            pid = int(row["worker"].rsplit(":", 1)[1])
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    executors = sw.Executors(jobs=2)
    outcome = sw.run_sweep(sw.load_sweep(path, str(tmp_path / "o")), executors,
                           on_row=kill_one)
    assert killed and executors.restarts >= 1
    assert sorted(r["run"] for r in outcome.rows) == list(range(16))
    assert all(r["status"] == "ok" for r in outcome.rows)
    calm = sw.run_sweep(sw.load_sweep(path, str(tmp_path / "c")), sw.Executors(jobs=2))
    assert comparable(outcome.rows) == comparable(calm.rows)


class SweepKiller(Block):
    """A test block: at tick 3, kills its own process when `kill` is true."""

    inputs = (In("u"),)
    kill = Param("bool", False, tunable=True, doc="kill the process at tick 3")

    def output(self, u):
        if self.kill and round(self.time / self.Ts) == 3:
            os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.skipif(sys.platform != "linux", reason="forked pool workers inherit the block")
def test_a_run_that_kills_its_worker_every_time_is_recorded_as_failed(tmp_path):
    pytest.importorskip("pyarrow")
    import multiprocessing

    from servolink.runtime.api import registry

    registry.all_blocks()
    registry.register(SweepKiller)
    try:
        graph = tmp_path / "killer.yaml"
        graph.write_text(textwrap.dedent("""
            servolink: 1
            name: killer
            rate: 0.01
            blocks:
              c: {type: Constant, params: {value: 1.0}}
              g: {type: Gain, params: {k: 2}}
              k: {type: SweepKiller, rate: 0.01}
            links: [c.y -> g.u, g.y -> k.u]
        """))
        path = write(tmp_path, """
            sweep: 1
            graph: killer.yaml
            steps: 10
            grid: {k.kill: {values: [false, true, false, false]}}
            metrics: {y: {final: g.y}}
        """)
        executors = sw.Executors(jobs=2, mp_context=multiprocessing.get_context("fork"))
        outcome = sw.run_sweep(sw.load_sweep(path, str(tmp_path / "o")), executors)
    finally:
        registry._registry.pop("SweepKiller", None)
    status = {r["run"]: (r["status"], r["error"]) for r in outcome.rows}
    assert sorted(status) == [0, 1, 2, 3]
    assert status[1] == ("failed", sw.WORKER_DIED)
    assert all(status[i] == ("ok", "") for i in (0, 2, 3))
    assert [r["y"] for r in outcome.rows if r["status"] == "ok"] == [2.0, 2.0, 2.0]


# -- the command --------------------------------------------------------------------------

def test_the_command_writes_tables_and_plots(tmp_path, capsys):
    pytest.importorskip("pyarrow")
    pytest.importorskip("matplotlib")
    path = write(tmp_path, PID_SWEEP)
    out = tmp_path / "o"
    code = main(["sweep", path, "--jobs", "2", "--out", str(out), "--plot", "overshoot",
                 "--plot", "settling_time:pid.P,pid.I", "--plot", "overshoot:pid.I/pid.P"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "4/4 runs, 0 failed" in err
    for name in ("results.parquet", "results.csv", "sweep.json", "overshoot_pid-P.png",
                 "settling_time_pid-P_pid-I.png", "overshoot_pid-I_pid-P.png"):
        assert (out / name).stat().st_size > 0, name
    with open(out / "overshoot_pid-P.png", "rb") as handle:
        assert handle.read(8) == b"\x89PNG\r\n\x1a\n"
    # --resume with finished results runs nothing and only plots
    code = main(["sweep", path, "--out", str(out), "--resume", "--plot", "overshoot"])
    err = capsys.readouterr().err
    assert code == 0 and "4 kept from before" in err and "0/0 runs" not in err


def test_missing_packages_are_named_with_the_install_line(tmp_path, capsys, monkeypatch):
    path = write(tmp_path, PID_SWEEP)
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    assert main(["sweep", path, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "needs the package 'pyarrow'" in err and "pip install -e '.[sweep]'" in err
    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.delitem(sys.modules, "pyarrow")
    assert main(["sweep", path, "--dask", "local:2"]) == 2
    assert "--dask needs the package 'distributed'" in capsys.readouterr().err


def test_a_failed_run_makes_the_command_exit_1(tmp_path, capsys):
    pytest.importorskip("pyarrow")
    path = write(tmp_path, PID_SWEEP.replace("pid.I: {values: [1.0, 3.0]}",
                                             "pid.N: {values: [-1]}"))
    assert main(["sweep", path, "--jobs", "1", "--out", str(tmp_path / "o")]) == 1
    assert "run 0 failed: " in capsys.readouterr().err


def test_runs_go_in_chunks_sized_by_their_time_and_give_the_same_rows(tmp_path):
    pytest.importorskip("pyarrow")
    chunks = sw._Chunks(workers=2, target_s=0.05)
    assert chunks.size(1000) == 1  # nothing timed yet
    for _ in range(4):
        chunks.record({"seconds": 0.002})
    assert chunks.size(1000) == 25  # 0.05 s / 2 ms
    assert chunks.size(20) == 5  # the rest shared: left // (2 x workers)
    chunks.record({"seconds": 1e-7})
    assert chunks.size(10**6) <= sw._Chunks.MAX_CHUNK
    path = write(tmp_path, PID_SWEEP.replace("pid.P: {values: [0.6, 2.4]}",
                                             "pid.P: {range: [0.3, 4.8], num: 40}")
                 .replace("duration: 6.0", "duration: 1.0"))
    s = sw.load_sweep(path, str(tmp_path / "o"))
    outcome = sw.run_sweep(s, sw.Executors(jobs=2))
    one_by_one = [sw.run_job(sw.Job(s.study, run, ())) for run in s.runs]
    assert len(outcome.rows) == 80
    assert comparable(outcome.rows) == comparable(one_by_one)


def test_a_worker_that_differs_from_the_sweep_fails_its_runs_saying_what_differs(tmp_path):
    import dataclasses

    s = sw.load_sweep(write(tmp_path, PID_SWEEP))
    assert dict(s.study.environment)["servolink source"] == sw.source_digest()
    env = dict(s.study.environment, numpy="0.0.1")
    cases = [
        (dataclasses.replace(s.study, environment=tuple(env.items()), fingerprint="a"),
         f"numpy {np.__version__} here, 0.0.1 where the sweep was started"),
        (dataclasses.replace(s.study, files=tuple((rel, "0" * 64) for rel, _ in
                                                  s.study.files), fingerprint="b"),
         "pid_first_order.yaml differs from the sweep's copy"),
        (dataclasses.replace(s.study, graph="/nowhere/g.yaml", graph_relative="nowhere.yaml",
                             fingerprint="c"), "no graph file /nowhere/g.yaml"),
    ]
    for study, says in cases:
        row = sw.run_job(sw.Job(study, s.runs[0], ()))
        assert row["status"] == "failed" and says in row["error"], row["error"]
        assert row["error"].startswith(f"worker {os.uname().nodename}: ")


def test_stopping_an_executor_whose_shutdown_takes_no_cancel_futures():
    """Dask's ClientExecutor.shutdown(wait) has no cancel_futures (Ctrl-C on --dask)."""
    calls = []

    class ClientExecutorLike:
        def shutdown(self, wait=True):
            calls.append(wait)

    sw._stop(ClientExecutorLike())
    assert calls == [False]
