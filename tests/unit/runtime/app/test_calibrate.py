"""servolink calibrate's library (runtime/app/calibrate.py) against a known truth.

Views are rendered by blocks/sim/targets.py through a known CameraModel (its rays found by
inverting the distortion, the pattern box-filtered; the truth is cv2.projectPoints of the
board's points), with 2 DN noise and a 0.9 px optical blur. What calibration recovers is
compared with that camera: the intrinsics in %, and the distortion's effect as the pixel
displacement each model gives (pixel - its ideal pinhole pixel, with the model's own K) over
a 41 x 31 grid over the whole image, image corners included (also printed: inside the
hull of the detected corners, where the polynomial is fitted rather than extrapolated).
Per-view errors are checked against OpenCV's own cv2.calibrateCameraExtended on the same
corners.
"""
import math

import cv2
import numpy as np
import pytest

from servolink.blocks.sim.targets import board_chessboard, calibration_poses, render_target_view
from servolink.runtime.api.camera_model import CameraModel
from servolink.runtime.api.errors import GraphError
from servolink.runtime.app import calibrate as cal

LEFT = CameraModel(640, 480, 600.0, 605.0, 322.5, 236.2, dist=(-0.2, 0.08, 0.0012, -0.0008, 0.0))
RIGHT = CameraModel(640, 480, 618.0, 620.0, 317.0, 241.0,
                    dist=(-0.18, 0.07, -0.0005, 0.001, 0.0))  # focal lengths 3 % apart
ROT_DEG = np.array([0.3, 1.0, 0.5])  # the right camera's rotation vector, deg (1.158 deg)
R_TRUE = cv2.Rodrigues(np.radians(ROT_DEG))[0]
T_TRUE = np.array([-0.06, 0.001, 0.0005])  # metres: a 60.01 mm baseline
BOARD = board_chessboard(9, 6, 0.025)


def render_pair_views(n=20, seed=2):
    """n (name, left image, right image): the board at calibration_poses for the left
    camera, seen by the right through X_r = R X_l + T."""
    poses = calibration_poses(LEFT, BOARD, n, seed=seed, distance=(0.45, 0.7), margin_px=4)
    out = []
    for i, (rvec, tvec) in enumerate(poses):
        left, _ = render_target_view(LEFT, BOARD, rvec, tvec, noise_std=2.0, seed=2 * i,
                                     blur_sigma_px=0.9)
        rb = cv2.Rodrigues(rvec)[0]
        right, _ = render_target_view(RIGHT, BOARD, cv2.Rodrigues(R_TRUE @ rb)[0],
                                      R_TRUE @ tvec + T_TRUE, noise_std=2.0, seed=2 * i + 1,
                                      blur_sigma_px=0.9)
        out.append((f"view{i:02d}.png", left, right))
    return out


@pytest.fixture(scope="module")
def views():
    return render_pair_views()


def distortion_effect_error(true, got, points):
    """Per-pixel |displacement_true - displacement_got| over a grid, and whether each grid
    pixel lies inside the hull of the detected points."""
    W, H = true.width, true.height
    g = np.stack(np.meshgrid(np.linspace(0, W - 1, 41), np.linspace(0, H - 1, 31)),
                 -1).reshape(-1, 2)

    def displacement(cam):
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        n = cv2.undistortPoints(g.reshape(-1, 1, 2), cam.K(), cam.dist_coeffs(), None, None,
                                None, crit).reshape(-1, 2)
        return g - (n * [cam.fx, cam.fy] + [cam.cx, cam.cy])

    err = np.linalg.norm(displacement(true) - displacement(got), axis=1)
    hull = cv2.convexHull(points.astype(np.float32))
    inside = np.array([cv2.pointPolygonTest(hull, (float(u), float(v)), False) >= 0
                       for u, v in g])
    return err, inside


FINE_BOARD = board_chessboard(16, 12, 0.012, margin_m=0.003)  # 17 x 13 squares: fits A4
FINE_TARGET = "chessboard:16x12:0.012"


