"""PoseFromPoints: the pose of a known target from its image points (cv2.solvePnP).

Expected values are worked out here, without the block's code path: points are rendered
by this file's own pinhole projection (theta-u to R by Rodrigues' formula written out,
p_c = R p_o + t, u = f X / Z + cx, v = f Y / Z + cy) at the review's camera (840 px,
640 x 480, principal point (320, 240)); the Jacobian of those pixels is taken by central
differences of that projection, and the least-squares pose by Gauss-Newton on it. The
detector's sub-pixel noise is 0.05 px, seeded."""
import math
import os

import cv2
import numpy as np
import pytest

from servolink.runtime.api.camera_model import CameraModel
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate

F, CX, CY = 840.0, 320.0, 240.0
DOTS = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])
CUBE = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.1, 0.1) for z in (0.0, 0.2)])
# the review's start pose cMo = (0.15, -0.1, 1, 10 deg, -10 deg, 50 deg), [t, theta-u]
START = np.array([0.15, -0.1, 1.0, *np.radians([10.0, -10.0, 50.0])])
NOISE_PX = 0.05


def rotation(tu):
    tu = np.asarray(tu, float)
    theta = math.sqrt(tu @ tu)
    if theta == 0.0:
        return np.eye(3)
    k = tu / theta
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * K + (1.0 - math.cos(theta)) * K @ K


def render(points, pose):
    """Pixels (n, 2) of target points at pose [t, theta-u]."""
    pc = points @ rotation(pose[3:]).T + pose[:3]
    return np.column_stack([F * pc[:, 0] / pc[:, 2] + CX, F * pc[:, 1] / pc[:, 2] + CY])


def matrix(pose):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation(pose[3:]), pose[:3]
    return T


def jacobian(points, pose, h=1e-7):
    """d(u0, v0, u1, v1, ...) / d[t, theta-u], central differences."""
    cols = []
    for j in range(6):
        step = np.zeros(6)
        step[j] = h
        cols.append((render(points, pose + step) - render(points, pose - step)).ravel() / (2 * h))
    return np.column_stack(cols)


def least_squares_pose(points, uv, pose):
    for _ in range(30):
        r = (uv - render(points, pose)).ravel()
        pose = pose + np.linalg.lstsq(jacobian(points, pose), r, rcond=None)[0]
    return pose


def noisy(uv, seed, sigma=NOISE_PX):
    return uv + np.random.default_rng(seed).normal(0.0, sigma, uv.shape)


def errors(T, pose):
    """(translation error m, rotation error deg) of the 4 x 4 T against pose."""
    R = rotation(pose[3:])
    c = (np.trace(T[:3, :3].T @ R) - 1.0) / 2.0
    return (float(np.linalg.norm(T[:3, 3] - pose[:3])),
            math.degrees(math.acos(min(1.0, max(-1.0, c)))))


def pose_block(**params):
    return make_block("PoseFromPoints", Ts=0.04, connected=["uv"], **params)


def run(block, *frames):
    return simulate(block, [(uv,) for uv in frames])


def orthogonal_perturbation(points, pose, norm_px):
    """A perturbation of the pixels orthogonal to every column of the Jacobian (the left
    null space, from numpy's SVD), of length norm_px: the least-squares pose of the
    perturbed pixels is still `pose` (its gradient J^T e is zero there), and its
    residual is exactly the perturbation."""
    J = jacobian(points, pose)
    null = np.linalg.svd(J)[0][:, 6:]
    e = null @ np.ones(null.shape[1])
    return (norm_px * e / np.linalg.norm(e)).reshape(-1, 2)


