"""User errors: each one is reported as `file:line: block path: what; what is accepted`.

Every test writes its own graph files into tmp_path, runs `servolink check` (or `run`)
in-process and checks the exit status (2), the file, the exact line (counted by hand in
the YAML text below: the first line of each text is line 1), the offending name and,
where one applies, the suggestion. No output may hold a traceback.
"""
from __future__ import annotations

import random
import time
from pathlib import Path

import pytest
from servolink.runtime.app.cli import main

# A small valid graph several tests start from.
VALID = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: 2.0}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""


def write(tmp_path: Path, files: dict[str, str | bytes]) -> Path:
    """Write the files; return the path of the first one (the graph to check)."""
    first = None
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text, encoding="utf-8")
        first = first or path
    assert first is not None
    return first


def fails(capsys, argv: list[str]) -> str:
    """Run the CLI; it must exit 2 with one clear message on stderr. Returns stderr."""
    status = main(argv)
    out = capsys.readouterr()
    assert status == 2, (status, out.out, out.err)
    assert "Traceback" not in out.err and "Traceback" not in out.out
    assert out.err.startswith("error: "), out.err
    assert out.err.count("\n") == 1, out.err  # one line, no dump
    return out.err


def check_fails(tmp_path: Path, capsys, files: dict[str, str | bytes], *extra: str) -> str:
    graph = write(tmp_path, files)
    return fails(capsys, ["check", str(graph), *extra])


def at(tmp_path: Path, name: str, line: int) -> str:
    """The location prefix a message must start with (after 'error: ')."""
    return f"error: {tmp_path / name}:{line}: "


# -- YAML and the file format ----------------------------------------------------------

def test_yaml_syntax_error(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  show: type: Print
links:
  - src.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5))
    assert "YAML syntax error" in err and "mapping values are not allowed" in err
    assert "indentation" in err  # the hint


def test_yaml_unclosed_bracket(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step
  show: {type: Print}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert f"{tmp_path / 'g.yaml'}:" in err
    assert "YAML syntax error" in err


def test_yaml_tab_indentation(tmp_path, capsys):
    text = "servolink: 1\nblocks:\n\tsrc: {type: Step}\n"
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 3))
    assert "YAML syntax error" in err


def test_missing_format_version(tmp_path, capsys):
    text = """\
rate: 0.1
blocks:
  src: {type: Step}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 1))
    assert "missing 'servolink:'" in err
    assert "servolink: 1" in err  # what would be accepted


def test_wrong_format_version(tmp_path, capsys):
    text = """\
# a comment first, so the version is on line 2
servolink: 2
rate: 0.1
blocks:
  src: {type: Step}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 2))
    assert "format version 2" in err and "'servolink: 1'" in err


def test_format_version_true_is_not_1(tmp_path, capsys):
    text = "servolink: true\nblocks:\n  src: {type: Step}\n"
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 1))
    assert "format version True" in err


def test_not_a_mapping(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": "- servolink: 1\n- blocks\n"})
    assert err.startswith(at(tmp_path, "g.yaml", 1))
    assert "must be a mapping" in err


def test_empty_file(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": "# nothing here\n"})
    assert err.startswith(at(tmp_path, "g.yaml", 1))
    assert "mapping" in err


def test_missing_file(tmp_path, capsys):
    err = fails(capsys, ["check", str(tmp_path / "nosuch.yaml")])
    assert f"{tmp_path / 'nosuch.yaml'}: no such file" in err


def test_folder_instead_of_file(tmp_path, capsys):
    err = fails(capsys, ["check", str(tmp_path)])
    assert str(tmp_path) in err and "folder" in err


def test_unknown_top_level_key(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  show: {type: Print}
linkz:
  - src.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 6))
    assert "unknown key 'linkz'" in err
    assert "did you mean 'links'" in err


def test_unknown_block_key(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain:
    type: Gain
    parms: {k: 2}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "gain: ")
    assert "unknown key 'parms'" in err
    assert "did you mean 'params'" in err


def test_missing_blocks(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": "servolink: 1\nrate: 0.1\nlinks: []\n"})
    assert err.startswith(at(tmp_path, "g.yaml", 1))
    assert "'blocks'" in err


def test_block_without_type_or_subsystem(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {params: {k: 2}}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5) + "gain: ")
    assert "'type' or 'subsystem'" in err


def test_bad_block_name(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  2nd-gain: {type: Gain}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5))
    assert "'2nd-gain'" in err and "not a name" in err


