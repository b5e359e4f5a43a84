"""`servolink fit` end to end: the real command in a subprocess on a temporary graph, and
the file it wrote read back (yaml.safe_load, and compiled) and compared line by line
with the original.

Expected values: the paper's (seed paper 004) Eq. 1 and 2 coefficients, from which the
five map points per segment are generated here (X = -2.8282904 u + 676.89183, Y =
5.203e-4 X^2 - 0.5636046 X + 604.126309), so a least-squares fit must give them back;
and Table 1 (Z = -219 at xD - xI = 93, Z = -135 at 102), whose Eq. 8 solved by hand
gives F = 84 / (102/205 - 93/196) = 84 * 40180 / 927 = 3640.906 and T0 = -219 - 93/196 F
= -1946.573: the paper's T0 = -1946.6 and F = 3640.9 to its rounding."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest
import yaml

from servolink.runtime.build.compiler import compile_file

EXE = os.path.join(os.path.dirname(sys.executable), "servolink")
EQ1 = [-2.8282904, 676.89183]
EQ2 = [5.203e-4, -0.5636046, 604.126309]
PAPER_F = 84.0 * 40180.0 / 927.0
PAPER_T0 = -219.0 - 93.0 / 196.0 * PAPER_F

# Two segments whose coefficients come from workspace parameters, one $name per segment
# for X and one for all of Y; the height's t0 is a $name, f a literal, and a comment
# sits beside each value fit changes.
GRAPH = """
servolink: 1
rate: 0.1
# the rig, as measured on 2026-12-17
parameters:
  x_left_half: [-2.0, 600.0]   # segment 0's X(u)
  x_right_half: [-2.5, 650.0]  # segment 1's X(u)
  y_both: [[1.0e-4, -0.5, 600.0], [2.0e-4, -0.4, 610.0]]
  zero_adjust: -1900.0  # T0
blocks:
  col: {type: Constant, params: {value: 100.0}}
  row: {type: Constant, params: {value: 50.0}}
  to_robot:
    type: PiecewiseMap
    params:
      boxes: [[0, 175, 0, 287], [176, 351, 0, 287]]
      x_coefficients: [$x_left_half, $x_right_half]
      y_coefficients: $y_both
  height:
    type: LateralStereo
    params:
      t0: $zero_adjust
      f: 3000.0  # F, to be fitted
links:
  - col.y -> to_robot.u, height.x_left
  - row.y -> to_robot.v, height.x_right
