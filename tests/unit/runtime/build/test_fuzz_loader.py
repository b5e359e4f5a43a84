"""Property tests: mutated graph files never break the loader with anything but GraphError.

Start from a few valid graphs, mutate them the ways an editor, a merge or a hostile
sender would (lines deleted, duplicated or swapped, characters replaced, YAML fragments
with tags, anchors, aliases and deep brackets inserted, values swapped for other types,
raw bytes spliced in) and compile the result. It must either compile or raise the
documented user error, whose message is well-formed and names the file; a Python tag
must never run. The default run is quick; `-m slow` runs many more examples.
"""
from __future__ import annotations

import os
import re
import tempfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api.errors import GraphError

SIMPLE = """\
servolink: 1
name: simple
rate: 0.1
blocks:
  src: {type: Step, params: {step_time: 0.5, final: 2.0}}
  gain: {type: Gain, params: {k: 2.0}}
  limit: {type: Saturation, params: {lower: -1, upper: 1}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> limit.u
  - limit.y -> show.u
"""

WORKSPACE = """\
servolink: 1
name: pid_loop
description: a PID on a first-order plant
rate: 0.01
parameters:
  tau_s: 0.5
  plant_gain: 2.0
  limits: [-5, 5]
blocks:
  setpoint: {type: Step, params: {step_time: 0.5, initial: 0.0, final: 1.0}}
  error: {type: Sum, params: {signs: "+-"}}
  pid:
    type: DiscretePID
    params: {P: 1.2, I: 2.0, D: 0.05, N: 20, upper_limit: 5, lower_limit: -5,
             anti_windup: clamping}
  plant:
    type: DiscreteTransferFunction
    params:
      num: ["$plant_gain * (1 - 2.718281828459045 ** (-0.01 / $tau_s))"]
      den: [1, "-(2.718281828459045 ** (-0.01 / $tau_s))"]
  show: {type: Print, rate: 0.5, params: {format: ".4f"}}
  show_rt: {type: RateTransition, rate: 0.5}
links:
  - setpoint.y -> error.u1
  - plant.y -> error.u2, show_rt.in
  - error.y -> pid.e
  - pid.u -> plant.u
  - show_rt.out -> show.u
"""

MULTIRATE = """\
servolink: 1
name: multirate
rate: 0.1
auto_rate_transition: false
blocks:
  clock: {type: Clock}
  wave: {type: Sine, rate: [0.1, 0], params: {amplitude: 2, frequency: 3.0}}
  count: {type: Counter, rate: 1.0, params: {limit: 5}}
  slow: {type: RateTransition, rate: 1.0}
  fast: {type: RateTransition, rate: 0.1}
  cmp: {type: Relational, params: {op: ">="}}
  pick: {type: Switch, params: {criterion: nonzero}}
  delay: {type: UnitDelay, params: {initial: 0}}
  zero: {type: Constant, params: {value: 0}}
  show: {type: Print}
links:
  - wave.y -> slow.in, cmp.a
  - slow.out -> count.limit
  - count.count -> fast.in
  - fast.out -> cmp.b
  - cmp.y -> pick.ctrl
  - clock.y -> pick.on_true
  - delay.y -> pick.on_false
  - pick.y -> delay.u, show.u
  - zero.y -> count.reset
"""

SUB_TOP = """\
servolink: 1
name: with_subsystem
rate: 0.1
parameters:
  k: 3
blocks:
  src: {type: Step}
  scale:
    subsystem: scaler.yaml
    params: {gain: $k}
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
"""

SUB = """\
servolink: 1
name: scaler
inputs: [u]
outputs: [y]
parameters:
  gain: 2.0
  offset: 0.5
blocks:
  g: {type: Gain, params: {k: $gain}}
  c: {type: Constant, params: {value: "$offset * 2"}}
  s: {type: Sum}
links:
  - u -> g.u
  - g.y -> s.u1
  - c.y -> s.u2
  - s.y -> y
"""

# (file to compile, {file name: text}); the mutated file is picked among them
SEEDS = [
    ("g.yaml", {"g.yaml": SIMPLE}),
    ("g.yaml", {"g.yaml": WORKSPACE}),
    ("g.yaml", {"g.yaml": MULTIRATE}),
    ("top.yaml", {"top.yaml": SUB_TOP, "scaler.yaml": SUB}),
]

PWNED = "pwned"  # the file a Python tag would create in the work folder