def test_duplicate_key_in_mapping(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: 2.0}}
  show: {type: Print}
  gain: {type: Gain, params: {k: 3.0}}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7))
    assert "key 'gain' is given twice" in err and "first on line 5" in err


def test_duplicate_key_in_flow_mapping(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: 2.0, k: 3.0}}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5))
    assert "key 'k' is given twice" in err


# -- blocks, parameters, ports ---------------------------------------------------------

def test_unknown_block_type_suggests(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gian, params: {k: 2.0}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5) + "gain: ")
    assert "unknown block type 'Gian'" in err
    assert "did you mean 'Gain'" in err


def test_unknown_block_type_points_at_type_line(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain:
    params: {k: 2.0}
    type: Gian
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "gain: ")
    assert "'Gian'" in err and "'Gain'" in err


def test_type_is_not_a_string(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain:
    type: [Gain]
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 6))
    assert "'type'" in err and "block type name" in err


def test_unknown_parameter_suggests(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  limit:
    type: Saturation
    params:
      lower: -1
      uper: 1
  show: {type: Print}
links:
  - src.y -> limit.u
  - limit.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 9) + "limit: ")
    assert "unknown parameter 'uper'" in err
    assert "did you mean 'upper'" in err


def test_parameter_of_wrong_type(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain:
    type: Gain
    params:
      k: fast
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 8) + "gain: ")
    assert "parameter 'k'" in err and "'fast'" in err
    assert "accepted: a number or a list of numbers" in err


def test_parameter_out_of_range(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  count:
    type: Counter
    params: {mode: free_running,
             bits: 40}
  show: {type: Print}
links:
  - count.count -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "count: ")
    assert "parameter 'bits'" in err and "40 is out of range" in err
    assert "accepted: an integer in [1, 32]" in err


def test_parameter_bad_choice_suggests(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  a: {type: Step}
  b: {type: Step}
  cmp: {type: Relational, params: {op: "=<"}}
  show: {type: Print}
links:
  - a.y -> cmp.a
  - b.y -> cmp.b
  - cmp.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 6) + "cmp: ")
    assert "parameter 'op'" in err and "'=<'" in err
    assert "did you mean '<'" in err and "one of: !=, <, <=, ==, >, >=" in err


def test_cross_parameter_check(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  limit: {type: Saturation, params: {lower: 2, upper: 1}}
  show: {type: Print}
links:
  - src.y -> limit.u
  - limit.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5) + "limit: ")
    assert "parameter 'lower'" in err and "lower <= upper" in err


def test_unknown_output_port_suggests(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  show: {type: Print}
links:
  - src.yy -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7))
    assert "Step 'src' has no output 'yy'" in err
    assert "did you mean 'y'" in err


def test_unknown_input_port_suggests(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  a: {type: Step}
  b: {type: Step}
  err: {type: Sum, params: {signs: "+-"}}
  show: {type: Print}
links:
  - a.y -> err.u1
  - b.y -> err.u3
  - err.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 10))
    assert "Sum 'err' has no input 'u3'" in err
    assert "'u1' or 'u2'" in err or "'u2' or 'u1'" in err


def test_link_from_an_input(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  show: {type: Print}
links:
  - show.u -> src.y
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7))
    assert "'show.u' is an input of Print" in err


def test_input_driven_twice(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  a: {type: Step}
  b: {type: Sine}
  show: {type: Print}
links:
  - a.y -> show.u
  - b.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 9))
    assert "input 'show.u' is driven twice (first on line 8)" in err
    assert "Sum or a Switch" in err


