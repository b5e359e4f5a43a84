"""The editor server's work without HTTP (runtime/editor/server.py): the views it sends,
refused edits as 400 replies with the compiler's wording, values JSON cannot hold."""
from __future__ import annotations

import asyncio
import math
import shutil
from pathlib import Path

import pytest

aiohttp = pytest.importorskip("aiohttp")  # the tune extra

from servolink.runtime.build.compiler import compile_file  # noqa: E402
from servolink.runtime.editor.server import Editor, _json_safe  # noqa: E402
from servolink.runtime.tuning.replies import ApiError  # noqa: E402
from servolink.runtime.tuning.security import Gate  # noqa: E402
from tests.paths import REPO  # noqa: E402

REPO = Path(REPO)


def _editor(tmp_path) -> Editor:
    shutil.copytree(REPO / "graphs", tmp_path / "graphs")
    return Editor(str(tmp_path / "graphs" / "counter_primitives.yaml"), Gate("127.0.0.1"))


def test_a_moved_block_keeps_its_place_and_the_file_still_compiles(tmp_path):
    editor = _editor(tmp_path)
    view = editor._view()
    assert set(view["auto_positions"]) == {b["name"] for b in view["blocks"]}
    view = editor._edit({"op": "move", "block": "wrap", "x": 400.4, "y": 90})
    assert view["positions"] == {"wrap": [400, 90]} and "wrap" not in view["auto_positions"]
    editor._save()
    text = Path(editor.document.path).read_text()
    assert text.endswith("layout:\n  wrap: [400, 90]\n")
    compile_file(editor.document.path)  # the compiler ignores layout:


def test_a_refused_edit_is_a_400_reply_saying_why(tmp_path):
    editor = _editor(tmp_path)

    async def call():
        return await editor._call(editor._edit, {"op": "add_block", "name": "wrap",
                                                 "type": "Gain"})

    with pytest.raises(ApiError) as info:
        asyncio.run(call())
    assert info.value.status == 400 and "already a block 'wrap'" in info.value.error
    with pytest.raises(ApiError) as info:
        asyncio.run(editor._call(editor._edit, {"op": "add_block", "name": "g",
                                                "type": "Gian"}))
    assert "unknown block type 'Gian'" in info.value.error and "Gain" in info.value.error


def test_a_subsystem_opens_read_only_with_its_ports(tmp_path):
    shutil.copytree(REPO / "graphs", tmp_path / "graphs")
    editor = Editor(str(tmp_path / "graphs" / "red_object_localization.yaml"),
                    Gate("127.0.0.1"))
    view = editor._view("detect_left")
    assert not view["editable"]
    io = {b["name"]: b["io"] for b in view["blocks"] if "io" in b}
    assert io["image"] == "input" and io["centroids"] == "output"
    assert ["image", "hsv.image"] in view["links"]


def test_values_json_cannot_hold_go_as_their_yaml_spelling():
    assert _json_safe({"max": math.inf, "v": [-math.inf, math.nan, 1.5]}) == \
        {"max": ".inf", "v": ["-.inf", ".nan", 1.5]}


def test_a_save_elsewhere_is_read_again_unless_edited_here(tmp_path):
    """The tuning view's Save writes the file the dashboard's editor has open."""
    editor = _editor(tmp_path)
    path = Path(editor.document.path)
    path.write_text(path.read_text().replace("objects: 4 ", "objects: 5 "))
    assert editor._view()["parameters"] == {"objects": 5}
    editor._edit({"op": "set_workspace", "name": "objects", "text": "6"})
    path.write_text(path.read_text().replace("objects: 5 ", "objects: 7 "))
    assert editor._view()["parameters"] == {"objects": 6}  # the edit here is kept
    with pytest.raises(Exception, match="changed on disk"):
        editor._save()
    with pytest.raises(ApiError, match="must be a string|takes"):
        asyncio.run(editor._call(editor._edit, {"op": "add_block", "name": 3, "type": "Gain"}))
    with pytest.raises(ApiError, match="unexpected keyword"):
        asyncio.run(editor._call(editor._edit, {"op": "move", "block": "wrap", "x": 1,
                                                "y": 2, "z": 3}))


def test_the_page_holds_the_secret_and_passes_the_token_on(tmp_path):
    """Opened as /edit?token=T on a server that requires one, the page sets the token's
    cookie for its own script and style (as the dashboard does), and is never cached."""
    from aiohttp.test_utils import make_mocked_request

    shutil.copytree(REPO / "graphs", tmp_path / "graphs")
    gate = Gate("127.0.0.1", token="t0ken")
    editor = Editor(str(tmp_path / "graphs" / "counter_primitives.yaml"), gate)
    reply = asyncio.run(editor.page(make_mocked_request("GET", "/edit?token=t0ken")))
    assert f'<meta name="servolink-secret" content="{gate.secret}">' in reply.text
    assert reply.headers["Cache-Control"] == "no-store"
    assert reply.cookies["servolink_token"].value == "t0ken"
