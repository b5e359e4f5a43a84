"""LocalizationReport when nothing (or not everything) is detected: the table is still
printed, and the CSV is still written, replacing an older run's file."""
import csv
import math
import os

import numpy as np
import pytest

from servolink.runtime.api.testing import make_block, simulate
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator
from tests.paths import GRAPHS

TRUTH = np.array([[1.0, 0.1, 0.0], [2.0, -0.2, 0.05]])
HEADER = ("object,found,frames,true_x_m,est_x_m,err_x_mm,err_x_pct,true_y_m,est_y_m,"
          "err_y_mm,err_y_pct,true_z_m,est_z_m,err_z_mm,err_z_pct,status")


def _read(path):
    with open(path) as handle:
        return list(csv.DictReader(handle))


def test_nothing_detected_prints_the_table_and_replaces_the_csv(capsys, tmp_path):
    out = tmp_path / "loc.csv"
    out.write_text("object,found\n1,99\n")  # an older run's result
    block = make_block("LocalizationReport", connected=("xyz", "truth"), csv=str(out))
    # three frames: no estimate at all, one NaN row, and an estimate 1 m off (outside the
    # gate of 0.25 x the range, i.e. 0.25 m for object 1 and 0.50 m for object 2)
    frames = [np.zeros((0, 3)), np.full((1, 3), np.nan), np.array([[3.0, 3.0, 3.0]])]
    simulate(block, [(f, TRUTH) for f in frames])
    block.stop()
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("object  true x / y / z (m)")
    assert len(printed) == 3  # header and one line per true object
    for n, line in enumerate(printed[1:], start=1):
        assert line.split()[0] == str(n) and "not detected" in line
        assert line.endswith("0/3")
    assert " 1.0000  0.1000  0.0000" in printed[1]
    assert " 2.0000 -0.2000  0.0500" in printed[2]
    text = out.read_text().splitlines()
    assert text[0] == HEADER
    rows = _read(out)
    assert [(r["object"], r["found"], r["frames"], r["status"]) for r in rows] == \
        [("1", "0", "3", "not detected"), ("2", "0", "3", "not detected")]
    assert float(rows[1]["true_x_m"]) == 2.0 and math.isnan(float(rows[1]["est_x_m"]))


def test_one_object_found_the_other_not(capsys, tmp_path):
    out = tmp_path / "loc.csv"
    block = make_block("LocalizationReport", connected=("xyz", "truth"), csv=str(out),
                       quiet=True)
    # object 2 is found 2 cm off in x in the second of two frames; object 1 never
    simulate(block, [(np.zeros((0, 3)), TRUTH), (np.array([[2.02, -0.2, 0.05]]), TRUTH)])
    block.stop()
    assert capsys.readouterr().out == ""  # quiet: nothing printed, the CSV still written
    rows = _read(out)
    assert [(r["found"], r["status"]) for r in rows] == [("0", "not detected"),
                                                           ("1", "detected")]
    assert float(rows[1]["err_x_mm"]) == pytest.approx(20.0)  # (2.02 - 2.00) m in mm
    lines = block.table().splitlines()
    assert "not detected" in lines[1] and lines[2].endswith("1/2")
    # the count column lines up between a detected and an undetected row
    assert lines[1].rindex(" ") == lines[2].rindex(" ")


def test_no_true_objects_still_writes_the_header(capsys, tmp_path):
    out = tmp_path / "loc.csv"
    out.write_text("stale\n")
    block = make_block("LocalizationReport", connected=("xyz", "truth"), csv=str(out))
    simulate(block, [(np.zeros((0, 3)), np.zeros((0, 3)))])
    block.stop()
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == 2 and "no object" in printed[1]
    assert out.read_text() == HEADER + "\n"


def test_the_graph_with_detection_disabled(capsys, tmp_path):
    # The user's command: a saturation band of [254, 255] lets no pixel of the left image
    # through, so no object is found in any of the 3 frames; the 5 balls are still listed.
    out = tmp_path / "o.csv"
    out.write_text("stale\n")
    sets = {"detect_left.sat": [254, 255], "report.csv": str(out),
            "video.file": str(tmp_path / "o.mp4"), "snapshot.folder": str(tmp_path)}
    Simulator(compile_file(os.path.join(GRAPHS, "red_object_localization.yaml"), sets)).run(
        steps=3)
    printed = [line for line in capsys.readouterr().out.splitlines()
               if "not detected" in line]
    assert len(printed) == 5 and all(line.endswith("0/3") for line in printed)
    rows = _read(out)
    assert [r["object"] for r in rows] == ["1", "2", "3", "4", "5"]
    assert {(r["found"], r["frames"], r["status"]) for r in rows} == {("0", "3",
                                                                        "not detected")}