def test_input_driven_twice_in_one_link(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  a: {type: Step}
  show: {type: Print}
links:
  - a.y -> show.u, show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7))
    assert "'show.u' is driven twice" in err


def test_input_not_driven(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: 2.0}}
  show: {type: Print}
links:
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5) + "gain: ")
    assert "input 'u' is not connected" in err
    assert "gain.u" in err


def test_link_to_missing_block_suggests(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  gain: {type: Gain}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gian.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 9))
    assert "block 'gian' that does not exist" in err
    assert "did you mean 'gain'" in err


def test_link_destination_missing_block(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  show: {type: Print}
links:
  - src.y -> shwo.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7))
    assert "'shwo'" in err and "did you mean 'show'" in err


@pytest.mark.parametrize("link, fragment", [
    ("src.y => show.u", "needs exactly one '->'"),
    ("src.y -> show.u -> show.u", "needs exactly one '->'"),
    ("src.y -> show.u.x", "'show.u.x'"),
    ("src.y -> ", "'' in link"),
    ("src/inner.y -> show.u", "nested block paths"),
    ("[src.y, show.u]", "a link must be a string"),
])
def test_bad_link_syntax(tmp_path, capsys, link, fragment):
    text = f"""\
servolink: 1
rate: 0.1
blocks:
  src: {{type: Step}}
  show: {{type: Print}}
links:
  - {link}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7))
    assert fragment in err
    assert "block.port" in err  # what would be accepted


def test_links_not_a_list(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
links: src.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5))
    assert "'links' must be a list" in err


def test_bare_port_name_in_top_level_graph(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  show: {type: Print}
links:
  - src.y -> show.u
  - sho -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 8))
    assert "'sho' is not one of this graph's inputs" in err


# -- rates -----------------------------------------------------------------------------

@pytest.mark.parametrize("rate, fragment", [
    ("fast", "'fast' is not a sample time"),
    ("-0.5", "must be positive"),
    ("0", "must be positive"),
    ("[0.1, 0.2]", "offset 0.2 s must satisfy"),
    ("[0.1, 0, 3]", "is not [period, offset]"),
    ("{period: 1}", "is not a number"),
    (".nan", "not a finite period"),
])
def test_bad_rate_value(tmp_path, capsys, rate, fragment):
    text = f"""\
servolink: 1
rate: 0.1
blocks:
  src: {{type: Step}}
  gain:
    type: Gain
    rate: {rate}
  show: {{type: Print}}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "gain: ")
    assert fragment in err
    assert "sample time is" in err or "accepted" in err or "constant" in err


def test_bad_top_level_rate(tmp_path, capsys):
    text = """\
servolink: 1
blocks:
  src: {type: Step}
  show: {type: Print}
links:
  - src.y -> show.u
rate: inherit
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7))
    assert "top-level rate must be a period" in err


def test_illegal_rate_transition(tmp_path, capsys):
    text = """\
servolink: 1
blocks:
  step: {type: Step, rate: 0.1}
  gain: {type: Gain, rate: 1.0}
  show: {type: Print}
links:
  - step.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "gain: ")
    assert "illegal rate transition" in err
    assert "'step.y' (0.1 s) drives 'gain.u' (1 s)" in err
    assert "RateTransition with rate: 1.0" in err and "auto_rate_transition" in err


def test_rate_transition_without_rate(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  rt: {type: RateTransition}
  show: {type: Print}
links:
  - src.y -> rt.in
  - rt.out -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5) + "rt: ")
    assert "RateTransition needs its output rate" in err


