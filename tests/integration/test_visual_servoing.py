"""The visual-servoing graphs (seed paper 003): each converges from the review's start;
PBVS's camera moves on a straight line; the golf-ball ratio; and the lambda study's
shape. Expected values are the review's geometry (the desired pose cdMo = (0, 0, 0.75),
four points at (+-0.1, +-0.1, 0)) and the discrete loop's pole 1 - lambda Ts, not the
blocks' outputs."""
from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import sys

import numpy as np
import pytest

from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator
from tests.paths import REPO

GRAPHS = os.path.join(REPO, "graphs")


def run(name, sets=None, log=()):
    model = compile_file(os.path.join(GRAPHS, name), {"settle.quiet": True, **(sets or {})}
                         if "golf" not in name else (sets or {}))
    sim = Simulator(model, log=list(log))
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        ticks = sim.run(steps=sim.steps_for(model.stop_time))
    return model, ticks, sim.recorded(), printed.getvalue()


def pose_error(cMo):
    """Translation (m) and rotation (deg) between cMo and the desired (0, 0, 0.75)."""
    cMo = np.asarray(cMo, float)
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(cMo[:3, :3]) - 1) / 2))))
    return float(np.linalg.norm(cMo[:3, 3] - [0.0, 0.0, 0.75])), angle


@pytest.mark.parametrize("features", [1, pytest.param(0, marks=pytest.mark.slow)])
def test_ibvs_reaches_the_desired_pose_from_the_reviews_start(features):
    model, ticks, rec, _ = run("ibvs_four_points.yaml", {"features": features},
                               log=["camera.cMo"])
    settle = model.by_path["settle"].block
    assert settle.since is not None and settle.diverged_at is None
    assert ticks < model.stop_time / 0.04  # the Stop ended it
    # lambda = 1: |e| shrinks by 1 - 0.04 a period near the goal, so a thousandth takes
    # about ln(1000) / 1 = 6.9 s (the start is farther from linear: within 20 %)
    assert settle.since == pytest.approx(math.log(1000.0), rel=0.2)
    dt, dr = pose_error(rec["camera.cMo"][1][-1])
    assert dt < 1e-3 and dr < 0.1


@pytest.mark.parametrize("features", [pytest.param(1, marks=pytest.mark.slow), 0])
def test_pbvs_reaches_the_desired_pose_and_the_camera_moves_on_a_straight_line(features):
    model, _, rec, _ = run("pbvs_four_points.yaml", {"features": features},
                           log=["camera.cMo", "camera.wMc"])
    assert model.by_path["settle"].block.since is not None
    dt, dr = pose_error(rec["camera.cMo"][1][-1])
    assert dt < 1e-3 and dr < 0.1
    if features == 0:  # the exact pose: only the discrete steps bend the path
        path = np.asarray(rec["camera.wMc"][1], float)[:, :3, 3]
        start, end = path[0], path[-1]
        direction = (end - start) / np.linalg.norm(end - start)
        off = path - start - np.outer((path - start) @ direction, direction)
        assert np.linalg.norm(off, axis=1).max() < 1e-3


@pytest.mark.slow
def test_object_in_camera_moves_the_object_origin_straight_in_the_image():
    # the review's second PBVS error: c t_o decays as exp(-lambda t), so the origin's
    # image x = tx / tz, y = ty / tz runs along a line through its start and its goal (0, 0)
    model, _, rec, _ = run("pbvs_four_points.yaml", {"features": 0,
                                                     "translation": "object_in_camera"},
                           log=["camera.cMo"])
    t = np.asarray(rec["camera.cMo"][1], float)[:, :3, 3]
    xy = t[:, :2] / t[:, 2:3]
    direction = xy[0] / np.linalg.norm(xy[0])
    off = xy - np.outer(xy @ direction, direction)
    assert np.abs(off).max() * 840 < 1.0  # under a pixel of the review's 840 px camera


def test_the_pan_tilt_head_centres_the_ball():
    model, ticks, rec, printed = run("pan_tilt_tracking.yaml", log=["ibvs.e_norm",
                                                                    "head.angles"])
    assert model.by_path["settle"].block.since is not None
    e = np.asarray(rec["ibvs.e_norm"][1], float)
    assert e[-1] < 0.01 * e[0]
    # the ball at (1.2, 0.35, 0.2) m in the rig frame: centred, the head points at it
    pan, tilt = np.degrees(rec["head.angles"][1][-1])
    assert pan == pytest.approx(math.degrees(math.atan2(0.35, 1.2)), abs=0.5)
    assert tilt == pytest.approx(math.degrees(math.atan2(0.2, math.hypot(1.2, 0.35))), abs=0.5)


def test_the_golf_balls_distance_from_its_apparent_radius():
    model, _, rec, printed = run("golf_ball_height.yaml", log=["distance.y"])
    z = np.asarray(rec["distance.y"][1][0], float)
    # the balls' centres are 1 - 0.02135 - height from the lens: left to right in the
    # image (x grows along the image's u: the camera's x is the world's x)
    truth = 1.0 - 0.02135 - np.array([0.0, 0.1, 0.2, 0.3])
    # the ratio takes the table's distance for the ball's and ignores the off-axis
    # widening of a sphere's image: about r / z_ref (2 %) long; within 3 %
    assert z == pytest.approx(truth, rel=0.03)
    assert np.all(np.diff(z) < 0)
    assert "[R px, z m] per ball" in printed


@pytest.mark.slow
def test_the_lambda_study_is_u_shaped_with_its_minimum_at_lambda_ts_1(tmp_path):
    sys.path.insert(0, os.path.join(REPO, "benchmarks"))
    try:
        import ibvs_lambda_study
    finally:
        sys.path.pop(0)
    assert ibvs_lambda_study.main(["--out", str(tmp_path)]) == 0
    with open(tmp_path / "lambda_study.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert (tmp_path / "lambda_study.png").stat().st_size > 10_000
    settled = [(float(r["lambda"]), float(r["settling_s"])) for r in rows
               if r["outcome"] == "settled"]
    times = [t for _, t in settled]
    best = min(range(len(times)), key=times.__getitem__)
    assert 0.8 <= settled[best][0] * 0.04 <= 1.2  # the deadbeat gain, lambda Ts = 1
    assert all(a > b for a, b in zip(times[:best], times[1:best + 1]))  # falls to it
    assert all(a < b for a, b in zip(times[best:], times[best + 1:]))   # rises after
    at_two = [r for r in rows if float(r["lambda_ts"]) >= 2.0]
    assert at_two and all(r["outcome"] != "settled" for r in at_two)
