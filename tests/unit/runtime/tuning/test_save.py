"""Saving tuned values back into graph files: only the values' text changes."""
import os
import stat

import pytest

from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api.errors import GraphError
from servolink.runtime.tuning.params_file import load_params_file, write_params_file
from servolink.runtime.tuning.save import save_tuned
from servolink.runtime.tuning.yaml_values import flow
from tests.paths import REPO

SUB = """\
servolink: 1
name: scaler
inputs: [u]
outputs: [y]
parameters:
  k: 2.0          # the instance's gain
  offsets: [0, 0]
blocks:
  gain: {type: Gain, params: {k: $k}}
  bias: {type: Constant, params: {value: 0.5}}   # not bound: shared by every instance
  add: {type: Sum, params: {signs: "++"}}
links:
  - u -> gain.u
  - gain.y -> add.u1
  - bias.y -> add.u2
  - add.y -> y
"""

TOP = """\
# A graph with comments everywhere.
servolink: 1
name: tuned   # inline
rate: 0.1

parameters:
  # before the key
  level: 1.5        # inline on the changed line
  band:             # a block-style list
    - 10            # low
    - 200           # high
  limits: [-5, 5]   # flow style
  # between keys
  scale: "$level * 2"
blocks:
  source:
    type: Constant
    params:
      value: $level     # follows the workspace
  top_gain:
    type: Gain
    # a comment inside the block
    params: {k: 3}    # flow mapping
  inst_a:
    subsystem: scaler.yaml
  inst_b:
    subsystem: scaler.yaml
    params:
      k: 4.0         # inst_b's own gain
  inst_c: {subsystem: scaler.yaml}
  bare: {type: Gain}
  sat: {type: Saturation, params: {upper: 9, lower: -9}}
links:
  - source.y -> top_gain.u, inst_c.u
  - top_gain.y -> inst_a.u
  - inst_a.y -> inst_b.u, bare.u
  - bare.y -> sat.u
# the end
"""


@pytest.fixture
def graph(tmp_path):
    (tmp_path / "scaler.yaml").write_text(SUB)
    path = tmp_path / "top.yaml"
    path.write_text(TOP)
    return str(path)


def save(graph, values):
    return save_tuned(compile_file(graph), graph, values)


def value(model, name):
    if name in model.workspace:  # evaluated here too when no block uses it
        entry = model.workspace[name]
        return entry.scope.evaluate(entry.raw, entry.file, entry.line, name)[0]
    path, _, pname = name.rpartition(".")
    got = getattr(model.by_path[path].block, pname)
    return got.tolist() if hasattr(got, "tolist") else got


def text(path):
    with open(path, newline="") as handle:
        return handle.read()


def test_workspace_values_replace_only_their_text(graph):
    result = save(graph, {"level": 2.25, "limits": [-4, 4.5], "band": [12, 200]})
    assert result == {"file": graph, "backup": graph + ".bak",
                      "changed": ["level", "limits", "band"]}
    expected = (TOP.replace("level: 1.5        #", "level: 2.25        #")
                .replace("- 10            # low", "- 12            # low")
                .replace("limits: [-5, 5]   #", "limits: [-4, 4.5]   #"))
    assert text(graph) == expected  # every other byte, every comment, unchanged
    assert text(graph + ".bak") == TOP
    model = compile_file(graph)
    assert value(model, "level") == 2.25 and value(model, "scale") == 4.5
    assert value(model, "source.value") == 2.25  # still follows $level
    assert value(model, "band") == [12, 200] and value(model, "limits") == [-4, 4.5]


def test_a_list_that_changes_length_is_written_in_flow_style(graph):
    save(graph, {"band": [1, 2, 3]})
    assert text(graph) == TOP.replace(
        "    - 10            # low\n    - 200           # high\n",
        "    [1, 2, 3]           # high\n")
    assert value(compile_file(graph), "band") == [1, 2, 3]


def test_block_parameters_in_place_and_added(graph):
    result = save(graph, {"top_gain.k": 0.5, "bare.k": -2, "sat.upper": 1e-05})
    assert result["changed"] == ["top_gain.k", "bare.k", "sat.upper"]
    expected = (TOP.replace("params: {k: 3}    #", "params: {k: 0.5}    #")
                .replace("bare: {type: Gain}", "bare: {type: Gain, params: {k: -2}}")
                .replace("{upper: 9,", "{upper: 1.0e-05,"))
    assert text(graph) == expected
    model = compile_file(graph)
    assert value(model, "top_gain.k") == 0.5 and value(model, "bare.k") == -2
    assert value(model, "sat.upper") == 1e-05


