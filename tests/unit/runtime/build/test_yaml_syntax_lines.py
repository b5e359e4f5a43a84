"""A YAML syntax error is reported on the line of the mistake.

Each text below numbers its lines from 1 (the first line of the string is line 1); the
expected line, counted by hand, is the line holding the mistake: the unclosed bracket or
quote's line (or, for a bracket list running over several lines, the last line of the
list, where the closing bracket is missing), the wrongly indented line, the tab.
"""
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.app.cli import main
from servolink.runtime.build.yamldoc import load_text

CASES = [  # (name, text, line)
    # line 4 opens '{' and never closes it; PyYAML notices on line 5
    ("unclosed brace",
     "servolink: 1\nrate: 0.1\nblocks:\n  src: {type: Step\n  show: {type: Print}\n", 4),
    # line 2 opens '[' and the file ends
    ("unclosed bracket at the end", "links:\n  - [src.y, show.u\n", 2),
    # line 3's list item opens '[', line 4 is the next item
    ("unclosed bracket in a list",
     "links:\n  - a.y -> b.u\n  - [c.y, d.u\n  - e.y -> f.u\n", 3),
    # the '{' of line 2 runs on over line 3, which lacks the '}'; line 4 is a new key
    ("unclosed brace over two lines",
     "pid:\n  params: {P: 1.2, I: 2.0,\n           anti_windup: clamping\nnext: 1\n", 3),
    # the '[' of line 1 is not closed; a blank line and a comment come before line 4
    ("unclosed bracket, then a comment", "a: [1, 2   # two\n\n# next\nb: 3\n", 1),
    # inside a well-formed multi-line mapping, the stray ':' of line 2 is the mistake
    ("a stray colon inside braces", "a: {P: 1,\n    I: 2 : 3}\n", 2),
    # line 3 is indented one space more than its sibling on line 2
    ("bad indentation",
     "blocks:\n  src: {type: Step}\n   show: {type: Print}\nlinks: []\n", 3),
    # line 3's list item is indented less than line 2's
    ("bad list indentation", "l:\n  - a\n - b\nc: 1\n", 3),
    # line 5 has a value on the same line as a key of its own
    ("mapping value on a value",
     "servolink: 1\nrate: 0.1\nblocks:\n  src: {type: Step}\n  show: type: Print\n", 5),
    # line 3 is indented with a tab
    ("tab", "servolink: 1\nblocks:\n\tsrc: {type: Step}\n", 3),
    # line 4 is indented with a tab, after good lines
    ("tab after good lines", "a: 1\nb:\n  c: 1\n\td: 2\n", 4),
    # line 2 opens a quote that is never closed
    ("unclosed quote", 'servolink: 1\nname: "demo\nrate: 0.1\n', 2),
    # line 2 lacks the ':' after its key
    ("missing colon", "servolink: 1\nrate 0.1\nblocks: {}\n", 2),
]


@pytest.mark.parametrize("text, line", [pytest.param(t, n, id=name) for name, t, n in CASES])
def test_syntax_error_names_the_line_of_the_mistake(text, line):
    assert line <= text.count("\n")  # the expected line is in the text
    with pytest.raises(GraphError) as info:
        load_text(text, "g.yaml")
    assert info.value.line == line, str(info.value)
    assert str(info.value).startswith(f"g.yaml:{line}: YAML syntax error"), str(info.value)


def test_the_cli_prints_the_line_of_an_unclosed_bracket(tmp_path, capsys):
    graph = tmp_path / "g.yaml"
    graph.write_text(CASES[0][1])
    assert main(["check", str(graph)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {graph}:4: YAML syntax error"), err
    assert err.count("\n") == 1
