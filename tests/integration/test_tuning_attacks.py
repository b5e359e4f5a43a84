"""Issue 11, item 2: the attack run's values, on the thesis graph (real model and
Simulator): each is refused with its reason before it is committed, or, where a change
that fails a block is committed all the same, the previous values come back and the run
goes on."""
import os

import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.build import model as model_module
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator
from tests.paths import GRAPHS

THESIS = os.path.join(GRAPHS, "red_object_localization.yaml")


@pytest.fixture
def sim(tmp_path):
    sets = {"video.file": str(tmp_path / "o.mp4"), "snapshot.folder": str(tmp_path),
            "report.csv": str(tmp_path / "o.csv"), "report.quiet": True,
            "resolution": [64, 48]}
    sim = Simulator(compile_file(THESIS, sets), log=["last_index.y", "counter.count"])
    yield sim
    sim.stop()


@pytest.mark.parametrize("name, value, words", [
    ("rig.baseline_m", 1e308, "'baseline_m': 1e+308 is out of range"),
    ("baseline_m", 1e308, "'baseline_m': 1e+308 is out of range"),  # the workspace's
    ("rig.blur_sigma_px", 1e6, "'blur_sigma_px': 1000000.0 is out of range"),
    ("detect_left/clean.kernel", [100000, 100000], "'kernel': [100000, 100000] is out of"),
    ("detect_right.kernel", [100000, 100000], "'kernel': [100000, 100000] is out of"),
])
def test_out_of_bounds_values_are_refused_by_their_declarations(sim, name, value, words):
    sim.start()
    sim.advance(2)
    with pytest.raises(GraphError) as err:
        sim.stage({name: value})
    assert words in str(err.value)
    assert sim.advance(3) == 3 and sim.rolled_back == []


@pytest.mark.parametrize("value", [[], [1, 2]])
def test_a_constant_of_the_wrong_shape_for_the_counter_is_refused_by_a_trial_tick(sim,
                                                                                 value):
    sim.start()
    sim.advance(11)  # every rate has run once: the trial has the counter's inputs
    with pytest.raises(GraphError) as err:
        sim.stage({"one.value": value})
    # one.y feeds last_index (Sum: count - value, now not a scalar) and that the
    # Counter's limit: the Counter's own error, named, and nothing committed
    assert err.value.path == "counter"
    assert "the change would make this block fail: input 'limit' must be one number" in \
        err.value.message
    assert sim.version == 0 and sim.model.by_path["one"].block.value == 1.0
    assert sim.advance(20) == 20


def test_a_committed_change_that_fails_a_block_is_rolled_back_and_the_run_goes_on(sim):
    # staged before the first tick, there is nothing recorded to try it on: committed at
    # tick 0, where the 1 s Counter's update fails on its limit last_index.y = 2 - [1, 2]
    sim.start()
    version = sim.stage({"one.value": [1, 2]})
    assert sim.advance(31) == 31
    assert [v for v, _ in sim.rolled_back] == [version]
    assert sim.rolled_back[0][1] == ("counter: input 'limit' must be one number, got "
                                     "[1.0, 0.0]; the limit is a count: a scalar signal "
                                     "(at tick 0)")
    assert sim.model.by_path["one"].block.value == 1.0
    # the Counter refuses the vector limit in its output phase at tick 0: the rest of that
    # tick is skipped (nothing of it is logged), then limit 1 (2 balls at 64x48): the count
    # cycles 0, 1, 0 from tick 10
    assert sim.recorders["last_index.y"] == ([10, 20, 30], [1.0, 1.0, 1.0])
    assert sim.recorders["counter.count"] == ([10, 20, 30], [0, 1, 0])


def test_a_change_past_the_trial_budget_is_rolled_back_at_the_failing_tick(sim,
                                                                           monkeypatch):
    sim.start()
    sim.advance(2)
    monkeypatch.setattr(model_module, "TRIAL_BUDGET_S", -1.0)  # the trial tries nothing
    version = sim.stage({"one.value": []})
    assert sim.advance(30) == 30  # the Counter's next update, tick 10, fails: undone
    assert [v for v, _ in sim.rolled_back] == [version]
    assert sim.rolled_back[0][1].startswith("counter: input 'limit' must be one number, got "
                                            "[]") and sim.rolled_back[0][1].endswith(
        "(at tick 10)")
    assert sim.model.by_path["one"].block.value == 1.0
    # count 0 at tick 0; tick 10 fails in the Counter's output and is skipped (its update
    # too), so the count is 1 at tick 20 and wraps to 0 at 30
    assert sim.recorders["last_index.y"] == ([0, 20, 30], [1.0, 1.0, 1.0])
    assert sim.recorders["counter.count"] == ([0, 20, 30], [0, 1, 0])


def test_a_failure_outside_the_changed_blocks_reach_is_not_rolled_back(sim, monkeypatch):
    sim.start()
    sim.advance(2)
    sim.stage({"overlay.thickness": 2})  # nothing downstream of the overlay but sinks
    localize = sim.model.by_path["localize"].block

    def broken(*args):
        raise ValueError("not the change's fault")

    monkeypatch.setattr(localize, "output", broken)
    sim._build()  # the generated calls bind the outputs
    with pytest.raises(Exception, match="not the change's fault"):
        sim.advance(3)
    assert sim.rolled_back == []
