"""One parameter-change path: a name is resolved by one function and a value validated
once, whether it comes from --set, a tuning request or saving; saving compiles at most
twice. The counts are of calls into the real functions (wrapped, not replaced), and the
expected numbers follow from the rule itself: one validation per given value, one
compile of the file as it is and one of the saved text."""
import pytest

from servolink.runtime.api import registry
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.params import Param
from servolink.runtime.build import compiler
from servolink.runtime.build.changes import parse_assignments
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.tuning import save

GRAPH = """
servolink: 1
rate: 0.1
parameters:
  gain: 2.0
blocks:
  src: {type: Step, params: {step_time: 0.2}}
  amp: {type: Gain, params: {k: $gain}}
  pid: {type: DiscretePID, params: {P: 1.5, I: 0.5}}
  sat: {type: Saturation, params: {upper: 9.0, lower: -9.0}}
links:
  - src.y -> amp.u
  - amp.y -> pid.e
  - pid.u -> sat.u
"""


@pytest.fixture
def validations(monkeypatch):
    """Count Param.validate calls by parameter name (the real method runs), from after
    the block classes are defined (a default is checked once, then)."""
    registry.all_blocks()
    counts: dict[str, int] = {}
    real = Param.validate

    def counting(self, value, owner=None):
        counts[self.name] = counts.get(self.name, 0) + 1
        return real(self, value, owner)

    monkeypatch.setattr(Param, "validate", counting)
    return counts


def test_set_validates_the_value_once(write_graph, validations):
    path = write_graph(GRAPH)
    model = compile_file(path, parse_assignments(["pid.P=2"]))
    assert model.by_path["pid"].block.P == 2.0
    assert validations["P"] == 1


def test_a_value_in_the_file_is_validated_once(write_graph, validations):
    compile_file(write_graph(GRAPH))
    assert validations["upper"] == 1 and validations["I"] == 1


def test_a_tuning_change_is_validated_once(write_graph, validations):
    model = compile_file(write_graph(GRAPH))
    validations.clear()
    plan = model.plan_changes({"pid.P": 3.0, "gain": 4.0})
    assert validations == {"P": 1, "k": 1}  # gain reaches amp.k, validated there
    assert {cb.path: v for cb, v in plan.blocks.items()} == {"pid": {"P": 3.0},
                                                              "amp": {"k": 4.0}}


def test_one_resolver_says_the_same_for_every_path(write_graph):
    path = write_graph(GRAPH)
    model = compile_file(path)
    with pytest.raises(GraphError) as by_set:
        compile_file(path, {"pid.p": 2.0})
    with pytest.raises(GraphError) as by_plan:
        model.plan_changes({"pid.p": 2.0})
    with pytest.raises(GraphError) as by_save:
        save.save_tuned(model, path, {"pid.p": 2.0})
    for caught in (by_set, by_plan, by_save):
        assert "did you mean 'pid.P'" in caught.value.hint


def test_saving_compiles_at_most_twice_and_writes_the_value(write_graph, monkeypatch):
    path = write_graph(GRAPH)
    model = compile_file(path)
    compiles = []
    real = compiler.compile_file

    def counting(*args, **kwargs):
        compiles.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(save, "compile_file", counting)
    result = save.save_tuned(model, path, {"pid.P": 2.5, "gain": 3.0, "sat.upper": 9.0})
    assert result["changed"] == ["pid.P", "gain"]  # sat.upper is what the file says
    assert len(compiles) == 2
    saved = real(path)
    assert saved.by_path["pid"].block.P == 2.5 and saved.by_path["amp"].block.k == 3.0


def test_a_plan_tried_on_the_workspace_never_undoes_an_applied_one(write_graph):
    """plan_changes tries workspace values on the shared entries and restores them. An
    apply() from the tick thread while a trial is in force must wait for it (both hold
    model.workspace_lock); otherwise the restore would undo the applied value. The
    planner is held inside its trial (the real _set_workspace, then a wait) while apply()
    runs on a third thread: apply() must not finish before the trial ends, and the value
    in force afterwards is the applied one."""
    import threading

    model = compile_file(write_graph(GRAPH))
    in_trial, release, applied = threading.Event(), threading.Event(), threading.Event()
    real = model._set_workspace

    def held(raws):
        real(raws)
        if threading.current_thread().name == "planner":
            in_trial.set()
            release.wait(30)

    model._set_workspace = held
    planner = threading.Thread(target=model.plan_changes, args=({"gain": 7.0},),
                               name="planner")
    planner.start()
    assert in_trial.wait(30)
    change = {model.workspace["gain"]: 5.0}

    def apply():
        model.apply(type("Plan", (), {"workspace": change, "blocks": {}})())
        applied.set()

    applier = threading.Thread(target=apply)
    applier.start()
    finished_during_trial = applied.wait(0.3)
    release.set()
    planner.join(30)
    applier.join(30)
    assert not finished_during_trial
    assert model.workspace["gain"].value == 5.0
