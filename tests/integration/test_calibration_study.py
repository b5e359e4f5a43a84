"""benchmarks/calibration_study.py: its PNG drawn with OpenCV alone (no matplotlib), its
rectified-images graph, the one-at-a-time experiment's rigs and the phase sweep's depths,
and (slow) the quick study against what benchmarks/README.md's calibration_study section
concludes."""
import importlib.util
import os
import sys

import cv2
import pytest
import numpy as np
from tests.paths import REPO

BENCH = os.path.join(REPO, "benchmarks")


def load():
    sys.path.insert(0, BENCH)
    spec = importlib.util.spec_from_file_location("calibration_study",
                                                  os.path.join(BENCH, "calibration_study.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_plot_cv2_draws_one_line_per_variant_where_the_log_axes_put_the_points(tmp_path):
    cs = load()
    rows = []
    for v, scale in zip(cs.VARIANTS, (1.0, 50.0, 1.2, 1.4, 1.1)):
        for x in (15.0, 30.0, 45.0, 75.0, 100.0, 150.0, 233.0):
            rows.append({"variant": v, "resolution": "320x240", "x_cm": x,
                         "err_x_pct_mean": scale * 0.001 * x, "err_x_pct_std": 0.0})
    path = cs.plot_cv2(str(tmp_path / "p.png"), rows, ("320x240",))
    img = cv2.imread(path)
    assert img is not None and img.shape == (480, 720, 3)
    for v in cs.VARIANTS:  # every variant's colour is on the image (lines and markers)
        colour = np.array(cs._CV_STYLE[v], np.uint8)
        assert (np.abs(img.astype(int) - colour).sum(axis=2) < 10).sum() > 200, v
    # a marker: the ideal point at 100 cm, 0.1 %, is drawn where _LogAxes puts it (by
    # hand: the axes span 10 .. 233 * 1.3 cm and the decades around the data)
    axes = cs._LogAxes(10.0, 233.0 * 1.3, 0.01, 100.0, 78, 700, 40, 420)
    u, v = axes(100.0, 0.1)
    assert u == round(78 + (2 - 1) / (np.log10(302.9) - 1) * 622)
    assert v == round(420 - (np.log10(0.1) + 2) / 4 * 380)
    patch = img[v - 2:v + 3, u - 2:u + 3].astype(int)
    assert (np.abs(patch - np.array(cs._CV_STYLE["ideal"])).sum(axis=2) < 60).any()


def test_the_rectified_graph_feeds_stereo_rectify_s_images_to_the_detectors(tmp_path):
    """calibrated_rectified's graph (rectified_graph, from the thesis graph) with the
    imperfect rig's TRUE stereo file: StereoRectify sits between the rig and both
    detectors, DisparityLocalization reads the same file with rectified_input, and one
    placement at 45 cm (2 frames) is located within 1 % of the rig's truth (the study
    measured 0.48 % at most over 30 placements; the rig's imperfections left uncorrected
    put it 16 % off at 45 cm: the uncalibrated column)."""
    from servolink.runtime.build.compiler import compile_file
    from servolink.runtime.run.scheduler import Simulator

    cs = load()
    acc = cs.acc
    truth = tmp_path / "truth.yaml"
    cs.imperfect_rig("320x240").stereo_model().write(str(truth))
    graph = cs.rectified_graph(str(tmp_path / "rectified.yaml"), str(truth))
    config = acc.Config("depth", "320x240", acc.BASELINE_M, (0.45, acc.HELD_Y_M, acc.HELD_Z_M))
    placement = acc.make_placements(config, 1, 2, seed=1, sets=cs.RIG_SETS, graph=graph)[0]
    model = compile_file(graph, acc.sets_for(placement, str(tmp_path)))
    entries = model.by_path
    assert type(entries["rectify"].block).__name__ == "StereoRectify"
    for side in ("left", "right"):  # each detector reads the rectified image, not the rig's
        assert tuple(entries[f"detect_{side}/hsv"].in_slots) == (model.slot_of[f"rectify.{side}"],)
        assert entries["rectify"].in_slots[side == "right"] == model.slot_of[f"rig.{side}"]
    localize = entries["localize"].block
    assert localize.rectified_input and os.path.samefile(localize.calibration, truth)
    sim = Simulator(model, log=["localize.xyz", "rig.truth"])
    sim.run(steps=placement.frames)
    rec = sim.recorded()
    found, est, _d = acc.estimate(rec["localize.xyz"][1], [[0.0]] * placement.frames,
                                  rec["rig.truth"][1])
    assert found == placement.frames
    true_x = placement.true_m[0]
    assert abs(est[0] - true_x) / true_x < 0.01, (est, placement.true_m)


@pytest.mark.slow
def test_the_quick_study_s_calibrated_path_is_the_true_file_s():
    """The study at --quick's size (5 placements x 2 frames a depth, 80 calibration views):
    what benchmarks/README.md's calibration_study section concludes. The calibration
    recovers the baseline within 0.05 % and the rotation within 0.05 deg; calibrated
    (centroids rectified) equals the true file within 0.01 % points of mean depth error
    at every depth (the full run: within 0.002); uncalibrated is more than 3 % off at
    15 cm and found nowhere from 75 cm; every calibrated variant finds the ball in every
    frame; rectifying the images costs: summed over the depths, calibrated_rectified's
    mean error is above calibrated's (full run: 0.85 against 0.28 % summed); and at every
    depth calibrated's mean error is under ideal_shipped's, the ideal rig detected as the
    thesis graph ships (the accuracy study's own figures; the study's unmixed centroids
    are 2.1-5.4 x under them in the full run)."""
    import tempfile

    cs = load()
    with tempfile.TemporaryDirectory(prefix="calibration-study-") as out:
        rows, cal_rows, _ = cs.run(out, placements=5, frames=2, views=80, jobs=1,
                                   plots=False)
    (cal,) = cal_rows
    assert abs(cal["baseline_err_pct"]) < 0.05 and cal["rotation_err_deg"] < 0.05
    by = {}
    for r in rows:
        by.setdefault(r["variant"], {})[r["x_cm"]] = r
    for x, r in by["calibrated"].items():
        assert abs(r["err_x_pct_mean"] - by["true_file"][x]["err_x_pct_mean"]) < 0.01, x
        for v in ("calibrated", "calibrated_rectified", "true_file"):
            assert by[v][x]["found_pct"] == 100.0, (v, x)
    assert by["uncalibrated"][15.0]["err_x_pct_mean"] > 3.0
    assert all(by["uncalibrated"][x]["found_pct"] == 0.0 for x in (75.0, 100.0, 150.0, 233.0))
    total = {v: sum(r["err_x_pct_mean"] for r in by[v].values()) for v in by}
    assert total["calibrated_rectified"] > total["calibrated"], total
    for x, shipped in by["ideal_shipped"].items():
        assert by["calibrated"][x]["err_x_pct_mean"] < shipped["err_x_pct_mean"], x


def test_the_isolation_rigs_change_one_thing_and_the_controls_keep_or_break_the_pixel_phase():
    """isolate()'s rigs: each of the imperfect rig's three settings alone, plus the two
    controls. Where the rig's straight-ahead direction (a point of the background at
    infinity, rig x forward) lands in the right image against the ideal rig's (the image
    centre), by hand at 320x240 with f = 160 / tan(30 deg) = 277.128 px: the study's 1 deg
    yaw moves it f tan(1 deg) = 4.837 px (not a whole pixel), the 5 px control exactly 5,
    the 2 px offset exactly 2 rows, the 0.5 px control half a row."""
    cs = load()
    rigs = cs.isolation_rigs("320x240")
    assert {k for rig in rigs.values() for k in rig} == set(cs.RIG_SETS)
    assert all(len(rig) == 1 for rig in rigs.values())
    f = 160 / np.tan(np.radians(30))

    def shift(rig):
        block = cs.imperfect_rig("320x240", rig)
        rot, _c, fs, cx, cy = block.camera("right")
        x, y, z = rot @ np.array([1.0, 0.0, 0.0])
        return fs * x / z, fs * y / z + cy - 119.5

    du, dv = shift({"rig.yaw_deg": 1.0})
    assert abs(abs(du) - f * np.tan(np.radians(1.0))) < 1e-9 and abs(abs(du) - 4.837) < 1e-3
    du, dv = shift(rigs["yaw_deg_5px"])
    assert abs(abs(du) - 5.0) < 1e-9 and abs(dv) < 1e-9
    assert shift(rigs["vertical_offset_px"]) == pytest.approx((0.0, 2.0), abs=1e-9)
    assert shift(rigs["vertical_offset_px_0.5"]) == pytest.approx((0.0, 0.5), abs=1e-9)


def test_phase_depths_put_the_silhouettes_the_given_disparity_apart():
    """phase_depths inverts the sphere disparity d = f b x / (x^2 - R^2): its depths are
    the positive roots of d x^2 - f b x - d R^2 = 0 (numpy.roots), with f = 160 /
    tan(30 deg), b = 5.09 cm, R = 2 cm; the --phase sweep steps the disparity by 0.1 px
    near 6 px (about 2.2 m) and 14 px (about 1 m)."""
    cs = load()
    fb = 160 / np.tan(np.radians(30)) * 0.0509
    for d, x in zip((6.0, 6.05, 14.0, 95.0), cs.phase_depths((6.0, 6.05, 14.0, 95.0))):
        root = max(np.roots([d, -fb, -d * 0.02 ** 2]).real)
        assert abs(x - root) < 1e-12, (d, x, root)
    assert cs.PHASE_DISPARITIES_PX[:3] == (6.0, 6.1, 6.2) and len(cs.PHASE_DISPARITIES_PX) == 20
    assert all(2.0 < x < 2.4 for x in cs.phase_depths(cs.PHASE_DISPARITIES_PX[:10]))
    assert all(0.94 < x < 1.01 for x in cs.phase_depths(cs.PHASE_DISPARITIES_PX[10:]))