def test_no_rate_anywhere(tmp_path, capsys):
    text = """\
servolink: 1
blocks:
  src: {type: Step}
  show: {type: Print}
links:
  - src.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 3) + "src: ")
    assert "nothing gives it one" in err and "rate:" in err


# -- algebraic loops -------------------------------------------------------------------

def test_algebraic_loop_names_its_blocks(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  ref: {type: Step}
  sum: {type: Sum, params: {signs: "+-"}}
  gain: {type: Gain, params: {k: 0.5}}
  show: {type: Print}
links:
  - ref.y -> sum.u1
  - sum.y -> gain.u, show.u
  - gain.y -> sum.u2
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 11) + "sum: ")
    assert "algebraic loop: sum -> gain -> sum" in err
    assert "sum.y -> gain.u" in err and "gain.y -> sum.u2" in err
    assert "UnitDelay" in err


def test_a_unit_delay_breaks_the_loop(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  ref: {type: Step}
  sum: {type: Sum, params: {signs: "+-"}}
  gain: {type: Gain, params: {k: 0.5}}
  delay: {type: UnitDelay}
  show: {type: Print}
links:
  - ref.y -> sum.u1
  - sum.y -> gain.u, show.u
  - gain.y -> delay.u
  - delay.y -> sum.u2
"""
    graph = write(tmp_path, {"g.yaml": text})
    assert main(["check", str(graph)]) == 0
    capsys.readouterr()


# -- workspace parameters --------------------------------------------------------------

def test_unknown_workspace_name_suggests(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
parameters:
  gain_k: 2.0
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: $gian_k}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "gain: ")
    assert "'$gian_k' is not a workspace parameter" in err
    assert "did you mean 'gain_k'" in err


def test_unknown_workspace_name_in_arithmetic(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
parameters:
  gain_k: 2.0
blocks:
  src: {type: Step}
  gain:
    type: Gain
    params:
      k: "$gain_k * $scael"
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 10) + "gain: ")
    assert "'$scael' is not a workspace parameter" in err


@pytest.mark.parametrize("expr, fragment", [
    ("$k * __import__('os')", "uses something arithmetic does not allow"),
    ("$k +", "is not an arithmetic expression"),
    ("$k / 0", "division by zero"),
    ("$k ** 1000", "too large"),
    ("$k * 'a'", "does not allow"),
])
def test_bad_arithmetic(tmp_path, capsys, expr, fragment):
    text = f"""\
servolink: 1
rate: 0.1
parameters:
  k: 2.0
blocks:
  src: {{type: Step}}
  gain: {{type: Gain, params: {{k: "{expr}"}}}}
  show: {{type: Print}}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "gain: ")
    assert fragment in err


def test_workspace_parameter_refers_to_itself(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
parameters:
  a: "$b + 1"
  b: "$a * 2"
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: $a}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert f"{tmp_path / 'g.yaml'}:" in err
    assert "refers to itself" in err


def test_workspace_value_of_wrong_type(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
parameters:
  gain_k: many
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: $gain_k}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "gain: ")
    assert "parameter 'k'" in err and "'many'" in err and "accepted" in err


def test_bad_workspace_parameter_name(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
parameters:
  ok: 1
  not-ok: 2
blocks:
  src: {type: Step}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5))
    assert "'not-ok'" in err


# -- subsystems ------------------------------------------------------------------------

SUB = """\
servolink: 1
name: scaler
inputs: [u]
outputs: [y]
parameters:
  gain: 2.0
blocks:
  g: {type: Gain, params: {k: $gain}}
links:
  - u -> g.u
  - g.y -> y
"""


def test_subsystem_works(tmp_path, capsys):
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale: {subsystem: sub/scaler.yaml, params: {gain: 3}}
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
"""
    graph = write(tmp_path, {"top.yaml": top, "sub/scaler.yaml": SUB})
    assert main(["check", str(graph)]) == 0
    capsys.readouterr()


def test_missing_subsystem_file(tmp_path, capsys):
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale:
    subsystem: sub/scalr.yaml
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "sub/scaler.yaml": SUB})
    assert err.startswith(at(tmp_path, "top.yaml", 6) + "scale: ")
    assert "scalr.yaml' does not exist" in err
    assert "did you mean 'scaler.yaml'" in err


def test_subsystem_including_itself(tmp_path, capsys):
    text = """\
servolink: 1
name: loop
inputs: [u]
outputs: [y]
blocks:
  inner: {subsystem: loop.yaml}
links:
  - u -> inner.u
  - inner.y -> y
"""
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  l: {subsystem: loop.yaml}
  show: {type: Print}