# -- accuracy -------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["iterative", "sqpnp", "epnp"])
@pytest.mark.parametrize("refine", ["none", "vvs"])
def test_a_cube_at_one_metre_is_recovered_within_1_mm_and_0_1_deg(method, refine):
    # eight corners of a 0.2 m cube at the review's start pose: the first-order standard
    # deviations at 0.05 px are 0.17 mm (tz) and 0.014 deg, so the bounds are > 5 sigma
    uv = noisy(render(CUBE, START), seed=3)
    T, rms, _cov, valid = run(pose_block(target_points=CUBE.tolist(), method=method,
                                         refine=refine), uv)[0]
    dt, dr = errors(T, START)
    assert valid and dt < 1e-3 and dr < 0.1
    assert rms < 4 * NOISE_PX


def test_the_review_dots_every_method_on_the_same_data():
    uv = noisy(render(DOTS, START), seed=11)
    best = least_squares_pose(DOTS, uv, START)
    best_rms = math.sqrt(((uv - render(DOTS, best)) ** 2).sum() / 4)
    sigma = np.sqrt(np.diag(NOISE_PX ** 2 * np.linalg.inv(
        jacobian(DOTS, START).T @ jacobian(DOTS, START))))
    for method in ("iterative", "sqpnp", "ippe", "epnp", "ap3p"):
        for refine in ("none", "lm", "vvs"):
            T, rms, _cov, valid = run(pose_block(method=method, refine=refine), uv)[0]
            assert valid, (method, refine)
            dt, dr = errors(T, START)
            assert dt < 1e-3, (method, refine)
            if refine != "none" or method == "iterative":
                # a least-squares pose: the one Gauss-Newton finds on this file's model
                assert np.allclose(T, matrix(best), atol=1e-8), (method, refine)
                assert rms == pytest.approx(best_rms, abs=1e-9)
            else:
                # closed forms: near it (their error is not minimal), within 5 sigma
                assert rms >= best_rms - 1e-12
                assert np.abs(T[:3, 3] - START[:3]).max() < 5 * sigma[:3].max()
                assert dr < 5 * math.degrees(sigma[3:].max()), (method, dr)


def test_the_review_dots_at_one_metre_err_as_the_covariance_predicts():
    # with four dots 0.2 m apart at 1 m, 0.05 px noise leaves 0.086 deg of tilt (first
    # order: NOISE^2 (J^T J)^-1 of this file's Jacobian): translation stays within 1 mm,
    # the rotation is as good as the points allow, not 0.1 deg every time
    J = jacobian(DOTS, START)
    predicted = NOISE_PX ** 2 * np.linalg.inv(J.T @ J)
    block = pose_block()
    estimates, reported = [], []
    for seed in range(300):
        T, _rms, cov, valid = run(block, noisy(render(DOTS, START), seed))[0]
        assert valid and errors(T, START)[0] < 1e-3
        tu = cv2.Rodrigues(T[:3, :3])[0].ravel()
        estimates.append(np.concatenate([T[:3, 3], tu]))
        reported.append(cov)
    spread = np.cov(np.array(estimates).T)
    # 300 samples: a variance to about 8 % (one sigma); the reported covariance's mean
    # is unbiased (sigma^2 from 2 residual degrees of freedom per frame)
    assert np.allclose(np.diag(spread) / np.diag(predicted), 1.0, atol=0.25)
    assert np.allclose(np.diag(np.mean(reported, axis=0)) / np.diag(predicted), 1.0,
                       atol=0.2)


# -- reprojection error and covariance --------------------------------------------------
def test_exact_points_give_the_pose_with_no_reprojection_error():
    T, rms, cov, valid = run(pose_block(), render(DOTS, START))[0]
    assert valid and np.allclose(T, matrix(START), atol=1e-10)
    assert rms < 1e-9 and np.abs(cov).max() < 1e-20


def test_reprojection_error_of_a_hand_checked_residual():
    # |e| = 1 px over four points, orthogonal to the Jacobian: the pose stays the true
    # one and rms_px = sqrt(|e|^2 / 4) = 0.5 px
    e = orthogonal_perturbation(DOTS, START, 1.0)
    T, rms, _cov, valid = run(pose_block(), render(DOTS, START) + e)[0]
    assert valid and np.allclose(T, matrix(START), atol=1e-7)
    assert rms == pytest.approx(0.5, abs=1e-6)