def test_instance_override_added_and_updated(graph):
    result = save(graph, {"inst_a.k": 7.5, "inst_b.k": 0.25, "inst_c.k": 1.0,
                          "inst_a.offsets": [1, 2]})
    assert result["changed"] == ["inst_a.k", "inst_b.k", "inst_c.k", "inst_a.offsets"]
    expected = (TOP.replace("    subsystem: scaler.yaml\n  inst_b:",
                            "    subsystem: scaler.yaml\n    params:\n      k: 7.5\n"
                            "      offsets: [1, 2]\n  inst_b:")
                .replace("k: 4.0         #", "k: 0.25         #")
                .replace("{subsystem: scaler.yaml}",
                         "{subsystem: scaler.yaml, params: {k: 1.0}}"))
    assert text(graph) == expected
    model = compile_file(graph)
    assert value(model, "inst_a/gain.k") == 7.5 and value(model, "inst_b/gain.k") == 0.25
    assert value(model, "inst_c/gain.k") == 1.0 and value(model, "inst_a.offsets") == [1, 2]
    # the added override is updated in place next time
    save(graph, {"inst_a.k": 8.0})
    assert "    params:\n      k: 8.0\n      offsets: [1, 2]\n  inst_b:" in text(graph)
    assert text(graph + ".bak") == expected
    with open(os.path.dirname(graph) + "/scaler.yaml") as handle:
        assert handle.read() == SUB  # the subsystem file is never written


def test_unchanged_values_are_no_change_and_save_all_tunables_works(graph):
    model = compile_file(graph)
    assert save_tuned(model, graph, {"level": 1.5, "source.value": 1.5, "band": [10.0, 200]}) \
        == {"file": graph, "backup": None, "changed": []}
    assert not os.path.exists(graph + ".bak") and text(graph) == TOP
    # every tunable value of a live model, tuned through the workspace
    plan = model.plan_changes({"level": 3.0})
    model.apply(plan)
    result = save_tuned(model, None, None)
    assert result["changed"] == ["level"]  # source.value follows $level: not written
    assert text(graph) == TOP.replace("level: 1.5        #", "level: 3.0        #")


def test_a_value_that_follows_a_workspace_parameter_is_refused(graph):
    with pytest.raises(GraphError) as exc:
        save(graph, {"source.value": 9.0})
    message = str(exc.value)
    assert "top.yaml:19:" in message
    assert "'source.value' is written as $level: it follows" in message
    assert "tune 'level' instead" in message
    with pytest.raises(GraphError, match="follows the workspace parameter 'level'"):
        save(graph, {"scale": 1.0})  # "$level * 2"
    assert text(graph) == TOP and not os.path.exists(graph + ".bak")


def test_block_parameters_inside_a_subsystem_are_refused(graph):
    with pytest.raises(GraphError) as exc:
        save(graph, {"inst_a/bias.value": 1.0})
    assert "scaler.yaml:10:" in str(exc.value)
    assert "would change every instance" in str(exc.value)
    assert "declare a workspace parameter" in str(exc.value)
    with pytest.raises(GraphError, match=r"follows the workspace parameter 'inst_a.k'.*"
                                         r"tune 'inst_a.k' instead"):
        save(graph, {"inst_a/gain.k": 1.0})
    # all or nothing: a good value next to a refused one is not written either
    with pytest.raises(GraphError):
        save(graph, {"level": 5.0, "inst_a/bias.value": 1.0})
    assert text(graph) == TOP


def test_nested_instances_are_refused(tmp_path):
    (tmp_path / "scaler.yaml").write_text(SUB)
    (tmp_path / "outer.yaml").write_text(
        "servolink: 1\ninputs: [u]\noutputs: [y]\nblocks:\n  inner: {subsystem: scaler.yaml}\n"
        "links:\n  - u -> inner.u\n  - inner.y -> y\n")
    top = tmp_path / "top.yaml"
    top.write_text("servolink: 1\nrate: 0.1\nblocks:\n  c: {type: Constant}\n"
                   "  o: {subsystem: outer.yaml}\nlinks:\n  - c.y -> o.u\n")
    with pytest.raises(GraphError, match="instance 'o/inner'.*every instance of 'o'"):
        save(str(top), {"o/inner.k": 3.0})


def test_unknown_names_and_bad_values(graph):
    with pytest.raises(GraphError, match="no parameter 'top_gain.kk'.*top_gain.k"):
        save(graph, {"top_gain.kk": 1})
    with pytest.raises(GraphError, match="expected a number"):
        save(graph, {"top_gain.k": "big"})
    assert text(graph) == TOP


