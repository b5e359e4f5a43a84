"""Block-level tests of the visual servoing plants and renderers (issue 18): FreeCamera,
PointTargetCamera, PanTiltHead and BallCamera. Expected values are worked out by hand
(noted at each test), by an independent numerical integration, by cv2.Rodrigues, or from
the disc's and the sphere's projective geometry."""
import math

import cv2
import numpy as np
import pytest
from servolink.blocks.sim.free_camera import (
    inverse_pose,
    pose_matrix,
    rotation_from_rxyz,
    rotation_from_theta_u,
    twist_exponential,
)
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate

TS = 0.04
REVIEW_START = [0.15, -0.1, 1.0, math.radians(10), math.radians(-10), math.radians(50)]
REVIEW_POINTS = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0],
                          [-0.1, 0.1, 0.0]])


def hat(v):
    """The 4 x 4 se(3) matrix of a twist [v, w]."""
    vx, vy, vz, wx, wy, wz = v
    return np.array([[0.0, -wz, wy, vx], [wz, 0.0, -wx, vy], [-wy, wx, 0.0, vz],
                     [0.0, 0.0, 0.0, 0.0]])


def rk4_motion(v, duration, steps):
    """dT/dt = T [v]^ from T = I, by classical Runge-Kutta (independent of the closed
    form)."""
    X, h = hat(v), duration / steps
    T = np.eye(4)
    for _ in range(steps):
        k1 = T @ X
        k2 = (T + 0.5 * h * k1) @ X
        k3 = (T + 0.5 * h * k2) @ X
        k4 = (T + h * k3) @ X
        T = T + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return T


def taylor_exp(v, dt, terms=40):
    """exp(dt [v]^) by its power series."""
    X = hat(np.asarray(v) * dt)
    out, term = np.eye(4), np.eye(4)
    for k in range(1, terms):
        term = term @ X / k
        out = out + term
    return out


# -- FreeCamera ---------------------------------------------------------------------------
def test_pose_vectors_follow_visp_theta_u_and_rxyz():
    # cv2.Rodrigues is an independent implementation of the theta-u rotation
    tu = REVIEW_START[3:]
    assert np.allclose(rotation_from_theta_u(tu), cv2.Rodrigues(np.array(tu))[0],
                       atol=1e-15)
    assert np.allclose(rotation_from_theta_u([1e-9, 0, 0]),
                       cv2.Rodrigues(np.array([1e-9, 0.0, 0.0]))[0], atol=1e-18)
    # Rxyz: R = Rx(r) Ry(p) Rz(y), each an axis rotation
    rod = [cv2.Rodrigues(np.array(a))[0] for a in ([0.3, 0, 0], [0, -0.2, 0], [0, 0, 1.1])]
    assert np.allclose(rotation_from_rxyz([0.3, -0.2, 1.1]), rod[0] @ rod[1] @ rod[2],
                       atol=1e-15)
    T = pose_matrix(REVIEW_START)
    assert np.array_equal(T[:3, 3], REVIEW_START[:3])
    assert np.allclose(inverse_pose(T) @ T, np.eye(4), atol=1e-15)


def test_pure_translation_integrated_by_hand():
    # initial cMo = translation (0, 0, 1): wMc = cMo^-1 = translation (0, 0, -1); a
    # constant v moves the camera by v Ts per tick along its own (unrotated) axes
    cam = make_block("FreeCamera", Ts=TS)
    v = [0.1, -0.2, 0.3, 0.0, 0.0, 0.0]
    out = simulate(cam, [(v,)] * 6)
    for k, (cMo, wMc) in enumerate(out):
        expected = np.array([0.1, -0.2, 0.3]) * TS * k + [0.0, 0.0, -1.0]
        assert np.allclose(wMc[:3, 3], expected, atol=1e-15)
        assert np.array_equal(wMc[:3, :3], np.eye(3))
        assert np.allclose(cMo[:3, 3], -expected, atol=1e-15)