@pytest.mark.slow
@pytest.mark.parametrize("pose_seed", [1, 2, 3, 4])
def test_one_camera_recovers_the_rendered_camera(pose_seed):
    """25 views of a 16 x 12 corner board of 12 mm squares (192 corners a view, its outer
    corners 18-30 px from the paper's edge at 0.3-0.5 m), calibration_poses' nine
    edge and corner aims first, noise 2 DN, blur 0.9 px; `--distortion radial2` (k1, k2,
    p1, p2: the truth's own model class, k3 = 0). The distortion's effect within 0.1 px
    over ALL of the image (a 41 x 31 grid from pixel (0, 0) to (639, 479), the image
    corners included). Measured, whole image / inside the corners' hull, for pose seeds
    1-4: radial2 0.030/0.008, 0.046/0.027, 0.012/0.012, 0.059/0.039 px; the same views
    with plumb_bob (k3 free) 0.209/0.025, 0.059/0.026, 0.012/0.012, 0.086/0.035 px: inside
    the hull both fit, beyond the last corners k3 extrapolates badly in some view sets.
    With the 9 x 6 board of 25 mm squares (54 corners a view, further from the edges) 20
    views gave 0.239 px (plumb_bob) / 0.060 px (radial2), and a random-noise model of the
    detector's 0.03 px per corner shows the figure falls with the number of corners and
    their reach into the image corners, not with the views' count alone."""
    poses = calibration_poses(LEFT, FINE_BOARD, 25, seed=pose_seed, distance=(0.3, 0.5),
                              margin_px=2)
    images = [(f"v{i:02d}.png", render_target_view(LEFT, FINE_BOARD, r, t, noise_std=2.0,
                                                    seed=i, blur_sigma_px=0.9)[0])
              for i, (r, t) in enumerate(poses)]
    model, report = cal.calibrate_camera(images, FINE_TARGET, distortion="radial2")
    assert len(report.per_view) == len(images) >= 15 and not report.skipped
    for key in ("fx", "fy", "cx", "cy"):
        assert getattr(model, key) == pytest.approx(getattr(LEFT, key), rel=0.005), key
    assert model.dist[4] == 0.0
    err, inside = distortion_effect_error(LEFT, model, report.points)
    print(f"distortion effect error: {err.max():.3f} px over all of the image, "
          f"{err[inside].max():.3f} px inside the covered {inside.mean():.0%}")
    assert err.max() < 0.1
    assert report.rms < 0.3
    # the per-view errors and RMS as OpenCV's own calibrateCameraExtended gives them
    obj = [FINE_BOARD.object_points().astype(np.float32)] * len(images)
    img = []
    for _n, view in images:
        gray = cv2.cvtColor(view, cv2.COLOR_BGR2GRAY)
        ok, corners = cv2.findChessboardCorners(
            gray, (16, 12), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        assert ok
        half = cal.subpix_half_window(corners.reshape(-1, 2), 16, 12)
        img.append(cv2.cornerSubPix(gray, corners, (half, half), (-1, -1),
                                    (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER,
                                     100, 1e-4)))
    rms, K, D, _r, _t, _si, _se, per_view = cv2.calibrateCameraExtended(
        obj, img, (640, 480), None, None, flags=cv2.CALIB_FIX_K3,
        criteria=(cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 200, 1e-12))
    assert report.rms == pytest.approx(rms, rel=1e-6)
    np.testing.assert_allclose(model.K(), K, rtol=1e-9)
    np.testing.assert_allclose([e for _n, e in report.per_view], per_view.ravel(), rtol=1e-3)


@pytest.mark.slow
def test_stereo_recovers_baseline_and_rotation(views):
    stereo, report = cal.calibrate_stereo([(n, left) for n, left, _r in views],
                                          [(n, r) for n, _l, r in views],
                                          "chessboard:9x6:0.025")
    assert len(report.per_view) >= 10
    assert stereo.baseline == pytest.approx(np.linalg.norm(T_TRUE), rel=0.005)
    # the angle of R_got R_true^T: the rotation between the recovered and true relative pose
    diff = math.degrees(np.linalg.norm(cv2.Rodrigues(stereo.R @ R_TRUE.T)[0]))
    print(f"baseline {stereo.baseline * 1000:.3f} mm (true {np.linalg.norm(T_TRUE) * 1000:.3f}),"
          f" rotation error {diff:.4f} deg, RMS {report.rms:.3f} px")
    assert diff < 0.1
    assert report.rms < 0.3
    for key in ("fx", "fy", "cx", "cy"):
        assert getattr(stereo.right, key) == pytest.approx(getattr(RIGHT, key), rel=0.005)


def test_targets_parse_and_bad_ones_say_what_is_accepted():
    t = cal.parse_target("chessboard:9x6:0.025")
    assert (t.kind, t.cols, t.rows, t.square) == ("chessboard", 9, 6, 0.025)
    assert len(t.object_points()) == 54
    assert t.object_points()[9].tolist() == pytest.approx([0, 0.025, 0])
    a = cal.parse_target("circles:4x11:0.02:asymmetric")
    # OpenCV's calibration sample: ((2 j + i % 2) s, i s)
    assert a.object_points()[4].tolist() == pytest.approx([0.02, 0.02, 0.0])
    aruco = hasattr(cv2, "aruco")  # OpenCV 4.6's wheel (the Pi's) has none
    if aruco:
        c = cal.parse_target("charuco:5x7:0.04:0.03:DICT_5X5_100")
        assert len(c.object_points()) == 4 * 6
    for text, words in [("chessboard:9x6", "3 fields"), ("chessbored:9x6:0.02", "unknown"),
                        ("chessboard:9by6:0.02", "COLSxROWS"), ("chessboard:7x7:0.02",
                                                                "square chessboard"),
                        ("charuco:5x7:0.04:0.05:DICT_5X5_100", "smaller"),
                        ("charuco:5x7:0.04:0.03:DICT_5X5_10",
                         "dictionary" if aruco else "need cv2.aruco"),
                        ("circles:4x11:-1", "> 0")]:
        with pytest.raises(GraphError) as exc:
            cal.parse_target(text)
        assert words in str(exc.value) and "--target" in str(exc.value), text


def test_pairs_by_name_and_reports_the_unmatched(tmp_path):
    img = np.zeros((8, 8), np.uint8)
    for side, names in (("left", ["a1.png", "a2.png", "a3.png"]),
                        ("right", ["a1.png", "a3.png", "a4.png"])):
        (tmp_path / side).mkdir()
        for n in names:
            cv2.imwrite(str(tmp_path / side / n), img)
    pairs, skipped = cal.pair_images(str(tmp_path / "left"), str(tmp_path / "right"))
    assert [p[0] for p in pairs] == ["a1.png", "a3.png"]
    assert sorted(skipped) == [("a2.png", "no right image with the same name"),
                               ("a4.png", "no left image with the same name")]
    assert cal.pair_key("left_0003.png") == cal.pair_key("right_0003.jpg") == "_0003"


def test_nothing_found_is_an_error_naming_the_folder(tmp_path):
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"img{i}.png"), np.full((60, 80), 128, np.uint8))
    with pytest.raises(GraphError) as exc:
        cal.calibrate_camera(str(tmp_path), "chessboard:9x6:0.025")
    assert str(tmp_path) in str(exc.value) and "inner corners" in str(exc.value)