def test_covariance_is_the_residual_variance_times_the_inverse_normal_matrix():
    # residual e with |e| = s px: sigma^2 = s^2 / (2 * 4 - 6), covariance
    # sigma^2 (J^T J)^-1 with J this file's central differences; it grows as s^2
    J = jacobian(DOTS, START)
    inverse = np.linalg.inv(J.T @ J)
    covs = {}
    for s in (0.5, 1.0, 2.0):
        uv = render(DOTS, START) + orthogonal_perturbation(DOTS, START, s)
        _T, _rms, covs[s], valid = run(pose_block(), uv)[0]
        assert valid
        assert np.allclose(covs[s], s * s / 2.0 * inverse, rtol=1e-4,
                           atol=1e-6 * s * s * np.abs(inverse).max())
    # four times the variance for twice the residual (to 1e-5: the larger residual moves
    # the pose, and J with it, at second order)
    assert np.allclose(covs[2.0], 4.0 * covs[1.0], rtol=1e-4, atol=0.0)
    assert np.allclose(covs[1.0], 4.0 * covs[0.5], rtol=1e-4, atol=0.0)
    assert np.all(np.linalg.eigvalsh(covs[1.0]) > 0)


# -- points left out --------------------------------------------------------------------
SIX = np.vstack([DOTS, [[0.0, 0.0, 0.0], [0.0, 0.05, 0.0]]])


def test_nan_rows_and_false_flags_are_left_out():
    uv = render(SIX, START)
    lost = uv.copy()
    lost[2] = np.nan
    T, rms, _cov, valid = run(pose_block(target_points=SIX.tolist()), lost)[0]
    assert valid and np.allclose(T, matrix(START), atol=1e-9) and rms < 1e-9
    wrong = uv.copy()
    wrong[4] += [40.0, -25.0]  # a mismatched blob: only its flag keeps it out
    flags = np.array([1, 1, 1, 1, 0, 1], bool)
    flagged = make_block("PoseFromPoints", target_points=SIX.tolist())
    T, rms, _cov, valid = simulate(flagged, [(wrong, flags)])[0]
    assert valid and np.allclose(T, matrix(START), atol=1e-9) and rms < 1e-9
    T, rms, _cov, valid = simulate(flagged, [(wrong, np.ones(6, bool))])[0]
    assert valid and rms > 5.0


def test_too_few_points_hold_the_last_pose():
    first = render(DOTS, START)
    lost = first.copy()
    lost[1] = np.nan
    moved = START + [0.01, 0.0, -0.05, 0.0, 0.02, 0.0]
    block = pose_block()
    out = run(block, lost, first, lost, np.zeros((0, 2)), render(DOTS, moved))
    T0, rms0, cov0, valid0 = out[0]
    assert not valid0 and np.isnan(T0).all() and math.isnan(rms0) and np.isnan(cov0).all()
    assert out[1][3] and np.allclose(out[1][0], matrix(START), atol=1e-10)
    for T, rms, cov, valid in out[2:4]:  # three points, then none: held
        assert not valid and np.array_equal(T, out[1][0])
        assert math.isnan(rms) and np.isnan(cov).all()
    assert out[4][3] and np.allclose(out[4][0], matrix(moved), atol=1e-10)


def test_points_left_on_one_line_give_no_pose():
    line = np.array([[-0.1, 0.0, 0.0], [0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.1, 0.0, 0.0],
                     [0.0, 0.1, 0.0], [0.0, -0.1, 0.0]])
    uv = render(line, START)
    block = pose_block(target_points=line.tolist(), method="sqpnp")
    assert run(block, uv)[0][3]
    uv[4:] = np.nan
    assert not run(block, uv)[0][3]