FRAGMENTS = [
    "!!python/object/apply:os.system ['touch {dir}/pwned']",
    "x: !!python/object/apply:os.system ['touch {dir}/pwned']",
    "- !!python/object/new:os.system [touch {dir}/pwned]",
    "!!python/name:os.system",
    "!!python/tuple [1, 2]",
    "!!binary aGVsbG8=",
    "!!set {a, b}",
    "!!omap [a: 1]",
    "!local tag",
    "!<tag:example.com,2000:x> 1",
    "%YAML 1.1",
    "%TAG ! tag:example.com,2000:",
    "---",
    "...",
    "&a [*a]",
    "a: &a [1, 2]",
    "b: *a",
    "*undefined",
    "<<: *a",
    "<<: {type: Gain}",
    "? [complex, key]\n: value",
    "? {a: 1}\n: value",
    "[" * 80 + "]" * 80,
    "{" * 80 + "}" * 80,
    "[" * 3000,
    "- " * 100 + "x",
    "l0: &l0 [x, x, x, x, x, x, x, x, x, x]\nl1: &l1 [*l0, *l0, *l0, *l0, *l0, *l0, *l0, "
    "*l0, *l0, *l0]\nl2: &l2 [*l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1]\n"
    "l3: &l3 [*l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2]\n"
    "l4: &l4 [*l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3]\n"
    "l5: &l5 [*l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4]",
    "  extra: {type: Gain}",
    "  extra: {subsystem: g.yaml}",
    "  extra: {subsystem: top.yaml}",
    "  extra: {subsystem: ../../../../etc/passwd}",
    "  extra: {subsystem: /dev/zero}",
    "  extra: {subsystem: .}",
    "  - gain.y -> gain.u",
    "  - show.u -> src.y",
    "  - a -> b -> c",
    "  - src.y -> ",
    "  - 3",
    "  - {src.y: show.u}",
    "rate: 0",
    "rate: -1",
    "rate: [0.1, 0.1]",
    "rate: 1e400",
    "rate: .inf",
    "rate: constant",
    "auto_rate_transition: true",
    "servolink: 2",
    "servolink: 1",
    "parameters: {a: $a}",
    "parameters: {a: '$b * 2', b: '$a'}",
    "parameters: {big: '9 ** 9 ** 9'}",
    "inputs: [u]",
    "outputs: [y, y]",
    "\t\ttabbed: 1",
    "key: 'unterminated",
    'key: "bad escape \\q"',
    "key: |\n  literal\n   block",
    "@reserved",
    "`backtick",
    "0x1F: octal 0o17",
    "2001-12-14t21:59:43.10-05:00",
    "key: 1_000_000_000_000_000_000_000",
    "\ufeffbom",
    "\u202e\u0645\u0631\u062d\u0628\u0627",
    "\U0001f600: emoji",
    # issue 11 item 7: numbers too big for a float, references too deep for recursion
    "k: 0x" + "f" * 300,
    "rate: 1" + "0" * 400,
    "parameters: {big: " + "9" * 401 + ", sq: '$big ** 2'}",
    "parameters: {a: 3037000499, b: '$a * $a * $a'}",
    "parameters:\n" + "\n".join(f"  p{i}: $p{i + 1}" for i in range(300)) + "\n  p300: 1",
]

WORDS = ["Gain", "Gian", "Step", "Sum", "Print", "RateTransition", "UnitDelay", "Counter",
         "type", "params", "rate", "subsystem", "links", "blocks", "k", "u", "y", "u1",
         "inherit", "constant", "true", "null", "~", "$k", "$gain", "$nosuch", "$$k",
         "$k * 2", "$k ** 100", "1 / 0", "__import__('os')", "g.yaml", "scaler.yaml"]

# control characters and raw bytes are rarer (the splice below), so more files get past
# the reader
CHARS = (st.characters(codec="utf-8", exclude_categories=("Cc", "Cs"))
         | st.sampled_from(list(":-[]{},&*!|>'\"%@`#?\n\t $"))
         | st.sampled_from(["\x07", "\x1b", "\x85", "\u2028", "\ufeff", "\ufffe"]))
TEXT = st.text(CHARS, max_size=40)

VALUES = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from([".nan", ".inf", "-.inf", "true", "false", "null", "~", "[]", "{}",
                     "''", '""', "[1, 2, 3]", "[[1, 2], [3]]", "{a: 1}", "[1, [2, [3]]]",
                     "-0", "1e-400", "0o17", "0x1F", "1_000", "2024-01-01", "12:30:00",
                     "=", "<<", "'$k'", '"$k + "', "'$$'", "*a", "&a 1", "!!str 5",
                     "!!int x", "!!float y", "!!bool maybe", "!!null x", "!!timestamp 3"]),
    st.sampled_from(WORDS),
    st.text(CHARS, max_size=12).map(repr),
)



# weighted: edits that keep the YAML readable reach the later stages more often
KINDS = ["delete", "duplicate", "swap", "char", "fragment", "fragment", "value", "value",
         "value", "value", "indent", "truncate", "text"]


