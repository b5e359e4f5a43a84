"""The thesis accuracy study as sweep files (sweeps/accuracy_*.yaml on
graphs/studies/one_ball.yaml) reproduces benchmarks/accuracy_study.py's figures in
benchmarks/README.md within noise: at 320x240, the mean depth error at every depth of
Fig. 4.6, the mean y and z errors of Figs. 4.10 and 4.14, and the mean disparity at
b = 5.09 cm of Fig. 4.15. Slow (about 400 runs of the thesis chain): CI runs it with -m
slow."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from servolink.runtime.app import sweep as sw
from tests.paths import REPO

pytestmark = pytest.mark.slow
pytest.importorskip("pyarrow", reason="servolink sweep writes Parquet: pip install -e "
                                      "'.[sweep]'")

# benchmarks/README.md, accuracy_study, 320x240 (30 placements each): mean, std of err %
README_DEPTH = {0.15: (0.018, 0.017), 0.30: (0.036, 0.041), 0.45: (0.064, 0.070),
                0.75: (0.102, 0.063), 1.00: (0.143, 0.129), 1.50: (0.500, 0.413),
                2.33: (0.276, 0.244)}
README_Y = {-0.05: (0.091, 0.091), 0.01: (0.169, 0.180), 0.08: (0.082, 0.078)}
README_Z = {-0.046: (0.095, 0.078), 0.019: (0.138, 0.117), 0.08: (0.089, 0.069)}
README_DISPARITY = {0.15: 95.74, 0.30: 47.22, 0.45: 31.41, 0.75: 18.82, 1.00: 14.12,
                    1.50: 9.41, 2.33: 6.05}


def run_320(name: str, tmp_path) -> list[dict]:
    sweep = sw.load_sweep(os.path.join(REPO, "sweeps", f"accuracy_{name}.yaml"),
                          str(tmp_path / name))
    sweep.runs = [r for r in sweep.runs if dict(r.params)["resolution"] == [320, 240]]
    outcome = sw.run_sweep(sweep, sw.Executors(jobs=2))
    assert outcome.failed == 0, [r["error"] for r in outcome.rows if r["error"]][:3]
    return outcome.rows


def within_noise(values: list[float], readme: tuple[float, float]) -> None:
    """The mean of 30 placements against the README's mean of 30: within three standard
    errors of the difference (from both standard deviations)."""
    mean, std = float(np.mean(values)), float(np.std(values))
    se = math.sqrt(std ** 2 / len(values) + readme[1] ** 2 / 30)
    assert abs(mean - readme[0]) <= 3 * se + 0.005, (mean, std, readme)


def test_depth_sweep_reproduces_fig_4_6_and_the_disparities(tmp_path):
    rows = run_320("depth", tmp_path)
    assert len(rows) == 7 * 30 and all(r["found"] == 3 for r in rows)
    for x, readme in README_DEPTH.items():
        at = [r for r in rows if r["ball_x_m"] == x]
        within_noise([r["err_x_pct"] for r in at], readme)
        # each run's truth is the nominal position plus its jitter
        assert all(abs(r["true_x"] - (x + r["jitter_x_m"])) < 1e-12 for r in at)
        disparity = np.mean([r["disparity_px"] for r in at])
        assert disparity == pytest.approx(README_DISPARITY[x], rel=0.005)


def test_lateral_sweeps_reproduce_figs_4_10_and_4_14(tmp_path):
    for name, axis, table in (("horizontal", "y", README_Y), ("vertical", "z", README_Z)):
        rows = run_320(name, tmp_path)
        assert len(rows) == 3 * 30 and all(r["found"] == 3 for r in rows)
        for value, readme in table.items():
            within_noise([r[f"err_{axis}_pct"] for r in rows if r[f"ball_{axis}_m"] == value],
                         readme)