def test_a_few_views_calibrate_with_warnings():
    """Four views, not near the edges: calibrated, with the warnings a user must see."""
    cam = CameraModel(640, 480, 600.0, 600.0, 319.5, 239.5)
    poses = calibration_poses(cam, BOARD, 4, seed=5, cover_edges=False, distance=(0.6, 0.7),
                              margin_px=80)
    images = [(f"v{i}.png", render_target_view(cam, BOARD, r, t, noise_std=1.0, seed=i,
                                                blur_sigma_px=0.9)[0])
              for i, (r, t) in enumerate(poses)]
    images.append(("blank.png", np.full((480, 640, 3), 128, np.uint8)))
    model, report = cal.calibrate_camera(images, "chessboard:9x6:0.025", distortion="none")
    assert report.skipped == [("blank.png", "chessboard not found")]
    text = "\n".join(report.warnings)
    assert "only 4 usable views" in text and "edge" in text and "corners" in text
    assert model.dist == (0.0,) * 5
    assert cv2.imread  # the coverage picture is an image of the views' points
    pic = cal.coverage_image(report)
    assert pic.shape == (480, 640, 3) and (pic < 200).any()


def test_coverage_warnings_name_the_bare_edges_and_image_corners():
    """Points made here on a 640 x 480 image: one 5 % inside each image corner covers every
    edge (10 % bands) and corner (15 % boxes); without the bottom-right one, that corner is
    named and no edge (the bottom-left and top-right points still reach those edges); with
    points only in the middle third, all four edges and corners are named."""
    W, H = 640, 480
    corners = np.array([[32.0, 24.0], [607.0, 24.0], [32.0, 455.0], [607.0, 455.0]])
    assert cal._coverage_warnings(corners, (W, H), "") == []
    (only,) = cal._coverage_warnings(corners[:3], (W, H), "")
    assert "bottom-right corner:" in only and "top-" not in only and "edge" not in only
    middle = np.array([[220.0, 170.0], [420.0, 310.0]])
    edges, image_corners = cal._coverage_warnings(middle, (W, H), "")
    assert "left, right, top, bottom edges" in edges
    assert "top-left, top-right, bottom-left, bottom-right corners" in image_corners