links:
  - src.y -> l.u
  - l.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "loop.yaml": text})
    assert err.startswith(at(tmp_path, "loop.yaml", 6) + "l/inner: ")
    assert "subsystem includes itself" in err
    assert "loop.yaml -> " in err


def test_top_level_graph_including_itself(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  again: {subsystem: g.yaml}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 5) + "again: ")
    assert "subsystem includes itself" in err


def test_subsystem_including_itself_through_another_file(tmp_path, capsys):
    a = """\
servolink: 1
name: a
inputs: [u]
outputs: [y]
blocks:
  to_b: {subsystem: b.yaml}
links:
  - u -> to_b.u
  - to_b.y -> y
"""
    b = """\
servolink: 1
name: b
inputs: [u]
outputs: [y]
blocks:
  gain: {type: Gain}
  to_a:
    subsystem: a.yaml
links:
  - u -> gain.u
  - gain.y -> to_a.u
  - to_a.y -> y
"""
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  x: {subsystem: a.yaml}
  show: {type: Print}
links:
  - src.y -> x.u
  - x.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "a.yaml": a, "b.yaml": b})
    assert err.startswith(at(tmp_path, "b.yaml", 8) + "x/to_b/to_a: ")
    assert "subsystem includes itself" in err
    assert "a.yaml -> " in err and "b.yaml -> " in err


def test_error_inside_subsystem_points_into_its_file(tmp_path, capsys):
    sub = """\
servolink: 1
name: scaler
inputs: [u]
outputs: [y]
blocks:
  g: {type: Gian}
links:
  - u -> g.u
  - g.y -> y
"""
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale: {subsystem: scaler.yaml}
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "scaler.yaml": sub})
    assert err.startswith(at(tmp_path, "scaler.yaml", 6) + "scale/g: ")
    assert "did you mean 'Gain'" in err


def test_subsystem_unknown_port_suggests(tmp_path, capsys):
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale: {subsystem: scaler.yaml}
  show: {type: Print}
links:
  - src.y -> scale.uu
  - scale.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "scaler.yaml": SUB})
    assert err.startswith(at(tmp_path, "top.yaml", 8))
    assert "subsystem 'scale' has no input 'uu'" in err
    assert "did you mean 'u'" in err


def test_subsystem_input_not_connected(tmp_path, capsys):
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale: {subsystem: scaler.yaml}
  show: {type: Print}
links:
  - scale.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "scaler.yaml": SUB})
    assert err.startswith(at(tmp_path, "top.yaml", 5) + "scale: ")
    assert "input 'u' of subsystem 'scaler' is not connected" in err
    assert "scale.u" in err


def test_subsystem_output_not_driven_inside(tmp_path, capsys):
    sub = """\
servolink: 1
name: scaler
inputs: [u]
outputs: [y, z]
blocks:
  g: {type: Gain}
links:
  - u -> g.u
  - g.y -> y
"""
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale: {subsystem: scaler.yaml}
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.z -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "scaler.yaml": sub})
    assert f"{tmp_path / 'scaler.yaml'}:" in err and "scale: " in err
    assert "output 'z' of subsystem 'scaler' is not driven inside it" in err


def test_subsystem_bad_inner_port_name(tmp_path, capsys):
    sub = """\
servolink: 1
name: scaler
inputs: [u]
outputs: [y]
blocks:
  g: {type: Gain}
links:
  - uu -> g.u
  - g.y -> y
"""
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale: {subsystem: scaler.yaml}
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "scaler.yaml": sub})
    assert err.startswith(at(tmp_path, "scaler.yaml", 8) + "scale: ")
    assert "'uu' is not one of this graph's inputs" in err
    assert "did you mean 'u'" in err


