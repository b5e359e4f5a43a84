"""benchmarks/accuracy_study.py: the thesis's Chapter 4 experiments in simulation."""
import csv
import importlib.util
import math
import os
import sys

import pytest
from tests.paths import REPO

STUDY_PATH = os.path.join(REPO, "benchmarks", "accuracy_study.py")


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("accuracy_study", STUDY_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("accuracy_study", module)
    spec.loader.exec_module(module)
    return module


def _header(path):
    with open(path, newline="") as fh:
        return next(csv.reader(fh))


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_smoke_one_placement_one_frame_writes_every_csv(study, tmp_path):
    result = study.run_study(str(tmp_path), placements=1, frames=1,
                             resolutions=("320x240",), jobs=1, plots=False,
                             experiments={"depth", "horizontal"})
    for name in study.FIGURES:
        assert _header(tmp_path / f"{name}.csv") == study.FIGURE_COLUMNS[name], name
    assert _header(tmp_path / "placements.csv") == study.PLACEMENT_COLUMNS
    assert _header(tmp_path / "targets.csv") == study.TARGET_COLUMNS
    depth = _rows(tmp_path / "fig4_6_depth.csv")
    assert [float(r["x_cm"]) for r in depth] == [x * 100 for x in study.DEPTHS_M]
    assert {r["y_cm"] for r in depth} == {"1"} and {r["z_cm"] for r in depth} == {"1.9"}
    assert all(r["found_pct"] == "100" for r in depth)
    assert len(_rows(tmp_path / "fig4_10_horizontal.csv")) == 3
    far = _rows(tmp_path / "fig4_16_baseline.csv")  # the depth sweep's 233 cm row
    assert [(r["baseline_cm"], r["x_cm"]) for r in far] == [("5.09", "233")]
    assert len(_rows(tmp_path / "placements.csv")) == 10
    # the study's per-frame pairing agrees with the graph's own LocalizationReport
    for p in result["placements"]:
        assert p.found == p.extra["report_found"] == 1
        for est, rep in zip(p.est_m, p.extra["report_est_m"]):
            assert est == pytest.approx(rep, abs=1e-12)
    targets = _rows(tmp_path / "targets.csv")
    assert [t["position"] for t in targets][:2] == ["X = 15 cm", "X = 30 cm"]
    assert len(targets) == len(study.DEPTHS_M) + 3  # no vertical sweep was run
    assert "overall" in study.format_summary(result)


def test_jitter_and_seeds_are_reproducible_and_bounded(study):
    c = study.Config("depth", "320x240", study.BASELINE_M, (0.45, 0.01, 0.019))
    a = study.make_placements(c, 20, 3, seed=1)
    b = study.make_placements(c, 20, 3, seed=1)
    assert [p.true_m for p in a] == [p.true_m for p in b]
    assert len({p.seed for p in a}) == 20
    for p in a:
        assert all(abs(t - n) <= study.JITTER_M for t, n in zip(p.true_m, c.position_m))


def test_targets_fail_on_a_large_error_or_a_missed_placement(study):
    row = {"resolution": "320x240", "x_cm": 233, "err_x_pct_mean": 0.5, "placements": 10,
           "placements_found": 10}
    figures = {"fig4_6_depth": [row], "fig4_10_horizontal": [], "fig4_14_vertical": []}
    assert [t["result"] for t in study.check_targets(figures)] == ["PASS"]
    figures["fig4_6_depth"] = [row | {"err_x_pct_mean": 1.2}]
    assert [t["result"] for t in study.check_targets(figures)] == ["FAIL"]
    figures["fig4_6_depth"] = [row | {"placements_found": 9}]
    assert [t["result"] for t in study.check_targets(figures)] == ["FAIL"]


def test_full_view_flags_the_clipped_near_ball_of_a_wide_baseline(study):
    assert study.in_full_view("320x240", 0.0509, (0.15, 0.01, 0.019))
    assert not study.in_full_view("320x240", 0.15, (0.15, 0.01, 0.019))
    assert not study.in_full_view("320x240", 0.0509, (0.15, 0.01, -0.046))


def test_without_matplotlib_the_csvs_are_written_and_a_note_given(study, tmp_path,
                                                                 monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib fails
    result = study.run_study(str(tmp_path), placements=1, frames=1,
                             resolutions=("320x240",), jobs=1, experiments={"vertical"})
    assert result["plots"] == [] and "pip install" in result["plot_note"]
    assert len(_rows(tmp_path / "fig4_14_vertical.csv")) == 3


@pytest.mark.slow
def test_thesis_targets_at_320x240(study, tmp_path):
    """The issue's targets: b = 5.09 cm, 60 deg, noise and clutter on, 10 placements of 3
    frames: mean depth error <= 1 % at every depth, y and z errors <= 2 %."""
    result = study.run_study(str(tmp_path), placements=10, frames=3,
                             resolutions=("320x240",), jobs=1, plots=False,
                             experiments={"depth", "horizontal", "vertical"})
    figures = result["figures"]
    depths = {r["x_cm"]: r for r in figures["fig4_6_depth"]}
    for x in (15, 30, 45, 75, 233):
        assert depths[x]["placements_found"] == 10
        assert depths[x]["err_x_pct_mean"] <= 1.0, (x, depths[x]["err_x_pct_mean"])
    for name, axis in (("fig4_10_horizontal", "y"), ("fig4_14_vertical", "z")):
        assert len(figures[name]) == 3
        for r in figures[name]:
            assert r["placements_found"] == 10
            assert r[f"err_{axis}_pct_mean"] <= 2.0, (name, r[f"{axis}_cm"])
    assert result["targets"] and all(t["result"] == "PASS" for t in result["targets"])
    assert all(math.isfinite(t["value_pct"]) for t in result["targets"])