def test_the_cli_does_not_import_cv2_until_calibrate_runs():
    """`servolink` starts without OpenCV: importing the CLI, building its parser and
    parsing a calibrate command leave cv2 out of sys.modules (checked in a fresh
    interpreter, where nothing else imported it)."""
    import subprocess
    import sys

    code = ("import sys\n"
            "import servolink.runtime.app.cli as cli\n"
            "assert 'cv2' not in sys.modules, 'import'\n"
            "p = cli.build_parser()\n"
            "p.parse_args(['calibrate', '--target', 'chessboard:9x6:0.025', '--left', 'd',\n"
            "              '-o', 'x.yaml'])\n"
            "assert 'cv2' not in sys.modules, 'parser'\n"
            "assert 'servolink.runtime.app.calibrate' not in sys.modules\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_the_cli_offers_the_distortion_models_calibrate_accepts():
    """The CLI's --distortion choices and --target help are calibrate's own declaration
    (calibrate_choices.py): every choice the parser takes is one distortion_flags knows,
    and one it does not know is refused by the parser naming the choices."""
    import argparse
    import contextlib
    import io

    from servolink.runtime.app import cli

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    calibrate = sub.choices["calibrate"]
    distortion = next(a for a in calibrate._actions if a.dest == "distortion")
    assert tuple(distortion.choices) == cal.DISTORTION_MODELS
    for model in distortion.choices:
        cal.distortion_flags(model)  # raises on a model calibrate does not know
    # argparse re-wraps the help: compared word by word
    assert " ".join(cal.TARGET_HINT.split()) in " ".join(calibrate.format_help().split())
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(SystemExit):
        parser.parse_args(["calibrate", "--target", "chessboard:9x6:0.025", "--left", "d",
                           "-o", "x.yaml", "--distortion", "fisheye"])
    assert all(m in err.getvalue() for m in cal.DISTORTION_MODELS)


def test_a_circles_grid_with_a_circle_out_of_place_is_refused():
    """grid_is_consistent on grids made here: the object points of a 7 x 6 and a 4 x 11
    asymmetric grid projected through LEFT at a 30 deg tilt pass; moving one point by one
    step onto its neighbour's place (what cv2.findCirclesGrid did on one tilted view) fails,
    at a row's end as inside."""
    for target in ("circles:7x6:0.03", "circles:4x11:0.02:asymmetric"):
        t = cal.parse_target(target)
        rvec = np.radians([30.0, 10.0, 5.0])
        px = cv2.projectPoints(t.object_points(), rvec, np.array([-0.05, -0.05, 0.6]),
                               LEFT.K(), LEFT.dist_coeffs())[0].reshape(-1, 2)
        assert cal.grid_is_consistent(px, t.cols, t.rows, t.asymmetric), target
        for k in (len(px) - 1, t.cols + 1):
            bad = px.copy()
            bad[k] = px[k - 1]  # the previous circle's place
            assert not cal.grid_is_consistent(bad, t.cols, t.rows, t.asymmetric), (target, k)