"""


def eq1(u):
    return EQ1[0] * u + EQ1[1]


def eq2(x):
    return (EQ2[0] * x + EQ2[1]) * x + EQ2[2]


def points_csv() -> str:
    rows = ["segment,u,v,x,y,x_left,x_right,z"]
    for segment, columns in ((0, [12, 47, 90, 131, 170]), (1, [180, 222, 259, 305, 349])):
        for u in columns:
            x = eq1(u)
            rows.append(f"{segment},{u},{20 + u // 2},{x!r},{eq2(x)!r},,,")
    rows += ["# Table 1: objects A and B at one place", ",,,,,120,213,-219",
             ",,,,,120,222,-135"]
    return "\n".join(rows) + "\n"


def fit(*args, cwd):
    return subprocess.run([EXE, "fit", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


@pytest.fixture
def rig(tmp_path):
    (tmp_path / "rig.yaml").write_text(textwrap.dedent(GRAPH).lstrip("\n"))
    (tmp_path / "points.csv").write_text(points_csv())
    return tmp_path


def test_without_write_prints_the_fit_and_changes_nothing(rig):
    before = (rig / "rig.yaml").read_text()
    result = fit("rig.yaml", "points.csv", cwd=rig)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "segment 0: 5 points, X of degree 1 in u, Y of degree 2 in x" in out
    assert "residuals X: max" in out and "residuals Z: max" in out
    assert "would change in rig.yaml (write it with --write):" in out
    for name in ("x_left_half", "x_right_half", "y_both", "zero_adjust", "height.f"):
        assert f"  {name} = " in out
    assert (rig / "rig.yaml").read_text() == before
    assert not (rig / "rig.yaml.bak").exists()


def test_write_gives_back_the_papers_coefficients_in_place(rig):
    before = (rig / "rig.yaml").read_text().splitlines()
    result = fit("rig.yaml", "points.csv", "--write", cwd=rig)
    assert result.returncode == 0, result.stderr
    after = (rig / "rig.yaml").read_text().splitlines()
    # the lines it says it changed are the lines that changed, and nothing else moved
    assert "lines 5, 6, 7, 8, 22" in result.stdout
    changed = [i + 1 for i, (a, b) in enumerate(zip(before, after)) if a != b]
    assert len(before) == len(after) and changed == [5, 6, 7, 8, 22]
    assert after[4].endswith("   # segment 0's X(u)") and after[7].endswith("  # T0")
    assert after[21].endswith("  # F, to be fitted")
    assert (rig / "rig.yaml.bak").read_text().splitlines() == before
    written = yaml.safe_load((rig / "rig.yaml").read_text())
    ws = written["parameters"]
    for segment in ("x_left_half", "x_right_half"):
        assert ws[segment] == pytest.approx(EQ1, rel=1e-9)
    assert ws["y_both"][0] == pytest.approx(EQ2, rel=1e-8)
    assert ws["y_both"][1] == pytest.approx(EQ2, rel=1e-8)
    # Eq. 8 by hand: the paper's T0 and F to its rounding (one decimal)
    assert ws["zero_adjust"] == pytest.approx(PAPER_T0, abs=1e-6)
    assert round(ws["zero_adjust"], 1) == -1946.6
    f = written["blocks"]["height"]["params"]["f"]
    assert f == pytest.approx(PAPER_F, abs=1e-6) and round(f, 1) == 3640.9
    # the blocks still read their parameters through the references
    params = written["blocks"]["to_robot"]["params"]
    assert params["x_coefficients"] == ["$x_left_half", "$x_right_half"]
    assert params["y_coefficients"] == "$y_both"
    model = compile_file(str(rig / "rig.yaml"))
    height = model.by_path["height"].block
    assert height.t0 == ws["zero_adjust"] and height.f == f
    # a second fit of the same points finds nothing to change
    again = fit("rig.yaml", "points.csv", "--write", cwd=rig)
    assert again.returncode == 0 and "nothing to change" in again.stdout


@pytest.mark.slow
def test_literal_coefficients_are_written_in_the_block(rig):
    text = (rig / "rig.yaml").read_text().replace(
        "x_coefficients: [$x_left_half, $x_right_half]",
        "x_coefficients: [[-2.0, 600.0], [-2.5, 650.0]]  # by hand")
    (rig / "rig.yaml").write_text(text)
    only_maps = "".join(line for line in points_csv().splitlines(keepends=True)
                        if not line.startswith((",", "#")))
    (rig / "maps.csv").write_text(only_maps)
    result = fit("rig.yaml", "maps.csv", "--write", cwd=rig)
    assert result.returncode == 0, result.stderr
    written = (rig / "rig.yaml").read_text()
    assert "# by hand" in written and "zero_adjust: -1900.0  # T0" in written
    params = yaml.safe_load(written)["blocks"]["to_robot"]["params"]
    for segment in params["x_coefficients"]:
        assert segment == pytest.approx(EQ1, rel=1e-9)


@pytest.mark.parametrize("csv_text, words", [
    ("segment,u,v,x,y\n0,10,20,abc,4\n", "points.csv:2: column 4 (x): 'abc' is not a number"),
    ("segment,u,v,x,y\n0,10,20,3\n", "points.csv:2: column 5 (y) is empty"),
    ("segment,u,v,x,y\n# a comment\n7,1,2,3,4\n",
     "points.csv:3: column 1 (segment): segment 7, but to_robot has 2 segment(s)"),
    ("segment,u,v,height\n", "points.csv:1: column 4: 'height' is not a column fit reads"),
    ("x_left,x_right,z\n120,213,-219\n", "1 height point: t0 and f need two or more"),
    ("x_left,x_right,z\n120,10,-219\n120,213,-135\n",
     "points.csv:2: x_left = 120, x_right = 10: dx + d = -7 px gives no height"),
])
def test_mistakes_name_the_file_line_and_column(rig, csv_text, words, monkeypatch, capsys):
    # in this process, through the CLI's own entry (the subprocess tests above cover how
    # the command is installed and its exit status reaches the shell)
    from servolink.runtime.app.cli import main
    before = (rig / "rig.yaml").read_text()
    (rig / "points.csv").write_text(csv_text)
    monkeypatch.chdir(rig)
    assert main(["fit", "rig.yaml", "points.csv", "--write"]) == 2
    stderr = capsys.readouterr().err
    assert words in stderr and "Traceback" not in stderr
    assert (rig / "rig.yaml").read_text() == before


@pytest.mark.slow
def test_several_blocks_need_block(rig):
    text = (rig / "rig.yaml").read_text().replace(
        "  height:\n", "  height2: {type: LateralStereo}\n  height:\n")
    text += "  - col.y -> height2.x_left\n  - row.y -> height2.x_right\n"
    (rig / "rig.yaml").write_text(text)
    result = fit("rig.yaml", "points.csv", cwd=rig)
    assert result.returncode == 2
    assert "the graph has 2 LateralStereo blocks (height2, height)" in result.stderr
    assert "--block NAME" in result.stderr
    result = fit("rig.yaml", "points.csv", "--block", "height2", "--write", cwd=rig)
    assert result.returncode == 0, result.stderr
    written = yaml.safe_load((rig / "rig.yaml").read_text())
    assert written["blocks"]["height2"]["params"]["f"] == pytest.approx(PAPER_F, abs=1e-6)
    assert written["parameters"]["zero_adjust"] == -1900.0  # height's t0 was not fitted
