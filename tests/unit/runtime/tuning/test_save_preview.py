"""save_tuned(write=False): the diff the console shows before Save, nothing written."""
import os

from servolink.runtime.build.compiler import compile_file
from servolink.runtime.tuning.save import save_tuned

from .test_save import TOP, graph, text  # noqa: F401 - graph is the fixture

# the one line that changes, written out by hand: level 1.5 -> 3.0 with its comment kept
HUNK_LINES = ["-  level: 1.5        # inline on the changed line\n",
              "+  level: 3.0        # inline on the changed line\n"]


def test_preview_gives_the_diff_and_writes_nothing(graph):  # noqa: F811
    model = compile_file(graph)
    preview = save_tuned(model, graph, {"level": 3.0}, write=False)
    assert preview["changed"] == ["level"] and preview["backup"] is None
    lines = preview["diff"].splitlines(keepends=True)
    assert lines[0].startswith("--- ") and lines[1].startswith("+++ ")
    changed = [line for line in lines[2:] if line[:1] in "+-"]
    assert changed == HUNK_LINES
    assert text(graph) == TOP and not os.path.exists(graph + ".bak")
    # the same values saved for real give the file the diff describes
    assert save_tuned(model, graph, {"level": 3.0})["changed"] == ["level"]
    assert text(graph) == TOP.replace(HUNK_LINES[0][1:], HUNK_LINES[1][1:])