def test_subsystem_port_list_duplicate(tmp_path, capsys):
    sub = """\
servolink: 1
name: scaler
inputs:
  - u
  - u
outputs: [y]
blocks:
  g: {type: Gain}
"""
    top = """\
servolink: 1
rate: 0.1
blocks:
  scale: {subsystem: scaler.yaml}
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "scaler.yaml": sub})
    assert err.startswith(at(tmp_path, "scaler.yaml", 5))
    assert "port 'u' is listed twice" in err


def test_subsystem_override_of_missing_workspace_parameter(tmp_path, capsys):
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale:
    subsystem: scaler.yaml
    params:
      gian: 3
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "scaler.yaml": SUB})
    assert err.startswith(at(tmp_path, "top.yaml", 8) + "scale: ")
    assert "subsystem 'scaler' has no parameter 'gian'" in err
    assert "did you mean 'gain'" in err


def test_subsystem_instance_with_a_rate(tmp_path, capsys):
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale:
    subsystem: scaler.yaml
    rate: 0.5
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "scaler.yaml": SUB})
    assert err.startswith(at(tmp_path, "top.yaml", 7) + "scale: ")
    assert "no rate of its own" in err


def test_subsystem_override_value_of_wrong_type(tmp_path, capsys):
    top = """\
servolink: 1
rate: 0.1
blocks:
  src: {type: Step}
  scale:
    subsystem: scaler.yaml
    params: {gain: "lots"}
  show: {type: Print}
links:
  - src.y -> scale.u
  - scale.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"top.yaml": top, "scaler.yaml": SUB})
    # the bad value is used inside the subsystem, on line 8 of scaler.yaml
    assert err.startswith(at(tmp_path, "scaler.yaml", 8) + "scale/g: ")
    assert "parameter 'k'" in err and "'lots'" in err


# -- --set and other command-line values -----------------------------------------------

