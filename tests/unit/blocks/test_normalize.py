"""Normalize: pixels to normalized image coordinates (x, y) = K^-1 [u, v, 1] after
undistortion.

Expected values: without distortion by hand from K (840 px, principal point (320, 240),
the visual-servoing review's camera: vpCameraParameters(840, 840, W / 2, H / 2) at
640 x 480), x = (u - 320) / 840, y = (v - 240) / 840, and the review's desired view
(points (+-0.1, +-0.1) m at Z = 0.75 m: x = +-0.1 / 0.75 = +-2/15); with distortion
against cv2.undistortPoints called here (its own iteration, independent of the
camera model's) and, the other way, cv2.projectPoints of the rays giving the pixels
back."""
import math

import cv2
import numpy as np
import pytest

from servolink.runtime.api.camera_model import CameraModel, StereoModel
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate

REVIEW = dict(px=840.0, py=840.0, u0=320.0, v0=240.0, resolution=[640, 480])
K_REVIEW = np.array([[840.0, 0.0, 320.0], [0.0, 840.0, 240.0], [0.0, 0.0, 1.0]])


def normalize(block, uv):
    return simulate(block, [(np.asarray(uv, float),)])[0]


def test_the_review_camera_by_hand():
    block = make_block("Normalize", **REVIEW)
    uv = [[320.0, 240.0], [404.0, 156.0], [530.0, 345.0], [0.0, 0.0], [639.0, 479.0]]
    want = [[0.0, 0.0], [84 / 840, -84 / 840], [210 / 840, 105 / 840],
            [-320 / 840, -240 / 840], [319 / 840, 239 / 840]]
    np.testing.assert_allclose(normalize(block, uv), want, rtol=0, atol=1e-15)
    # the review's desired view: the target's corners 0.1 m off the axis at 0.75 m are
    # 840 * 0.1 / 0.75 = 112 px from the principal point, in ViSP's order
    corners = [[208.0, 128.0], [432.0, 128.0], [432.0, 352.0], [208.0, 352.0]]
    third = 2.0 / 15.0
    np.testing.assert_allclose(normalize(block, corners),
                               [[-third, -third], [third, -third], [third, third],
                                [-third, third]], rtol=0, atol=1e-15)


def test_no_camera_given_is_the_reviews():
    block = make_block("Normalize")
    block.start()
    assert np.array_equal(block._cam.K(), K_REVIEW) and block._cam.size == (640, 480)
    assert not block._cam.distorted


def test_py_u0_v0_default_and_the_ideal_camera_by_hand():
    block = make_block("Normalize", px=800.0, py=400.0, u0=300.0, v0=200.0)
    np.testing.assert_allclose(normalize(block, [[700.0, 300.0]]), [[0.5, 0.25]],
                               rtol=0, atol=1e-15)
    # py defaults to px, (u0, v0) to (W / 2, H / 2)
    square = make_block("Normalize", px=400.0, resolution=[320, 240])
    np.testing.assert_allclose(normalize(square, [[360.0, 20.0]]), [[0.5, -0.25]],
                               rtol=0, atol=1e-15)
    # hfov_deg: the ideal camera of BallCamera and Project, f = (W / 2) / tan(hfov / 2) at
    # 320 x 240, 60 deg: f = 160 / tan(30 deg) = 160 sqrt(3), (cx, cy) = (159.5, 119.5)
    f = 160.0 * math.sqrt(3.0)
    ideal = make_block("Normalize", resolution=[320, 240], hfov_deg=60.0)
    np.testing.assert_allclose(normalize(ideal, [[159.5 + f, 119.5 - f / 2]]), [[1.0, -0.5]],
                               rtol=0, atol=1e-12)


def distorted_camera(path):
    """A camera file written with cv2.FileStorage here (OpenCV's calibration keys)."""
    K = np.array([[612.0, 0.0, 318.5], [0.0, 609.0, 242.25], [0.0, 0.0, 1.0]])
    D = np.array([[-0.28, 0.09, 0.0012, -0.0007, -0.012]])
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", D)
    fs.release()
    return K, D.ravel()