def test_a_twist_over_the_speed_limits_is_scaled_down_whole():
    # limits 1 m/s and 90 deg/s (pi/2 rad/s): v = (2, 0, 1) m/s is 2 x over in vx, so
    # the whole twist halves: one tick moves (1, 0, 0.5) Ts; w = (0, 0, pi) rad/s is 2 x
    # over and takes the translation (0.5, 0, 0) with it; within the limits nothing changes
    cam = make_block("FreeCamera", Ts=TS)
    _, wMc = simulate(cam, [([2.0, 0, 1.0, 0, 0, 0],)] * 2)[1]
    assert np.allclose(wMc[:3, 3], [1.0 * TS, 0.0, -1.0 + 0.5 * TS], atol=1e-15)
    assert list(cam.saturated(np.array([0.5, 0, 0, 0, 0, math.pi]))) == \
        pytest.approx([0.25, 0, 0, 0, 0, math.pi / 2], abs=1e-15)
    inside = np.array([0.9, -0.5, 0.2, 0.1, 1.5, -1.0])
    assert cam.saturated(inside) is inside
    free = make_block("FreeCamera", Ts=TS, max_translation_m_s=math.inf,
                      max_rotation_deg_s=math.inf)
    assert list(free.saturated(np.array([5.0, 0, 0, 0, 0, 9.0]))) == [5.0, 0, 0, 0, 0, 9.0]