def test_set_unknown_name_suggests(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": VALID}, "--set", "nosuch.k=1")
    assert "--set nosuch.k: no such parameter" in err
    # nothing is close to 'nosuch.k': the valid names are listed instead
    assert "a block parameter 'block.param' or a workspace parameter: gain.k, show.format" in err


def test_set_near_miss_suggests(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": VALID}, "--set", "gian.k=1")
    assert "--set gian.k: no such parameter" in err
    assert "did you mean 'gain.k'" in err


def test_set_value_of_wrong_type(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": VALID}, "--set", "gain.k=abc")
    assert err.startswith("error: --set gain.k: parameter 'k': ")
    assert "parameter 'k'" in err and "'abc'" in err
    assert "accepted: a number or a list of numbers" in err


def test_set_without_equals(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": VALID}, "--set", "gain.k")
    assert "--set 'gain.k' is not NAME=VALUE" in err
    assert "--set pid.P=2.5" in err


def test_set_empty_value(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": VALID}, "--set", "gain.k=")
    assert "--set gain.k: the value is empty" in err


def test_set_unreadable_value(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": VALID}, "--set", "gain.k=[1, 2")
    assert "--set gain.k: cannot read the value '[1, 2'" in err


def test_set_value_with_python_tag(tmp_path, capsys):
    marker = tmp_path / "pwned"
    err = check_fails(tmp_path, capsys, {"g.yaml": VALID}, "--set",
                      f"gain.k=!!python/object/apply:os.system ['touch {marker}']")
    assert "--set gain.k" in err
    assert not marker.exists()


def test_set_out_of_range(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
blocks:
  count: {type: Counter}
  show: {type: Print}
links:
  - count.count -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text}, "--set", "count.bits=0")
    assert "count.bits" in err and "out of range" in err and "[1, 32]" in err


def test_set_workspace_name_of_wrong_type(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
parameters:
  gain_k: 2.0
blocks:
  src: {type: Step}
  gain: {type: Gain, params: {k: $gain_k}}
  show: {type: Print}
links:
  - src.y -> gain.u
  - gain.y -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text}, "--set", "gain_k=[a, b]")
    # reported where the workspace value is used
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "gain: ")
    assert "parameter 'k'" in err and "['a', 'b'] is not a regular list of numbers" in err
    assert "accepted: a number or a list of numbers" in err


def test_run_with_bad_log_extension(tmp_path, capsys):
    graph = write(tmp_path, {"g.yaml": VALID})
    err = fails(capsys, ["run", str(graph), "--steps", "2", "--log", str(tmp_path / "o.txt")])
    assert "--log" in err and "o.txt" in err and "unknown file kind" in err
    assert ".npz" in err and ".csv" in err
    assert not (tmp_path / "o.txt").exists()


def test_run_with_negative_steps(tmp_path, capsys):
    graph = write(tmp_path, {"g.yaml": VALID})
    err = fails(capsys, ["run", str(graph), "--steps", "-3"])
    assert "--steps -3 is negative" in err


def test_run_signals_without_log(tmp_path, capsys):
    graph = write(tmp_path, {"g.yaml": VALID})
    err = fails(capsys, ["run", str(graph), "--signals", "gain.y"])
    assert "--signals needs --log" in err


def test_bad_command_line_exits_2(capsys):
    assert main(["check"]) == 2
    assert main(["frobnicate"]) == 2
    out = capsys.readouterr()
    assert "Traceback" not in out.err


# -- hostile files ---------------------------------------------------------------------

def test_python_tag_is_never_executed(tmp_path, capsys):
    marker = tmp_path / "pwned"
    text = f"""\
servolink: 1
rate: 0.1
blocks:
  src: {{type: Step}}
  gain: {{type: Gain, params: {{k: 1}}}}
  show: {{type: Print}}
links:
  - src.y -> gain.u
  - gain.y -> show.u
description: !!python/object/apply:os.system ["touch {marker}"]
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 10))
    assert "YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed" in err
    assert not marker.exists()


@pytest.mark.parametrize("tagged, tag", [
    ("!!python/name:os.system", "python/name:os.system"),
    ("!!python/object:collections.OrderedDict {}", "python/object:collections.OrderedDict"),
    ("!!python/tuple [1, 2]", "python/tuple"),
    ("!!binary aGVsbG8=", "binary"),
    ("!!set {a, b}", "set"),
    ("!!omap [a: 1]", "omap"),
    ("!custom 3", "!custom"),
])
def test_other_tags_are_refused(tmp_path, capsys, tagged, tag):
    text = f"""\
servolink: 1
rate: 0.1
blocks:
  src: {{type: Step}}
  gain:
    type: Gain
    params:
      k: {tagged}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 8))
    assert "YAML tag '" in err and tag in err and "not allowed" in err


@pytest.mark.parametrize("tagged", ["!!bool maybe", "!!int twelve", "!!float fast"])
def test_standard_tag_with_unreadable_value(tmp_path, capsys, tagged):
    text = f"""\
servolink: 1
rate: 0.1
blocks:
  src: {{type: Step}}
  gain:
    type: Gain
    params:
      k: {tagged}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 8))
    assert f"cannot read the value {tagged.split()[1]!r}" in err


def test_billion_laughs_fails_fast(tmp_path, capsys):
    lines = ["servolink: 1", "rate: 0.1", 'a0: &a0 ["lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 10):
        prev = f"*a{i - 1}"
        lines.append(f"a{i}: &a{i} [{', '.join([prev] * 10)}]")
    lines.append("blocks:")
    lines.append("  src: {type: Step, params: {final: *a9}}")
    start = time.perf_counter()
    err = check_fails(tmp_path, capsys, {"g.yaml": "\n".join(lines) + "\n"})
    assert time.perf_counter() - start < 2.0
    assert f"{tmp_path / 'g.yaml'}:" in err
    assert "alias bomb" in err


def test_merge_key_is_refused(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.1
base: &base {type: Gain}
blocks:
  gain:
    <<: *base
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 6))
    assert "merge keys" in err


def test_deep_nesting_flow(tmp_path, capsys):
    text = "servolink: 1\nrate: 0.1\nblocks: " + "[" * 10_000 + "]" * 10_000 + "\n"
    start = time.perf_counter()
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert time.perf_counter() - start < 2.0
    assert err.startswith(at(tmp_path, "g.yaml", 3))
    assert "nested more than 64 levels deep" in err


def test_deep_nesting_under_the_recursion_limit(tmp_path, capsys):
    # deep enough for our limit, shallow enough for PyYAML's recursive composer
    text = "servolink: 1\nrate: 0.1\nblocks:\n  x: " + "[" * 200 + "]" * 200 + "\n"
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 4))
    assert "nested more than 64 levels deep" in err


def test_deep_nesting_block_mappings(tmp_path, capsys):
    text = "servolink: 1\nrate: 0.1\nblocks:\n" + "".join(
        "  " * (i + 1) + f"k{i}:\n" for i in range(300)) + "  " * 301 + "leaf\n"
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 3 + 64))
    assert "nested more than 64 levels deep" in err


def test_random_binary_bytes(tmp_path, capsys):
    junk = random.Random(1234).randbytes(4096)
    err = check_fails(tmp_path, capsys, {"g.yaml": junk})
    assert f"{tmp_path / 'g.yaml'}:" in err
    assert "not UTF-8 text" in err


def test_nul_byte(tmp_path, capsys):
    text = b"servolink: 1\nrate: 0.1\nblocks:\n  src: {type: St\x00ep}\n"
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 4))
    assert "NUL bytes" in err


def test_control_characters(tmp_path, capsys):
    text = "servolink: 1\nrate: 0.1\nblocks:\n  src: {type: St\x07ep}\n"
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 4))
    assert "U+0007 is not allowed" in err and "control characters" in err


def test_control_character_in_set_value(tmp_path, capsys):
    err = check_fails(tmp_path, capsys, {"g.yaml": VALID}, "--set", "gain.k=\x1b[2J")
    assert "--set gain.k: cannot read the value" in err


def test_huge_file(tmp_path, capsys):
    path = tmp_path / "g.yaml"
    with open(path, "w") as handle:
        handle.write("servolink: 1\nrate: 0.1\nblocks:\n  src: {type: Step}\n")
        line = "# " + "x" * 1022 + "\n"
        for _ in range(5 * 1024):
            handle.write(line)
    start = time.perf_counter()
    err = fails(capsys, ["check", str(path)])
    assert time.perf_counter() - start < 2.0
    assert f"{path}: the file is" in err and "bytes" in err
    assert "at most" in err


def test_many_values_without_aliases(tmp_path, capsys):
    # just under the byte limit, but ten times more values than the value limit: PyYAML
    # must not be left to compose all of them (that took a minute and over a gigabyte)
    values = ",".join(["0"] * 520_000)
    text = ("servolink: 1\nrate: 0.1\nblocks:\n"
            f"  src: {{type: Step, params: {{final: [{values}]}}}}\n")
    assert len(text) < 1024 * 1024
    start = time.perf_counter()
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert time.perf_counter() - start < 20.0
    assert err.startswith(at(tmp_path, "g.yaml", 4))
    assert "more than 50000 values" in err


def test_long_arithmetic_expression(tmp_path, capsys):
    expr = "+".join(["$k"] * 500)
    text = f"""\
servolink: 1
rate: 0.1
parameters:
  k: 1
blocks:
  src: {{type: Step}}
  gain: {{type: Gain, params: {{k: "{expr}"}}}}
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert err.startswith(at(tmp_path, "g.yaml", 7) + "gain: ")
    assert "longer than 200 characters" in err


def test_valid_graph_passes(tmp_path, capsys):
    graph = write(tmp_path, {"g.yaml": VALID})
    assert main(["check", str(graph)]) == 0
    assert main(["check", str(graph), "--set", "gain.k=3"]) == 0
    capsys.readouterr()


def test_period_of_too_many_base_ticks(tmp_path, capsys):
    text = """\
servolink: 1
rate: 0.5
blocks:
  src: {type: Step}
  slow: {type: RateTransition, rate: 2147483648}
  show: {type: Print}
links:
  - src.y -> slow.in
  - slow.out -> show.u
"""
    err = check_fails(tmp_path, capsys, {"g.yaml": text})
    assert "4294967296 base ticks" in err
    assert err.startswith(at(tmp_path, "g.yaml", 5) + "slow: ")