def test_a_distorted_camera_against_opencv(tmp_path):
    K, D = distorted_camera(tmp_path / "cam.yaml")
    block = make_block("Normalize", camera_file=str(tmp_path / "cam.yaml"))
    uu, vv = np.meshgrid(np.linspace(0, 639, 9), np.linspace(0, 479, 7))
    uv = np.column_stack([uu.ravel(), vv.ravel()])
    xy = normalize(block, uv)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    points = uv.reshape(-1, 1, 2)
    # OpenCV 4.6 (Bookworm's) takes the criteria only in undistortPointsIter
    want = (cv2.undistortPointsIter(points, K, D, None, None, criteria)
            if hasattr(cv2, "undistortPointsIter")
            else cv2.undistortPoints(points, K, D, criteria=criteria)).reshape(-1, 2)
    np.testing.assert_allclose(xy, want, rtol=0, atol=1e-9)
    assert np.abs(xy - uv @ np.linalg.inv(K)[:2, :2].T - np.linalg.inv(K)[:2, 2]).max() > 0.01
    rays = np.column_stack([xy, np.ones(len(xy))])
    back, _ = cv2.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    np.testing.assert_allclose(back.reshape(-1, 2), uv, rtol=0, atol=1e-7)


def test_visp_kud_is_opencvs_k1():
    # ViSP's kud (undistorted -> distorted, u = u0 + px x (1 + kud r^2)) is OpenCV's k1
    block = make_block("Normalize", kud=-0.2, **REVIEW)
    x, y = 0.3, -0.2
    scale = 1.0 - 0.2 * (x * x + y * y)
    pixel = [[320.0 + 840.0 * x * scale, 240.0 + 840.0 * y * scale]]
    np.testing.assert_allclose(normalize(block, pixel), [[x, y]], rtol=0, atol=1e-12)


def test_the_side_camera_of_a_stereo_file(tmp_path):
    left = CameraModel(640, 480, 600.0, 600.0, 320.0, 240.0, name="left")
    right = CameraModel(640, 480, 500.0, 500.0, 300.0, 200.0, name="right")
    StereoModel(left, right, np.eye(3), [-0.06, 0.0, 0.0]).write(tmp_path / "pair.yaml")
    block = make_block("Normalize", calibration=str(tmp_path / "pair.yaml"), side="right")
    np.testing.assert_allclose(normalize(block, [[400.0, 250.0]]), [[0.2, 0.1]], rtol=0,
                               atol=1e-15)


def test_nan_rows_stay_nan_and_the_others_are_normalized():
    block = make_block("Normalize", **REVIEW)
    xy = normalize(block, [[404.0, 156.0], [math.nan, math.nan], [320.0, math.nan]])
    np.testing.assert_allclose(xy[0], [0.1, -0.1], rtol=0, atol=1e-15)
    assert np.isnan(xy[1:]).all()
    assert np.isnan(normalize(block, [[math.nan, math.nan]])).all()
    assert normalize(block, np.zeros((0, 2))).shape == (0, 2)


def test_errors_name_the_parameter(tmp_path):
    distorted_camera(tmp_path / "cam.yaml")
    cases = [
        (dict(camera_file=str(tmp_path / "cam.yaml"), calibration="pair.yaml"),
         "calibration", "one of camera_file"),
        (dict(camera_file=str(tmp_path / "cam.yaml"), hfov_deg=60.0), "hfov_deg",
         "hfov_deg (with resolution)"),
        (dict(camera_file=str(tmp_path / "cam.yaml"), px=800.0), "px",
         "camera_file alone"),
        (dict(camera_file=str(tmp_path / "cam.yaml"), resolution=[320, 240]), "resolution",
         "camera_file alone"),
        (dict(calibration="pair.yaml", kdu=0.1), "kdu", "calibration alone"),
        (dict(hfov_deg=60.0, u0=160.0), "u0", "hfov_deg alone"),
        (dict(hfov_deg=60.0, py=800.0), "py", "hfov_deg alone"),
        (dict(hfov_deg=60.0, kud=0.1), "kud", "hfov_deg alone"),
        (dict(resolution=[320, 240], hfov_deg=5e-324), "hfov_deg", "(0, 180)"),
        (dict(px=0.0), "px", "a number in (0, 1e+06]"),
        (dict(u0=320.0, v0=240.0, kud=0.1, kdu=-0.1), "kdu", "not both"),
        (dict(camera_file=str(tmp_path / "none.yaml")), "camera_file", "FileStorage"),
    ]
    for params, param, hint in cases:
        with pytest.raises(GraphError) as exc:
            make_block("Normalize", **params)
        assert exc.value.param == param and hint in str(exc.value), (params, str(exc.value))
        assert "test_normalize" in str(exc.value)  # the block's path
    block = make_block("Normalize", **REVIEW)
    with pytest.raises(GraphError) as exc:
        normalize(block, np.zeros((4, 3)))
    assert "n x 2" in str(exc.value) and "(4, 3)" in str(exc.value)
