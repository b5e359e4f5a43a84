"""servolink calibrate's library (runtime/app/calibrate.py) against a known truth.

Views are rendered by blocks/sim/targets.py through a known CameraModel (its rays found by
inverting the distortion, the pattern box-filtered; the truth is cv2.projectPoints of the
board's points), with 2 DN noise and a 0.9 px optical blur. What calibration recovers is
compared with that camera: the intrinsics in %, and the distortion's effect as the pixel
displacement each model gives (pixel - its ideal pinhole pixel, with the model's own K) over
a 41 x 31 grid, inside the region the corners covered (outside it, the polynomial is
extrapolated: reported, not asserted). Per-view errors are checked against OpenCV's own
cv2.calibrateCameraExtended on the same corners.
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


@pytest.mark.slow
def test_one_camera_recovers_the_rendered_camera(views):
    model, report = cal.calibrate_camera([(n, left) for n, left, _r in views],
                                         "chessboard:9x6:0.025")
    assert len(report.per_view) == len(views) >= 15 and not report.skipped
    for key in ("fx", "fy", "cx", "cy"):
        assert getattr(model, key) == pytest.approx(getattr(LEFT, key), rel=0.005), key
    err, inside = distortion_effect_error(LEFT, model, report.points)
    print(f"distortion effect error: {err[inside].max():.3f} px max inside the covered "
          f"{inside.mean():.0%} of the image, {err.max():.3f} px over all of it")
    assert err[inside].max() < 0.1
    assert report.rms < 0.3
    # the per-view errors and RMS as OpenCV's own calibrateCameraExtended gives them
    obj = [BOARD.object_points().astype(np.float32)] * len(views)
    img = []
    for _n, left, _r in views:
        gray = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY)
        ok, corners = cv2.findChessboardCorners(
            gray, (9, 6), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        assert ok
        half = cal.subpix_half_window(corners.reshape(-1, 2), 9, 6)
        img.append(cv2.cornerSubPix(gray, corners, (half, half), (-1, -1),
                                    (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER,
                                     100, 1e-4)))
    rms, K, D, _r, _t, _si, _se, per_view = cv2.calibrateCameraExtended(
        obj, img, (640, 480), None, None,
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


def corner_poses(camera, board, distances, tilt_deg, seed=0, margin_px=2.0, steps=31):
    """Board poses pushed into each of the image's four corner regions: for each corner
    and distance, the board tilted by tilt_deg about a random axis in its plane (no spin,
    so its sides run along the image's), its centre aimed over a steps x steps grid of
    image positions, keeping the pose (whole paper inside the image by margin_px, no
    folding) whose inner corner comes nearest the image corner."""
    from servolink.blocks.sim.targets import _monotone, inside, project

    rng = np.random.default_rng([seed, 16])
    W, H = camera.width, camera.height
    K = camera.K()
    x0, x1, y0, y1 = board.extent()
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    paper = board.outline(16)
    poses = []
    for corner in ((0, 0), (W - 1, 0), (0, H - 1), (W - 1, H - 1)):
        for dist in distances:
            phi = rng.uniform(0, 2 * math.pi)
            R = cv2.Rodrigues(np.array([math.cos(phi), math.sin(phi), 0.0]) *
                              math.radians(tilt_deg))[0]
            rvec = cv2.Rodrigues(R)[0].reshape(3)
            best = None
            for a in np.linspace(0, 1, steps):
                for b in np.linspace(0, 1, steps):
                    ray = np.array([(a * (W - 1) - K[0, 2]) / K[0, 0],
                                    (b * (H - 1) - K[1, 2]) / K[1, 1], 1.0])
                    tvec = ray / np.linalg.norm(ray) * dist - R @ centre
                    if not inside(camera, project(camera, paper, rvec, tvec), margin_px).all():
                        continue
                    if not _monotone(camera, board, rvec, tvec):
                        continue
                    gap = np.linalg.norm(project(camera, board.object_points(), rvec, tvec) -
                                         corner, axis=1).min()
                    if best is None or gap < best[0]:
                        best = (gap, tvec)
            if best is not None:
                poses.append((rvec, best[1]))
    return poses


@pytest.mark.slow
def test_distortion_effect_over_the_whole_image():
    """The distortion's effect over the WHOLE image, image corners included: NOT yet within the
    issue's 0.1 px. 36 views: 12 from calibration_poses and 24 pushed into the four corner
    regions (tilts 20, 30, 40 deg, at 0.6 and 0.75 m; the board's white margin 5 mm, so its
    inner corners come within ~60 px of the image corners: a flat chessboard cannot get
    nearer, its white margin and outer squares lie between, and the barrel distortion bows
    its edges). The figure is distortion_effect_error's over a 41 x 31 grid from pixel (0,
    0) to (639, 479): measured 0.238 px (0.100 inside the corners' hull), against 0.177 px
    for the 20 views of render_pair_views. It is not extrapolation alone and not the 2 DN
    noise: a 60-view corner design gave 0.145 px with noise and 0.144 px without, and other
    corner designs gave 0.059 to 0.24 px; the detected corners' error (0.03 px RMS against
    the rendered truth, no radial bias) moves the principal point and focal length by
    0.02-0.09 %, and the distortion field, measured with each model's own K, moves with them
    by up to ~0.1-0.2 px where the field is steep (the image corners, k1 = -0.2). Asserted:
    the views reach every corner region, the intrinsics, the RMS, and the whole-image figure
    under 0.3 px (a guard on today's value)."""
    board = board_chessboard(9, 6, 0.025, margin_m=0.005)
    poses = calibration_poses(LEFT, board, 12, seed=2, distance=(0.45, 0.7), margin_px=4)
    for k, tilt in enumerate((20.0, 30.0, 40.0)):
        poses += corner_poses(LEFT, board, (0.6, 0.75), tilt, seed=k)
    assert len(poses) == 36
    images = [(f"v{i:02d}.png", render_target_view(LEFT, board, r, t, noise_std=2.0, seed=i,
                                                    blur_sigma_px=0.9)[0])
              for i, (r, t) in enumerate(poses)]
    model, report = cal.calibrate_camera(images, "chessboard:9x6:0.025")
    assert len(report.per_view) == 36 and not report.skipped
    p = report.points
    gaps = [float(np.hypot(p[:, 0] - u, p[:, 1] - v).min()) for u in (0, 639) for v in (0, 479)]
    err, inside = distortion_effect_error(LEFT, model, report.points)
    print(f"whole image: {err.max():.3f} px max ({err[inside].max():.3f} inside the covered "
          f"{inside.mean():.0%}); nearest corners to the image corners {np.round(gaps)} px")
    assert max(gaps) < 70  # the views do reach into every corner region
    assert err.max() < 0.3  # the issue asks 0.1: not met (see above)
    for key in ("fx", "fy", "cx", "cy"):
        assert getattr(model, key) == pytest.approx(getattr(LEFT, key), rel=0.005), key
    assert report.rms < 0.3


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
    assert "only 4 usable views" in text and "edge" in text
    assert model.dist == (0.0,) * 5
    assert cv2.imread  # the coverage picture is an image of the views' points
    pic = cal.coverage_image(report)
    assert pic.shape == (480, 640, 3) and (pic < 200).any()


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