# -- use_previous -----------------------------------------------------------------------
def test_use_previous_tracks_a_3d_target_through_occlusion():
    # iterative on points off one plane needs 6 to start (a DLT); from the last pose
    # LM needs 4: two of the cube's corners hidden in the second frame
    moved = START + [0.02, 0.01, 0.03, 0.01, -0.02, 0.03]
    partly = render(CUBE, moved)
    partly[[1, 6, 7, 3]] = np.nan
    frames = [render(CUBE, START), partly]
    tracking = pose_block(target_points=CUBE.tolist(), method="iterative", refine="none",
                          use_previous=True)
    out = run(tracking, *frames)
    assert out[1][3] and np.allclose(out[1][0], matrix(moved), atol=1e-9)
    fresh = pose_block(target_points=CUBE.tolist(), method="iterative", refine="none")
    out = run(fresh, *frames)
    assert out[0][3] and not out[1][3] and np.array_equal(out[1][0], out[0][0])


def test_use_previous_refines_from_the_last_pose_and_keeps_its_branch():
    # a plane seen 30 deg from frontal: IPPE's two poses for the image of A are A and
    # its mirror B (the other side of the ambiguity, tilt -30 deg). Shown B's own image
    # next, a fresh solve finds B; refined from A, LM stays on A's side (a local
    # minimum at +25.5 deg, several px of error, which rms_px shows)
    A = np.array([0.0, 0.0, 1.0, 0.0, math.radians(30.0), 0.0])
    n, rvecs, tvecs, _err = cv2.solvePnPGeneric(DOTS, render(DOTS, A),
                                                np.array([[F, 0, CX], [0, F, CY], [0, 0, 1]]),
                                                None, flags=cv2.SOLVEPNP_IPPE)
    B = np.concatenate([tvecs[1].ravel(), rvecs[1].ravel()])
    assert n == 2 and B[4] < 0
    frames = (render(DOTS, A), render(DOTS, B))
    fresh = run(pose_block(refine="lm"), *frames)
    assert np.allclose(fresh[1][0], matrix(B), atol=1e-8) and fresh[1][1] < 1e-9
    tracked = run(pose_block(refine="lm", use_previous=True), *frames)
    T, rms, _cov, valid = tracked[1]
    tu = cv2.Rodrigues(T[:3, :3])[0].ravel()
    assert valid and tu[1] > math.radians(20.0) and rms > 1.0


# -- refusals ---------------------------------------------------------------------------
@pytest.mark.parametrize("params, param, words", [
    (dict(target_points=CUBE.tolist(), method="ippe"), "method", "coplanar"),
    (dict(target_points=SIX.tolist(), method="ap3p"), "method", "exactly 4"),
    (dict(target_points=CUBE[:5].tolist(), method="iterative"), "method",
     "at least 6 points off one plane; the target has 5"),
    (dict(target_points=DOTS[:3].tolist(), method="sqpnp"), "method",
     "at least 4 points; the target has 3"),
    (dict(target_points=[[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0]],
          method="epnp"), "target_points", "one line"),
    (dict(target_points=[[0, 0], [1, 0], [1, 1], [0, 1]]), "target_points",
     "rows of 2 numbers"),
    (dict(method="sqpnp", refine="none", use_previous=True), "use_previous",
     "never use the last pose"),
    (dict(camera_file="/nonexistent/camera.yaml"), "camera_file", "does not exist"),
    (dict(camera_file="/nonexistent/camera.yaml", px=800.0), "px", "camera_file replaces"),
    (dict(camera_file="/nonexistent/camera.yaml", u0=300.0), "u0", "camera_file replaces"),
    (dict(py=0.0), "py", "(0, 1e+06]"),
])
def test_refusals_name_the_parameter_and_what_is_accepted(params, param, words):
    with pytest.raises(GraphError) as info:
        pose_block(**params)
    assert info.value.param == param and words in str(info.value)
    assert "test_posefrompoints" in str(info.value) and info.value.hint


def test_a_camera_with_skew_is_refused(tmp_path):
    path = tmp_path / "skewed.yaml"
    CameraModel(640, 480, 840.0, 840.0, 320.0, 240.0, skew=1.5).write(path)
    with pytest.raises(GraphError, match="skew") as info:
        pose_block(camera_file=str(path))
    assert info.value.param == "camera_file"


