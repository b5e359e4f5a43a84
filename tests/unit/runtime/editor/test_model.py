"""The graph editor's document (runtime/editor/model.py) and layout, without a browser:
edits replace only the text they change, the compiler's messages land on the block or
link they name, undo/redo walk the texts."""
from __future__ import annotations

import difflib
import shutil
from pathlib import Path

import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.editor.layout import layers
from servolink.runtime.editor.model import GraphDocument, connectable_kinds
from tests.paths import REPO

REPO = Path(REPO)
COUNTER_LINKS = ["detected.y -> to_slow.in", "to_slow.out -> last_index.u1",
                 "one.y -> last_index.u2", "one.y -> next.u2", "count.y -> next.u1",
                 "count.y -> show.u", "next.y -> past_limit.a", "next.y -> wrap.on_false",
                 "last_index.y -> past_limit.b", "past_limit.y -> wrap.ctrl",
                 "zero.y -> wrap.on_true", "wrap.y -> count.u", "count.y -> to_fast.in"]


def _apply(doc: GraphDocument, *ops: tuple) -> None:
    for name, fields in ops:
        doc.apply({"op": name, **fields})


def test_the_counter_built_by_edits_compiles_to_the_reference(tmp_path):
    """Block by block what graphs/counter_primitives.yaml writes; the two compiled models
    have the same blocks, types, parameter values and drivers."""
    doc = GraphDocument(str(tmp_path / "counter.yaml"))
    _apply(doc, ("set_rate", {"block": None, "value": 0.1}),
           ("set_workspace", {"name": "objects", "text": "4"}))
    for name, kind, params, rate in [
            ("detected", "Constant", {"value": "$objects"}, None),
            ("to_slow", "RateTransition", {}, 1.0), ("last_index", "Sum", {"signs": "+-"}, None),
            ("one", "Constant", {"value": 1}, None), ("zero", "Constant", {"value": 0}, None),
            ("count", "UnitDelay", {"initial": 0}, 1.0), ("next", "Sum", {"signs": "++"}, None),
            ("past_limit", "Relational", {"op": ">"}, None),
            ("wrap", "Switch", {"criterion": "nonzero"}, None),
            ("to_fast", "RateTransition", {"initial": 0}, 0.1),
            ("show", "Print", {"label": "counter"}, 1.0)]:
        _apply(doc, ("add_block", {"name": name, "type": kind}))
        for param, value in params.items():
            _apply(doc, ("set_param", {"block": name, "param": param, "value": value}))
        if rate:
            _apply(doc, ("set_rate", {"block": name, "value": rate}))
    for link in COUNTER_LINKS:
        source, destination = (end.strip() for end in link.split("->"))
        _apply(doc, ("add_link", {"source": source, "destination": destination}))
    assert doc.view()["messages"] == []
    doc.save()
    got, ref = compile_file(doc.path), compile_file(str(REPO / "graphs/counter_primitives.yaml"))
    assert [cb.path for cb in got.blocks] == [cb.path for cb in ref.blocks]
    for a, b in zip(got.blocks, ref.blocks):
        assert a.block.type_name == b.block.type_name and a.rate == b.rate
        for param in b.block.params:
            assert repr(getattr(a.block, param)) == repr(getattr(b.block, param)), param
        assert a.in_slots and [got.signals[s].name for s in a.in_slots] == \
            [ref.signals[s].name for s in b.in_slots] or not b.in_slots


def test_a_parameter_edit_changes_only_its_value(tmp_path):
    shutil.copytree(REPO / "graphs", tmp_path / "graphs")
    path = tmp_path / "graphs/red_object_localization.yaml"
    original = path.read_text()
    doc = GraphDocument(str(path))
    _apply(doc, ("set_param", {"block": "rig", "param": "noise_std", "value": 3}),
           ("set_workspace", {"name": "hfov_deg", "text": "55"}))
    changed = [line for line in difflib.ndiff(original.splitlines(), doc.text.splitlines())
               if line[:1] in "+-"]
    assert changed == ["-   hfov_deg: 60", "+   hfov_deg: 55",
                       "-       noise_std: 2", "+       noise_std: 3"]
    assert "-      noise_std: 2" in doc.diff()
    doc.undo()
    doc.undo()
    assert doc.text == original and not doc.dirty
    doc.redo()
    assert "noise_std: 3" in doc.text


def test_rename_and_delete_follow_the_links_and_the_layout(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("servolink: 1\n# a comment kept\nblocks:\n  a: {type: Constant}\n"
                    "  b: {type: Gain}   # the gain\n  c: {type: Gain}\nlinks:\n"
                    "  - a.y -> b.u, c.u\nlayout:\n  b: [10, 20]\n")
    doc = GraphDocument(str(path))
    _apply(doc, ("rename_block", {"name": "b", "new_name": "gain"}))
    assert "  gain: {type: Gain}   # the gain\n" in doc.text
    assert "  - a.y -> gain.u, c.u\n" in doc.text and "  gain: [10, 20]" in doc.text
    _apply(doc, ("delete_link", {"source": "a.y", "destination": "c.u"}))
    assert "  - a.y -> gain.u\n" in doc.text
    _apply(doc, ("delete_block", {"name": "gain"}))
    assert doc.text == ("servolink: 1\n# a comment kept\nblocks:\n  a: {type: Constant}\n"
                        "  c: {type: Gain}\nlinks:\nlayout:\n  {}\n")


def test_messages_land_on_the_block_or_the_link_they_name(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("servolink: 1\nrate: 0.1\nblocks:\n  a: {type: Constant}\n"
                    "  b: {type: Gain}\nlinks:\n  - a.y -> b.nope\n")
    doc = GraphDocument(str(path))
    [message] = doc.view()["messages"]
    assert message["link"] == [["a.y", "b.nope"]] and "g.yaml:7" in message["text"]
    _apply(doc, ("delete_link", {"source": "a.y", "destination": "b.nope"}),
           ("add_link", {"source": "a.y", "destination": "b.u"}),
           ("set_param", {"block": "b", "param": "k", "text": "$missing"}))
    [message] = doc.view()["messages"]
    assert message["block"] == "b" and "missing" in message["text"]


def test_layers_put_a_loop_left_to_right_and_images_stay_with_images():
    # a -> b -> c with the feedback c -> a: the feedback is set aside, three layers
    assert layers(["a", "b", "c"], [("a", "b"), ("b", "c"), ("c", "a")]) == \
        [["a"], ["b"], ["c"]]
    kinds = connectable_kinds()  # flatten's check_kinds: image only with image (or any)
    assert "scalar" not in kinds["image"] and "image" in kinds["image"]
    assert set(kinds["any"]) == set(kinds) and "image" not in kinds["vector"]


def test_a_file_that_is_not_yaml_is_shown_with_its_message_and_not_edited(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("servolink: 1\nblocks: {a: {type: Gain}\n")
    doc = GraphDocument(str(path))
    view = doc.view()
    assert view["blocks"] == [] and not view["compiles"]
    assert "broken.yaml" in view["messages"][0]["text"]
    with pytest.raises(GraphError, match="not valid YAML"):
        doc.apply({"op": "add_block", "name": "b", "type": "Gain"})
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    doc = GraphDocument(str(empty))  # an empty file starts as an empty graph
    doc.apply({"op": "add_block", "name": "b", "type": "Gain"})
    assert doc.text == "servolink: 1\nname: empty\nblocks:\n  b: {type: Gain}\nlinks:\n"
