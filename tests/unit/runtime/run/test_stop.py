"""Block.request_stop and the Stop block: the tick in which the input becomes nonzero is
the run's last, complete (its updates run), under every runner. Expected tick counts by
hand: a 0.5 s clock compared with >= 2.0 is first true at t = 2.0, tick 4, so ticks 0..4
run (5 ticks) whatever the number asked for."""
import pytest

from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.multitask import MultiTaskSimulator
from servolink.runtime.run.pacing import Runner, TickStats
from servolink.runtime.run.scheduler import Simulator

GRAPH = """
servolink: 1
name: stop_demo
rate: 0.5
blocks:
  clock: {type: Clock}
  late: {type: CompareToConstant, params: {operator: ">=", constant: 2.0}}
  finish: {type: Stop}
  ones: {type: Constant, params: {value: 1}}
  count: {type: DiscreteIntegrator}
links:
  - clock.y -> late.u
  - late.y -> finish.u
  - ones.y -> count.u
"""


@pytest.fixture
def graph(write_graph):
    return write_graph(GRAPH)


def test_the_tick_whose_input_is_nonzero_is_the_last_and_completes(graph):
    sim = Simulator(compile_file(graph), log=["count.y"])
    assert sim.run(steps=100) == 5
    times, values = sim.recorded()["count.y"]
    assert [float(t) for t in times] == [0.0, 0.5, 1.0, 1.5, 2.0]  # ticks 0..4
    # forward Euler, K = 1, Ts = 0.5: y = 0.5 k; the update of tick 4 ran as well, so the
    # state is one step further than the last output
    assert [float(v) for v in values] == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert float(sim.model.by_path["count"].block.x) == 2.5


def test_advance_after_the_stop_runs_nothing(graph):
    sim = Simulator(compile_file(graph))
    sim.start()
    assert sim.advance(3) == 3
    assert sim.advance(100) == 2  # ticks 3 and 4
    assert sim.advance(10) == 0
    assert sim.next_tick == 5
    sim.stop()


def test_multitask_and_paced_runs_stop_at_the_same_tick(graph, write_graph):
    multi = MultiTaskSimulator(compile_file(graph))
    assert multi.run(steps=100) == 5
    # paced on the real clock: the same graph ten times faster (0.05 s, true at 0.2 s)
    fast = write_graph(GRAPH.replace("rate: 0.5", "rate: 0.05")
                       .replace("constant: 2.0", "constant: 0.2"), "fast.yaml")
    sim = Simulator(compile_file(fast))
    paced = Runner(sim, TickStats(sim), steps=100)
    assert paced.run() == 5


def test_stop_time_is_the_runs_default_length(write_graph, capsys):
    from servolink.runtime.app.cli import main
    # rate 0.5 s, stop_time 1.5 s: ticks at t = 0, 0.5, 1.0 and 1.5 (the end included)
    path = write_graph("""
        servolink: 1
        name: bounded
        rate: 0.5
        stop_time: 1.5
        blocks:
          c: {type: Constant}
        """, "bounded.yaml")
    assert main(["run", path]) == 0
    assert "ran 4 ticks of 0.5 s (t = 0 .. 1.5 s)" in capsys.readouterr().err
    assert main(["run", path, "--duration", "0.5"]) == 0  # the command line wins
    assert "ran 2 ticks" in capsys.readouterr().err


def test_a_bad_stop_time_names_its_line(write_graph):
    from servolink.runtime.api.errors import GraphError
    path = write_graph("servolink: 1\nname: bad\nstop_time: -2\nblocks:\n"
                       "  c: {type: Constant}\n", "bad.yaml")
    with pytest.raises(GraphError, match="'stop_time' must be a number of seconds >= 0") \
            as caught:
        compile_file(path)
    assert caught.value.line == 3 and caught.value.file.endswith("bad.yaml")


def test_a_newer_simulator_of_the_model_retires_the_older_one(graph):
    """The blocks are one set of objects: the Simulator made last owns their clocks. The
    older one, run afterwards, would read the newer one's tick (Block.time, Stop) and
    share its states; it refuses instead of running wrongly."""
    from servolink.runtime.api.errors import GraphError
    from servolink.runtime.run.scheduler import RunError

    model = compile_file(graph)
    older = Simulator(model)
    newer = Simulator(model)
    with pytest.raises(RunError, match="newer Simulator"):
        older.run(steps=100)
    assert newer.run(steps=100) == 5  # its own Stop is seen: ticks 0..4
    running = Simulator(model)
    running.start()
    with pytest.raises(GraphError, match="running in another simulation"):
        Simulator(model)
    running.stop()
    assert Simulator(model).run(steps=100) == 5  # a stopped one gives the blocks back