def test_pure_rotation_integrated_by_hand():
    # 0.5 rad/s about the optical axis for 10 ticks of 0.04 s: wMc turns by Rz(0.2) about
    # the camera's centre; cMo = Rz(-0.2) cMo0, so the object at (0.1, 0, 1) is seen at
    # (0.1 cos 0.2, -0.1 sin 0.2, 1)
    cam = make_block("FreeCamera", Ts=TS, initial_cMo=[0.1, 0.0, 1.0, 0.0, 0.0, 0.0])
    cMo, wMc = simulate(cam, [([0, 0, 0, 0, 0, 0.5],)] * 11)[10]
    c, s = math.cos(0.2), math.sin(0.2)
    assert np.allclose(wMc[:3, :3], [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-14)
    assert np.allclose(wMc[:3, 3], [-0.1, 0.0, -1.0], atol=1e-15)
    assert np.allclose(cMo[:3, 3], [0.1 * c, -0.1 * s, 1.0], atol=1e-14)


def test_exponential_matches_numerical_integration_and_composes():
    v = np.array([0.3, -0.1, 0.25, 0.7, -0.4, 1.1])
    closed = twist_exponential(v, 0.5)
    assert np.allclose(closed, rk4_motion(v, 0.5, 2000), atol=1e-9, rtol=0)
    assert np.allclose(closed, taylor_exp(v, 0.5), atol=1e-14, rtol=0)
    # exp(a) exp(a) = exp(2a): one twist held twice as long
    assert np.allclose(closed @ closed, twist_exponential(v, 1.0), atol=1e-14, rtol=0)
    # the small-angle limit: exactly zero, tiny, just below and above the series' switch
    # at theta = 1e-2 (theta = 0.04 |w| 2.29 here), and large
    for w in (0.0, 1e-9, 0.108, 0.11, 1.0):
        u = np.array([0.2, -0.5, 0.4, w, -2 * w, 0.5 * w])
        assert np.allclose(twist_exponential(u, 0.04), taylor_exp(u, 0.04), atol=3e-16,
                           rtol=0)


def test_free_camera_world_and_object_frames():
    # wMo places the object: cMo is unchanged, wMc = wMo cMo^-1
    wMo = [1.0, 2.0, 0.5, 0.0, 0.0, math.pi / 2]
    cam = make_block("FreeCamera", Ts=TS, initial_cMo=REVIEW_START, wMo=wMo)
    cMo, wMc = simulate(cam, [([0.0] * 6,)])[0]
    assert np.allclose(cMo, pose_matrix(REVIEW_START), atol=1e-15)
    assert np.allclose(wMc, pose_matrix(wMo) @ inverse_pose(pose_matrix(REVIEW_START)),
                       atol=1e-15)
    # rotation: rxyz reads the same numbers as Rx Ry Rz angles
    cam = make_block("FreeCamera", Ts=TS, initial_cMo=[0, 0, 1, 0.3, -0.2, 1.1],
                     rotation="rxyz")
    cMo, _ = simulate(cam, [([0.0] * 6,)])[0]
    assert np.allclose(cMo[:3, :3], rotation_from_rxyz([0.3, -0.2, 1.1]), atol=1e-15)


def test_review_ibvs_converges_through_the_plants():
    # The review's experiment closed by hand around the two plants: e = s - s*, v = -0.5
    # L^+ e with the shared convention's point interaction matrix at the current depths.
    # The camera must end at cdMo = (0, 0, 0.75, 0, 0, 0): this checks the twist's frame,
    # the exponential's direction and the features' signs together.
    cam = make_block("FreeCamera", Ts=TS, initial_cMo=REVIEW_START)
    target = make_block("PointTargetCamera", Ts=TS)
    target.start()
    desired = REVIEW_POINTS[:, :2] / 0.75
    cam.start()
    errors = []
    for _ in range(400):
        cMo, _wMc = cam.output(None)
        _img, points, depths, _px, visible = target.output(cMo)
        assert visible.all()
        L = np.vstack([[[-1 / Z, 0, x / Z, x * y, -(1 + x * x), y],
                        [0, -1 / Z, y / Z, 1 + y * y, -x * y, -x]]
                       for (x, y), Z in zip(points, depths)])
        e = (points - desired).ravel()
        errors.append(np.linalg.norm(e))
        cam.update(-0.5 * np.linalg.pinv(L) @ e)
    cMo, _ = cam.output(None)
    assert np.allclose(cMo, pose_matrix([0, 0, 0.75, 0, 0, 0]), atol=1e-3)
    # the feature error decays about as (1 - 0.5 Ts)^k: 3.1e-4 after 400 ticks
    assert 1e-4 < errors[-1] / errors[0] < 1e-3


def test_free_camera_errors():
    cam = make_block("FreeCamera", Ts=TS)
    cam.start()
    with pytest.raises(GraphError, match="input 'v'") as err:
        cam.update([0.0, 1.0])
    assert "test_freecamera" in str(err.value) and "6 finite numbers" in err.value.hint
    with pytest.raises(GraphError, match="initial_cMo"):
        make_block("FreeCamera", Ts=TS, initial_cMo=[0, 0, 1])
    with pytest.raises(GraphError, match="rotation"):
        make_block("FreeCamera", Ts=TS, rotation="quaternion")


# -- PointTargetCamera --------------------------------------------------------------------
def target_camera(**params):
    block = make_block("PointTargetCamera", Ts=TS, **params)
    block.start()
    return block


def blobs(img, background=20.0):
    """cv2's blobs (threshold, connected components), each refined to its
    intensity-weighted centroid over its box and a margin of two pixels."""
    grey = img[..., 0].astype(np.float64) - background
    _, mask = cv2.threshold(img[..., 0], int(background) + 40, 255, cv2.THRESH_BINARY)
    count, _labels, stats, _c = cv2.connectedComponentsWithStats(mask)
    out = []
    for x, y, w, h, _area in stats[1:count]:
        u0, v0 = max(0, x - 2), max(0, y - 2)
        patch = grey[v0:y + h + 2, u0:x + w + 2]
        m = cv2.moments(patch.astype(np.float32))
        out.append([u0 + m["m10"] / m["m00"], v0 + m["m01"] / m["m00"], patch.sum()])
    return np.array(out).reshape(-1, 3)


def match(found, expected):
    """For each expected [u, v], the nearest found blob's [u, v]."""
    return np.array([found[np.argmin(np.hypot(*(found[:, :2] - e).T)), :2]
                     for e in expected])


def test_point_target_projection_by_hand():
    cam = target_camera()
    # fronto-parallel at 1 m: x = +-0.1, y = +-0.1, pixels (320 +- 84, 240 +- 84) with
    # ViSP's principal point (W / 2, H / 2)
    img, points, depths, pixels, visible = cam.output(pose_matrix([0, 0, 1, 0, 0, 0]))
    assert np.allclose(points, REVIEW_POINTS[:, :2], atol=1e-16)
    assert np.array_equal(depths, [1.0] * 4) and visible.all()
    assert np.allclose(pixels, 240 + 840 * REVIEW_POINTS[:, :2] + [80, 0], atol=1e-9)
    # turned 90 deg about z and shifted: (0.1, -0.1, 0) -> Rz (0.1, 0.1, 0) + (0.05, 0,
    # 0.8) = (0.15, 0.1, 0.8): x = 0.1875, y = 0.125, u = 320 + 157.5, v = 240 + 105
    _img, points, depths, pixels, _vis = cam.output(pose_matrix([0.05, 0, 0.8, 0, 0,
                                                                 math.pi / 2]))
    assert np.allclose(points[1], [0.1875, 0.125], atol=1e-15) and depths[1] == 0.8
    assert np.allclose(pixels[1], [477.5, 345.0], atol=1e-9)
    assert img.dtype == np.uint8 and img.shape == (480, 640, 3)


def test_fronto_parallel_dots_are_circles_at_the_projected_centres():
    # a disc parallel to the image plane images to a circle centred on its projection,
    # radius f r / Z = 8.4 px: area pi 8.4^2 of full coverage (dot 235 on 20)
    cam = target_camera()
    for pose in ([0, 0, 1, 0, 0, 0], [0.031, -0.017, 1, 0, 0, 0.4]):
        img, _pts, _z, pixels, _v = cam.output(pose_matrix(pose))
        found = blobs(img)
        assert len(found) == 4
        assert np.abs(match(found, pixels) - pixels).max() < 0.01
        assert np.allclose(found[:, 2] / 215.0, math.pi * 8.4 ** 2, rtol=0.003)


def test_tilted_dots_centroids_within_the_perspective_bound():
    cam = target_camera()
    f, r = 840.0, 0.01
    for pose in (REVIEW_START, [0.05, 0.02, 0.6, 0.5, -0.4, 0.2], [0, 0, 1, 0.785, 0, 0]):
        T = pose_matrix(pose)
        img, points, depths, pixels, visible = cam.output(T)
        assert visible.all()
        found = match(blobs(img), pixels)
        n = T[:3, 2]  # the target's normal in the camera frame
        centres = REVIEW_POINTS @ T[:3, :3].T + T[:3, 3]
        # the disc image's centre: the projection of C - (r^2 / Z) (e_z - n_z n)
        poles = centres - (r * r / depths)[:, None] * (np.array([0, 0, 1.0]) - n[2] * n)
        assert np.abs(found - cam.camera.project(poles)).max() < 0.01
        # against the projection of the centre: f (r / Z)^2 sin(beta) sqrt(1 + x^2 + y^2)
        bound = f * (r / depths) ** 2 * math.sqrt(1 - n[2] ** 2) * \
            np.sqrt(1 + (points ** 2).sum(axis=1))
        assert (np.hypot(*(found - pixels).T) <= 1.05 * bound + 0.01).all()
    # on the optical axis, tilted 45 deg at 1 m: the bias is f r^2 / 2 / (1 - r^2 / 2)
    cam = target_camera(points=[[0.0, 0.0, 0.0]])
    img, _p, _z, pixels, _v = cam.output(pose_matrix([0, 0, 1, math.pi / 4, 0, 0]))
    bias = blobs(img)[0, :2] - pixels[0]
    assert abs(bias[0]) < 0.01
    assert abs(abs(bias[1]) - f * r * r / 2 / (1 - r * r / 2)) < 0.01  # 0.042 px


def test_points_behind_the_camera_are_not_drawn():
    cam = target_camera()
    img, points, depths, pixels, visible = cam.output(pose_matrix([0, 0, -1, 0, 0, 0]))
    assert np.array_equal(depths, [-1.0] * 4) and not visible.any()
    assert np.isnan(points).all() and np.isnan(pixels).all()
    assert (img == 20).all()
    # turned 80 deg about y, 5 cm ahead: (0.1, 0, 0) goes to z = 0.05 - 0.1 sin 80 < 0,
    # (-0.1, 0, 0) to z = 0.05 + 0.1 sin 80 at x = -0.1 cos 80 / z
    cam = target_camera(points=[[0.1, 0, 0], [-0.1, 0, 0]])
    img, points, depths, pixels, visible = cam.output(
        pose_matrix([0, 0, 0.05, 0, math.radians(80), 0]))
    s, c = math.sin(math.radians(80)), math.cos(math.radians(80))
    assert np.allclose(depths, [0.05 - 0.1 * s, 0.05 + 0.1 * s], atol=1e-15)
    assert visible.tolist() == [False, True]
    found = blobs(img)
    assert len(found) == 1
    assert abs(pixels[1, 0] - (320 - 840 * 0.1 * c / (0.05 + 0.1 * s))) < 1e-9
    # a dot beside the image is not visible: x = 0.1 / 0.25 = 0.4 -> u = 656
    _i, _p, _z, pixels, visible = target_camera(points=[[0.1, 0, 0]]).output(
        pose_matrix([0, 0, 0.25, 0, 0, 0]))
    assert pixels[0, 0] == pytest.approx(656.0) and not visible[0]


def test_point_target_noise_is_seeded_and_of_its_std():
    clean = target_camera().output(pose_matrix(REVIEW_START))[0].astype(float)
    noisy = target_camera(noise_std=3.0, seed=4)
    frames = []
    for tick in (0, 0, 1):
        noisy._clock.tick = tick
        frames.append(noisy.output(pose_matrix(REVIEW_START))[0])
    assert np.array_equal(frames[0], frames[1]) and not np.array_equal(frames[0], frames[2])
    other = target_camera(noise_std=3.0, seed=5).output(pose_matrix(REVIEW_START))[0]
    assert not np.array_equal(other, frames[0])
    background = clean == 20
    # rounding adds 1/12 DN^2 of variance to the Gaussian's 9
    assert np.std(frames[0][background] - clean[background]) == \
        pytest.approx(math.sqrt(9 + 1 / 12), rel=0.01)


def test_point_target_errors():
    with pytest.raises(GraphError, match="parameter 'points': points has 2 columns"):
        make_block("PointTargetCamera", points=[[0.1, 0.1], [0.2, 0.2]])
    with pytest.raises(GraphError, match="px"):
        make_block("PointTargetCamera", px=0.0)
    cam = target_camera()
    with pytest.raises(GraphError, match="input 'cMo'") as err:
        cam.output(np.eye(3))
    assert "4 x 4" in err.value.hint
    with pytest.raises(GraphError, match="input 'cMo'"):
        cam.output(np.full((4, 4), np.nan))


# -- PanTiltHead --------------------------------------------------------------------------
def test_head_constant_rate_integrated_by_hand():
    # 0.5 and -0.25 rad/s held: pan = 0.02 k, tilt = -0.01 k rad at tick k (the outputs
    # at tick k precede that tick's update)
    head = make_block("PanTiltHead", Ts=TS)
    out = simulate(head, [([0.5, -0.25],)] * 8)
    for k, (angles, _wMc) in enumerate(out):
        assert np.allclose(angles, [0.02 * k, -0.01 * k], atol=1e-15)


def test_head_speed_saturation_and_limits():
    head = make_block("PanTiltHead", Ts=TS, max_rate_deg_s=[10.0, 20.0],
                      pan_limits_deg=[-5.0, 5.0], tilt_limits_deg=[-30.0, 30.0])
    out = simulate(head, [([1.0, -1.0],)] * 20 + [([-1.0, 0.0],)] * 2)
    pan = [math.degrees(a[0]) for a, _ in out]
    tilt = [math.degrees(a[1]) for a, _ in out]
    # 10 deg/s at 0.04 s: 0.4 deg a tick until 5 deg (tick 13 would be 5.2); tilt 0.8 deg
    assert pan[:13] == pytest.approx([0.4 * k for k in range(13)], abs=1e-12)
    assert pan[13:21] == pytest.approx([5.0] * 8, abs=1e-12)
    assert pan[21] == pytest.approx(4.6, abs=1e-12)  # back at the speed limit
    assert tilt[:21] == pytest.approx([-0.8 * k for k in range(21)], abs=1e-12)


def test_head_camera_pose_geometry():
    head = make_block("PanTiltHead", Ts=TS, camera_offset=[0, -0.03, 0.05, 0, 0, 0],
                      pan_limits_deg=[-180, 180], tilt_limits_deg=[-90, 90])
    head.start()
    wMc = head.camera_pose(0.0, 0.0)
    # camera z along the base's x (forward), x along -y (right), y along -z (down); the
    # optical centre 5 cm ahead and 3 cm above the axes
    assert np.allclose(wMc[:3, :3], [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-16)
    assert np.allclose(wMc[:3, 3], [0.05, 0.0, 0.03], atol=1e-16)
    wMc = head.camera_pose(math.pi / 2, 0.0)  # panned left: looking along +y
    assert np.allclose(wMc[:3, 2], [0, 1, 0], atol=1e-15)
    assert np.allclose(wMc[:3, 3], [0.0, 0.05, 0.03], atol=1e-15)
    t = math.radians(30)  # tilted up 30 deg
    wMc = head.camera_pose(0.0, t)
    assert np.allclose(wMc[:3, 2], [math.cos(t), 0, math.sin(t)], atol=1e-15)
    # base_pose moves the whole head
    moved = make_block("PanTiltHead", Ts=TS, base_pose=[1, 2, 3, 0, 0, 0])
    moved.start()
    assert np.allclose(moved.camera_pose(0.0, 0.0)[:3, 3], [1, 2, 3], atol=1e-15)


def test_head_rates_are_camera_angular_velocities_at_zero_tilt():
    # over one tick, pan rate p turns the camera by -p Ts about its y axis and tilt rate
    # q by q Ts about its x axis (theta-u rotations, cv2.Rodrigues)
    for w, tu in (([0.5, 0.0], [0, -0.02, 0]), ([0.0, 0.5], [0.02, 0, 0])):
        (_a0, c0), (_a1, c1) = simulate(make_block("PanTiltHead", Ts=TS), [(w,)] * 2)
        assert np.allclose((inverse_pose(c0) @ c1)[:3, :3],
                           cv2.Rodrigues(np.array(tu, float))[0], atol=1e-15)


def test_head_errors():
    with pytest.raises(GraphError, match="initial_deg") as err:
        make_block("PanTiltHead", initial_deg=[0, 50])
    assert "[-45, 45]" in err.value.hint
    with pytest.raises(GraphError, match="max_rate_deg_s"):
        make_block("PanTiltHead", max_rate_deg_s=[0, 10])
    head = make_block("PanTiltHead", Ts=TS)
    head.start()
    with pytest.raises(GraphError, match="input 'w'"):
        head.update([1.0, 2.0, 3.0])


# -- BallCamera ---------------------------------------------------------------------------
F = 160 / math.tan(math.radians(30))  # 277.128 px: 320 px wide, 60 deg
CX, CY = 159.5, 119.5
HEAD_ZERO = np.array([[0.0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1]])


def red_centroid(img):
    """Coverage-weighted centroid of a red ball (BGR 30, 30, 220) on plain grey 96."""
    img = img.astype(np.float64)
    w = np.clip((img[..., 2] - np.maximum(img[..., 0], img[..., 1])) / 190.0, 0.0, 1.0)
    vs, us = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    return np.array([(w * us).sum(), (w * vs).sum()]) / w.sum()


def ball_camera(positions, **params):
    balls = [{"color": "red", "radius_m": 0.02, "position_m": list(p)} for p in positions]
    block = make_block("BallCamera", Ts=TS, balls=balls, noise_std=0.0, **params)
    block.start()
    return block


def test_ball_on_the_optical_axis_lands_at_the_principal_point():
    img, pixels, visible = ball_camera([[1.0, 0, 0]]).output(HEAD_ZERO)
    assert np.allclose(pixels, [[CX, CY]], atol=1e-12) and visible.all()
    assert np.abs(red_centroid(img) - [CX, CY]).max() < 0.01
    # turned 30 deg left by the head: a ball at 30 deg azimuth is on its axis
    head = make_block("PanTiltHead", Ts=TS, initial_deg=[30, 0])
    head.start()
    az = math.radians(30)
    img, pixels, _v = ball_camera([[math.cos(az), math.sin(az), 0]]).output(
        head.output(None)[1])
    assert np.allclose(pixels, [[CX, CY]], atol=1e-12)


def test_ball_off_axis_against_the_projection():
    # world (rig) (1.2, -0.1, 0.05) is camera (0.1, -0.05, 1.2): by hand u = cx + f 0.1 /
    # 1.2, v = cy - f 0.05 / 1.2; the silhouette's centroid is the ellipse's centre, that
    # offset scaled by Z^2 / (Z^2 - R^2)
    img, pixels, _v = ball_camera([[1.2, -0.1, 0.05]]).output(HEAD_ZERO)
    projected = np.array([CX + F * 0.1 / 1.2, CY - F * 0.05 / 1.2])
    assert np.allclose(pixels[0], projected, atol=1e-9)
    scale = 1.2 ** 2 / (1.2 ** 2 - 0.02 ** 2)
    centre = np.array([CX, CY]) + (projected - [CX, CY]) * scale
    assert np.abs(red_centroid(img) - centre).max() < 0.01


def test_balls_behind_the_camera_are_not_drawn():
    img, pixels, visible = ball_camera([[-1.0, 0, 0], [1.0, 0.05, 0]]).output(HEAD_ZERO)
    assert visible.tolist() == [False, True] and np.isnan(pixels[0]).all()
    img, pixels, visible = ball_camera([[-1.0, 0, 0]]).output(HEAD_ZERO)
    assert not visible.any() and (img == 96).all()


def test_ball_camera_renders_as_synthetic_stereo():
    # the left camera of the default rig sits at y = +b/2, looking along +x
    pos = [[0.75, 0.01, 0.019], [0.5, -0.03, -0.02]]
    rig = make_block("SyntheticStereo", Ts=TS, noise_std=0.0,
                     objects=[{"color": "red", "radius_m": 0.02, "position_m": p}
                              for p in pos])
    rig.start()
    left = rig.output(0.0, 0.0)[0]
    wMc = HEAD_ZERO.copy()
    wMc[1, 3] = 0.0509 / 2
    img, _px, _v = ball_camera(pos).output(wMc)
    assert np.abs(img.astype(int) - left).max() <= 1


def test_ball_camera_with_distortion_centroid_near_projection():
    # a small distorted camera (render.distorted_patch): the centroid is within 0.02 px
    # of the silhouette's, and near project()'s pixel of the centre (the same ellipse
    # scaling bias, < 0.01 px here, plus distortion across the ball)
    cam = {"fx": 70.0, "dist": [-0.2, 0.0, 0.0, 0.0, 0.0]}
    block = ball_camera([[0.6, -0.12, 0.06]], resolution=[80, 60], camera=cam)
    img, pixels, visible = block.output(HEAD_ZERO)
    assert visible.all() and block.camera_model.distorted
    assert np.abs(red_centroid(img) - pixels[0]).max() < 0.05


def test_ball_camera_errors():
    with pytest.raises(GraphError, match="balls"):
        make_block("BallCamera", balls=[{"color": "red", "position_m": [1, 0, 0]}])
    with pytest.raises(GraphError, match="'fx' is required"):
        make_block("BallCamera", camera={"fy": 200.0})
    with pytest.raises(GraphError, match="camera file"):
        make_block("BallCamera", camera="/nonexistent/camera.yaml")
    block = ball_camera([[1.0, 0, 0]])
    with pytest.raises(GraphError, match="input 'wMc'"):
        block.output([1, 2, 3])