def test_inputs_of_the_wrong_size_are_refused():
    with pytest.raises(GraphError, match=r"shape \(3, 2\); the target has 4 points"):
        run(pose_block(), render(DOTS, START)[:3])
    block = make_block("PoseFromPoints")
    with pytest.raises(GraphError, match="3 flags for 4 points"):
        simulate(block, [(render(DOTS, START), np.ones(3, bool))])


# -- the camera -------------------------------------------------------------------------
def test_a_camera_file_with_distortion_is_used(tmp_path):
    cam = CameraModel(640, 480, 800.0, 805.0, 318.0, 243.0, dist=(-0.2, 0.05, 0, 0, 0))
    path = tmp_path / "c920.yaml"
    cam.write(path)
    pc = DOTS @ rotation(START[3:]).T + START[:3]
    uv = cam.project(pc)  # the distorted pixels: OpenCV's model (CameraModel)
    T, rms, _cov, valid = run(pose_block(camera_file=str(path)), uv)[0]
    # 1e-7 px left: VVS works on points undistorted by cv2.undistortPoints' 5 steps
    assert valid and np.allclose(T, matrix(START), atol=1e-9) and rms < 1e-6


def test_px_py_u0_v0_by_hand():
    # fx != fy and an off-centre principal point: pixels by hand, u = px X / Z + u0
    px, py, u0, v0 = 800.0, 820.0, 310.0, 250.0
    pc = DOTS @ rotation(START[3:]).T + START[:3]
    uv = np.column_stack([px * pc[:, 0] / pc[:, 2] + u0, py * pc[:, 1] / pc[:, 2] + v0])
    T, rms, _cov, valid = run(pose_block(px=px, py=py, u0=u0, v0=v0), uv)[0]
    assert valid and np.allclose(T, matrix(START), atol=1e-9) and rms < 1e-6


def test_the_default_camera_is_the_reviews():
    block = pose_block()
    block.start()
    assert np.array_equal(block._camera.K(), [[840.0, 0, 320.0], [0, 840.0, 240.0], [0, 0, 1]])
    assert np.array_equal(block.target_points, DOTS)


# -- the review's dots through a rendered image -------------------------------------------
RENDERER = os.path.join(os.path.dirname(__file__), "..", "..", "..", "blocks", "sim",
                        "point_target_camera.py")


@pytest.mark.skipif(not os.path.exists(RENDERER),
                    reason="blocks/sim/point_target_camera.py (PointTargetCamera, another "
                           "engineer's renderer of the review's four dots) is not there yet")
def test_the_reviews_dots_from_a_rendered_image_through_blob_centroids():
    # PointTargetCamera draws the dots (1 cm discs, 2 DN noise) at the start pose; their
    # intensity-weighted centroids (cv2.connectedComponentsWithStats, cv2.moments) are
    # put in the target's order by the nearest true pixel, as a tracker would keep them
    camera = make_block("PointTargetCamera", Ts=0.04, noise_std=2.0)
    image, _points, _depths, pixels, _visible = simulate(camera, [(matrix(START),)])[0]
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32)
    count, _labels, stats, _c = cv2.connectedComponentsWithStats((grey > 127).astype(np.uint8))
    centroids = []
    for x, y, w, h, _area in stats[1:count]:
        x0, y0 = max(x - 3, 0), max(y - 3, 0)
        m = cv2.moments(grey[y0:y + h + 3, x0:x + w + 3] - 20.0)  # less the background
        centroids.append([x0 + m["m10"] / m["m00"], y0 + m["m01"] / m["m00"]])
    centroids = np.array(centroids)
    assert len(centroids) == 4
    uv = centroids[[int(np.argmin(np.linalg.norm(centroids - p, axis=1))) for p in pixels]]
    T, rms, _cov, valid = run(pose_block(), uv)[0]
    dt, dr = errors(T, START)
    assert valid and dt < 1e-3 and dr < 0.1 and rms < 0.1