@st.composite
def mutation(draw, lines: list[str]) -> list[str]:
    """One edit of the file's lines (the list is changed and returned)."""
    n = len(lines)
    kind = draw(st.sampled_from(KINDS))
    i = draw(st.integers(0, max(n - 1, 0)))
    if n == 0:
        kind = "fragment"
    if kind == "delete":
        del lines[i]
    elif kind == "duplicate":
        lines.insert(i, lines[i])
    elif kind == "swap":
        j = draw(st.integers(0, n - 1))
        lines[i], lines[j] = lines[j], lines[i]
    elif kind == "char":
        line = lines[i]
        p = draw(st.integers(0, len(line)))
        width = draw(st.integers(0, 2))
        lines[i] = line[:p] + draw(st.text(CHARS, min_size=0, max_size=3)) + line[p + width:]
    elif kind == "fragment":
        indent = draw(st.sampled_from(["", "  ", "    "]))
        fragment = draw(st.sampled_from(FRAGMENTS))
        lines[i:i] = [indent + part for part in fragment.split("\n")]
    elif kind == "value":
        match = list(re.finditer(r"(:\s+|\[|,\s*|-\s+)([^,\[\]{}\s][^,\]}]*)", lines[i]))
        if match:
            m = draw(st.sampled_from(match))
            value = draw(VALUES)
            lines[i] = lines[i][:m.start(2)] + value + lines[i][m.end(2):]
    elif kind == "indent":
        shift = draw(st.sampled_from([-2, -1, 1, 2, 4]))
        lines[i] = lines[i][-shift:] if shift < 0 else " " * shift + lines[i]
    elif kind == "truncate":
        del lines[i:]
    else:
        lines.insert(i, draw(TEXT))
    return lines


@st.composite
def mutated_graph(draw, max_edits: int = 3):
    """(graph file name, files, name of the mutated file, bytes spliced in or b'')."""
    main_file, files = draw(st.sampled_from(SEEDS))
    target = draw(st.sampled_from(sorted(files)))
    lines = files[target].split("\n")
    for _ in range(draw(st.integers(1, max_edits))):
        lines = draw(mutation(lines))
    splice = draw(st.binary(min_size=1, max_size=16)) if draw(st.integers(0, 9)) == 0 else b""
    return main_file, files, target, "\n".join(lines), splice


def _compile_mutated(example) -> None:
    main_file, files, target, text, splice = example
    with tempfile.TemporaryDirectory() as folder:
        for name, seed in files.items():
            data = text.replace("{dir}", folder) if name == target else seed
            raw = data.encode("utf-8", "surrogatepass")
            if splice and name == target:
                at = len(raw) // 2
                raw = raw[:at] + splice + raw[at:]
            with open(os.path.join(folder, name), "wb") as handle:
                handle.write(raw)
        path = os.path.join(folder, main_file)
        try:
            compile_file(path)
        except GraphError as exc:
            _check_message(exc)
        assert not os.path.exists(os.path.join(folder, PWNED)), "a YAML tag was executed"


def _check_message(exc: GraphError) -> None:
    message = str(exc)
    assert ": " in message, message
    assert "Traceback" not in message
    # every error in a graph file names the file (and nearly always the line): one of
    # ours, or one a mutated 'subsystem:' points at
    assert exc.file is not None, message
    assert os.path.isabs(exc.file), message
    if exc.line is not None:
        assert exc.line >= 1, message
        assert message.startswith(f"{exc.file}:{exc.line}: "), message
    else:
        assert message.startswith(f"{exc.file}: "), message


_SETTINGS = dict(deadline=None, derandomize=False,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                        HealthCheck.filter_too_much])


@settings(max_examples=200, **_SETTINGS)
@given(mutated_graph())
def test_mutated_graphs_raise_only_graph_error(example):
    _compile_mutated(example)


@settings(max_examples=60, **_SETTINGS)
@given(st.sampled_from(SEEDS), st.binary(max_size=512), st.integers(0, 2000))
def test_binary_junk_in_a_graph(seed, junk, where):
    main_file, files = seed
    text = files[main_file]
    where = min(where, len(text))
    mutated = text[:where] + junk.decode("latin-1") + text[where:]
    _compile_mutated((main_file, files, main_file, mutated, b""))
    # and the same bytes raw, not decoded
    _compile_mutated((main_file, files, main_file, text[:where], junk))


def test_seeds_are_valid():
    """The starting graphs compile, so mutations start from something meaningful."""
    for main_file, files in SEEDS:
        _compile_mutated((main_file, files, main_file, files[main_file], b""))
        with tempfile.TemporaryDirectory() as folder:
            for name, text in files.items():
                with open(os.path.join(folder, name), "w") as handle:
                    handle.write(text)
            compile_file(os.path.join(folder, main_file))


@pytest.mark.slow
@settings(max_examples=5000, **_SETTINGS)
@given(mutated_graph(max_edits=8))
def test_mutated_graphs_raise_only_graph_error_heavy(example):
    _compile_mutated(example)