def test_crlf_strings_and_file_mode_are_kept(tmp_path):
    (tmp_path / "scaler.yaml").write_text(SUB)
    path = tmp_path / "crlf.yaml"
    original = ("servolink: 1\r\nrate: 0.1  # r\r\nparameters:\r\n  word: plain\r\nblocks:\r\n"
                "  c:\r\n    type: Constant\r\n    # before\r\n    params:\r\n"
                "      value: 1   # x\r\n  s: {subsystem: scaler.yaml}\r\n"
                "links:\r\n  - c.y -> s.u\r\n")
    path.write_bytes(original.encode())
    os.chmod(path, 0o640)
    save(str(path), {"c.value": [1.5, 2], "word": "two words: yes", "s.k": 2.5})
    got = path.read_bytes().decode()
    assert got == original.replace("value: 1   #", "value: [1.5, 2]   #").replace(
        "word: plain", 'word: "two words: yes"').replace(
        "{subsystem: scaler.yaml}", "{subsystem: scaler.yaml, params: {k: 2.5}}")
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o640
    model = compile_file(str(path))
    assert value(model, "word") == "two words: yes"


def test_block_style_params_get_a_new_line_in_their_indentation(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("servolink: 1\nrate: 0.1\nblocks:\n    c:\n        type: Constant\n"
                    "        params:\n            value: 2  # keep\n    # next block\n"
                    "    g:\n        type: Gain\nlinks:\n    - c.y -> g.u\n")
    save(str(path), {"c.value": 2, "g.k": 0.5})  # c.value unchanged
    assert path.read_text() == (
        "servolink: 1\nrate: 0.1\nblocks:\n    c:\n        type: Constant\n"
        "        params:\n            value: 2  # keep\n    # next block\n"
        "    g:\n        type: Gain\n        params:\n            k: 0.5\n"
        "links:\n    - c.y -> g.u\n")


def test_flow_text_of_values():
    assert flow([120, 255]) == "[120, 255]"
    assert flow(0.1) == "0.1" and flow(1e20) == "1.0e+20" and flow(2.5e-07) == "2.5e-07"
    assert flow(float("inf")) == ".inf" and flow(float("-inf")) == "-.inf"
    assert flow(True) == "true" and flow(None) == "null"
    assert flow("BGR2HSV") == "BGR2HSV" and flow("yes") == '"yes"' and flow("1.5") == '"1.5"'
    assert flow("+-") == '"+-"' and flow("$5") == '"$$5"'
    assert flow({"a": [1, 2]}) == "{a: [1, 2]}"
    with pytest.raises(GraphError, match="starts a workspace reference"):
        flow("a$b")


def test_params_files_round_trip(tmp_path):
    path = str(tmp_path / "set.yaml")
    values = {"detect_left.sat": [120, 255], "detect_left/threshold.val": [60.5, 255],
              "baseline_m": 0.051, "mode": "yes", "pid.P": -1e-05}
    write_params_file(path, values)
    assert load_params_file(path) == values
    (tmp_path / "bad.yaml").write_text("a: 1\n- b\n")
    with pytest.raises(GraphError, match=r"bad.yaml:2"):
        load_params_file(str(tmp_path / "bad.yaml"))
    (tmp_path / "list.yaml").write_text("- a\n")
    with pytest.raises(GraphError, match="mapping of full names"):
        load_params_file(str(tmp_path / "list.yaml"))
    (tmp_path / "empty.yaml").write_text("# nothing\n")
    assert load_params_file(str(tmp_path / "empty.yaml")) == {}


def test_the_thesis_model_saves_hsv_bounds_per_instance(tmp_path):
    import shutil
    repo = REPO
    shutil.copy(os.path.join(repo, "graphs", "red_object_localization.yaml"), tmp_path)
    shutil.copytree(os.path.join(repo, "graphs", "subsystems"), tmp_path / "subsystems")
    graph = str(tmp_path / "red_object_localization.yaml")
    before = text(graph)
    model = compile_file(graph)
    model.apply(model.plan_changes({"detect_right.sat": [120, 255], "baseline_m": 0.06}))
    result = save_tuned(model, graph)  # every tunable value of the tuned model
    assert sorted(result["changed"]) == ["baseline_m", "detect_right.sat"]
    after = text(graph)
    assert after == before.replace("baseline_m: 0.0509", "baseline_m: 0.06").replace(
        "  detect_right:\n    subsystem: subsystems/color_detection.yaml\n",
        "  detect_right:\n    subsystem: subsystems/color_detection.yaml\n"
        "    params:\n      sat: [120, 255]\n")
    saved = compile_file(graph)
    assert value(saved, "detect_right/threshold.sat") == [120, 255]
    assert value(saved, "detect_left/threshold.sat") == [100, 255]
    assert value(saved, "localize.baseline_m") == 0.06
