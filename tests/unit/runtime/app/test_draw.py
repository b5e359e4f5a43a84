"""`servolink draw`'s DOT text: every string escaped exactly once."""
import os
import re

from servolink.runtime.app.draw import to_dot
from servolink.runtime.build.compiler import compile_file
from tests.paths import GRAPHS

# A DOT double-quoted string: anything but a quote or backslash, or a backslash pair.
STRING = re.compile(r'"((?:[^"\\]|\\.)*)"')
NODE = re.compile(r'^\s*"((?:[^"\\]|\\.)*)" \[label="((?:[^"\\]|\\.)*)"(?:, style=dashed)?\];$')


def _label_lines(raw: str) -> list[str]:
    """A DOT label as graphviz shows it: backslash-n breaks the line, backslash-quote is a
    quote, backslash-backslash a backslash."""
    lines, text, i = [], "", 0
    while i < len(raw):
        if raw[i] == "\\":
            nxt = raw[i + 1]
            if nxt == "n":
                lines.append(text)
                text = ""
            else:
                assert nxt in '"\\', f"unexpected escape \\{nxt} in {raw!r}"
                text += nxt
            i += 2
        else:
            text += raw[i]
            i += 1
    return lines + [text]


def test_node_labels_break_lines_with_one_escape():
    model = compile_file(os.path.join(GRAPHS, "pid_first_order.yaml"))
    dot = to_dot(model)
    assert "\\\\" not in dot  # no doubled backslash anywhere (no name holds a backslash)
    nodes = dict(NODE.match(line).groups() for line in dot.splitlines()
                 if NODE.match(line))
    assert set(nodes) == {cb.path for cb in model.blocks}
    # pid_first_order.yaml: the Sum block "error" runs at the base rate 0.01 s
    assert nodes["error"] == "error\\nSum\\n0.01 s"
    assert _label_lines(nodes["error"]) == ["error", "Sum", "0.01 s"]
    assert _label_lines(nodes["show"]) == ["show", "Print", "0.5 s"]


def test_subsystem_blocks_are_labelled_by_their_own_name(tmp_path):
    model = compile_file(os.path.join(GRAPHS, "red_object_localization.yaml"),
                         {"video.file": str(tmp_path / "o.mp4")})
    dot = to_dot(model)
    nodes = dict(NODE.match(line).groups() for line in dot.splitlines()
                 if NODE.match(line))
    inner = [path for path in nodes if path.startswith("detect_left/")]
    assert inner
    for path in inner:
        name, type_name, rate = _label_lines(nodes[path])
        assert name == path.rsplit("/", 1)[1]
        assert type_name == model.by_path[path].block.type_name
    assert 'subgraph "cluster_detect_left" { label="detect_left";' in dot


def test_quotes_in_the_graph_name_are_escaped_once(tmp_path):
    graph = tmp_path / "quoted.yaml"
    graph.write_text('servolink: 1\nname: \'say "hi"\'\nrate: 0.1\n'
                     'blocks:\n  c: {type: Constant, params: {value: 1}}\n'
                     '  g: {type: Gain, params: {k: 2}}\nlinks:\n  - c.y -> g.u\n')
    dot = to_dot(compile_file(str(graph)))
    first = dot.splitlines()[0]
    assert first == 'digraph "say \\"hi\\"" {'  # one backslash before each quote
    # every quoted string in the file is well formed: an even count of quotes per line
    # once the escaped ones are taken out, and each string decodes back to plain text
    for line in dot.splitlines():
        assert line.replace('\\"', "").count('"') % 2 == 0, line
    assert [_label_lines(s) for s in STRING.findall(first)] == [['say "hi"']]
    assert '"c" -> "g" [label="y -> u"];' in dot
