"""PBVS (blocks/servoing/pbvs.py): both laws against values worked out by hand, zero error
at the desired pose, closed loops integrated here with the exponential map of SE(3) (the
test's own series, not the blocks' code): the camera's straight path from the review's
start pose, the object's straight path in the camera, the exp(-gain t) decay; the C code
bit for bit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block

from .test_pose import CModel, assert_bits, pose, random_theta_u_vector, vector

# the review's experiment (ViSP's servoSimuFourPoints2DCamVelocity)
START = [0.15, -0.1, 1.0, math.radians(10), math.radians(-10), math.radians(50)]
DESIRED = [0.0, 0.0, 0.75, 0.0, 0.0, 0.0]


def pbvs(translation, gain=0.5):
    return make_block("PBVS", gain=gain, translation=translation)


def expm(A, terms=30):
    """exp(A) by its power series, Horner-like, for the small matrices of one step."""
    result = np.eye(4)
    for n in range(terms, 0, -1):
        result = np.eye(4) + (A @ result) / n
    return result


def twist_matrix(v):
    vx, vy, vz, wx, wy, wz = v
    return np.array([[0.0, -wz, wy, vx], [wz, 0.0, -wx, vy], [-wy, wx, 0.0, vz],
                     [0.0, 0.0, 0.0, 0.0]])


def closed_loop(block, Ts, seconds, start=START, desired=DESIRED):
    """The camera flies with the block's twist, held over each period: wMc <- wMc
    exp(Ts [v]), the world being the object's frame (cMo = wMc^-1). Returns the times,
    the camera centres in the world and the errors e at each tick."""
    cdMo = pose(desired)
    wMc = np.linalg.inv(pose(start))
    times, centres, errors = [], [], []
    for k in range(int(round(seconds / Ts)) + 1):
        v, e = block.output(np.linalg.inv(wMc), cdMo)
        times.append(k * Ts)
        centres.append(wMc[:3, 3].copy())
        errors.append(e)
        wMc = wMc @ expm(Ts * twist_matrix(v))
    return np.array(times), np.array(centres), np.array(errors)


# -- the laws by hand --------------------------------------------------------------------

def test_laws_at_a_translated_pose():
    # cMo: no rotation, the object at (0.1, 0.2, 1); cdMo at (0, 0, 0.5). c*Mc has R = I
    # and c*t_c = t* - t = (-0.1, -0.2, -0.5): the camera must move by +(0.1, 0.2, 0.5)
    cMo, cdMo = pose([0.1, 0.2, 1.0, 0, 0, 0]), pose([0.0, 0.0, 0.5, 0, 0, 0])
    v, e = pbvs("camera_in_desired").output(cMo, cdMo)
    np.testing.assert_allclose(e, [-0.1, -0.2, -0.5, 0, 0, 0], atol=1e-16)
    np.testing.assert_allclose(v, [0.05, 0.1, 0.25, 0, 0, 0], atol=1e-16)
    # object_in_camera: e = c t_o - c*t_o = (0.1, 0.2, 0.5); no rotation, so
    # v = -0.5 (c*t_o - c t_o) = +0.5 e: the same motion, towards the object along z
    v, e = pbvs("object_in_camera").output(cMo, cdMo)
    np.testing.assert_allclose(e, [0.1, 0.2, 0.5, 0, 0, 0], atol=1e-16)
    np.testing.assert_allclose(v, [0.05, 0.1, 0.25, 0, 0, 0], atol=1e-16)


def test_laws_at_a_turned_pose():
    # cMo = Rz(90 deg) with t = (0.2, 0, 1); cdMo = (0, 0, 1), no rotation.
    # cMo^-1 = [Rz(-90), -Rz(-90) t] = [Rz(-90), (0, 0.2, -1)], so c*Mc = cdMo cMo^-1 has
    # R = Rz(-90 deg), theta u = (0, 0, -pi/2) and c*t_c = (0, 0.2, -1) + (0, 0, 1) =
    # (0, 0.2, 0). camera_in_desired: v = -gain R^T c*t_c = -0.5 Rz(90)(0, 0.2, 0) =
    # -0.5 (-0.2, 0, 0) = (0.1, 0, 0); w = -0.5 theta u = (0, 0, pi/4).
    cMo, cdMo = pose([0.2, 0.0, 1.0, 0, 0, math.pi / 2]), pose([0.0, 0.0, 1.0, 0, 0, 0])
    v, e = pbvs("camera_in_desired").output(cMo, cdMo)
    np.testing.assert_allclose(e, [0, 0.2, 0, 0, 0, -math.pi / 2], atol=1e-15)
    np.testing.assert_allclose(v, [0.1, 0, 0, 0, 0, math.pi / 4], atol=1e-15)
    # object_in_camera: e_t = (0.2, 0, 1) - (0, 0, 1) = (0.2, 0, 0); [c t_o]x theta u =
    # (0.2, 0, 1) x (0, 0, -pi/2) = (0 * -pi/2 - 1 * 0, 1 * 0 - 0.2 * -pi/2, 0) =
    # (0, 0.1 pi, 0); v = -0.5 ((-0.2, 0, 0) + (0, 0.1 pi, 0)) = (0.1, -0.05 pi, 0)
    v, e = pbvs("object_in_camera").output(cMo, cdMo)
    np.testing.assert_allclose(e, [0.2, 0, 0, 0, 0, -math.pi / 2], atol=1e-15)
    np.testing.assert_allclose(v, [0.1, -0.05 * math.pi, 0, 0, 0, math.pi / 4], atol=1e-15)


@pytest.mark.parametrize("translation", ["camera_in_desired", "object_in_camera"])
def test_no_error_and_no_motion_at_the_desired_pose(translation):
    rng = np.random.default_rng(3)
    block = pbvs(translation)
    for _ in range(200):
        cdMo = pose(random_theta_u_vector(rng))
        v, e = block.output(cdMo, cdMo)
        np.testing.assert_allclose(e, 0.0, atol=1e-14)
        np.testing.assert_allclose(v, 0.0, atol=1e-14)


def test_the_gain_scales_the_twist_and_not_the_error():
    cMo, cdMo = pose(START), pose(DESIRED)
    v1, e1 = pbvs("object_in_camera", gain=1.0).output(cMo, cdMo)
    v3, e3 = pbvs("object_in_camera", gain=3.0).output(cMo, cdMo)
    np.testing.assert_array_equal(e1, e3)
    np.testing.assert_allclose(v3, 3.0 * v1, rtol=1e-15)


# -- closed loops ----------------------------------------------------------------------------

def distance_from_line(points, a, b):
    direction = (b - a) / np.linalg.norm(b - a)
    offsets = points - a
    return np.linalg.norm(offsets - np.outer(offsets @ direction, direction), axis=1)


def test_camera_in_desired_flies_the_camera_on_a_straight_line():
    # The review's start, period and a gain of 0.5 for 20 s (e down to 5e-5 of its start).
    # In continuous time the centre moves exactly on the line to the desired centre; the
    # twist held over each 40 ms period screws it sideways by about (Ts/2) w x v, which
    # the loop then pulls back: estimated as at most gain |theta u| |c*t_c| Ts / 8 =
    # 0.5 * 0.907 * 0.350 * 0.04 / 8 = 0.79 mm for this start (the sideways push decays
    # as exp(-2 gain t), its offset as exp(-gain t)); measured 0.46 mm, and 0.045 mm at
    # Ts = 4 ms: first order in Ts, the discretisation's, not the law's.
    start_centre = np.linalg.inv(pose(START))[:3, 3]
    goal_centre = np.linalg.inv(pose(DESIRED))[:3, 3]  # (0, 0, -0.75)
    for Ts, bound in ((0.04, 1e-3), (0.004, 1e-4)):
        _, centres, errors = closed_loop(pbvs("camera_in_desired"), Ts, 20.0)
        assert np.linalg.norm(centres[-1] - goal_centre) < 1e-4
        assert distance_from_line(centres, start_centre, goal_centre).max() < bound
        assert np.abs(errors[-1]).max() < 1e-4 * np.abs(errors[0]).max()


def test_object_in_camera_moves_the_object_origin_on_a_straight_line_in_the_camera():
    block = pbvs("object_in_camera")
    cdMo = pose(DESIRED)
    wMc = np.linalg.inv(pose(START))
    origins = []
    for _ in range(5000):  # 20 s at 4 ms
        cMo = np.linalg.inv(wMc)
        origins.append(cMo[:3, 3].copy())
        v, _ = block.output(cMo, cdMo)
        wMc = wMc @ expm(0.004 * twist_matrix(v))
    origins = np.array(origins)
    assert distance_from_line(origins, origins[0], cdMo[:3, 3]).max() < 1e-4
    assert np.linalg.norm(origins[-1] - cdMo[:3, 3]) < 1e-4


@pytest.mark.parametrize("translation", ["camera_in_desired", "object_in_camera"])
def test_the_error_decays_as_exp_minus_gain_t(translation):
    # de/dt = -gain e in continuous time, for both parts of e and both choices; with
    # Ts = 1 ms the held twist's discrete decay (1 - gain Ts)^k differs from
    # exp(-gain t) by about gain^2 Ts t / 2 = 0.15 % at 3 s for gain 1
    gain, Ts = 1.0, 0.001
    times, _, errors = closed_loop(pbvs(translation, gain=gain), Ts, 3.0)
    for part in (slice(0, 3), slice(3, 6)):
        ratio = np.linalg.norm(errors[:, part], axis=1) / np.linalg.norm(errors[0, part])
        np.testing.assert_allclose(ratio, np.exp(-gain * times), rtol=0.01)
        # and along a fixed direction: e(t) stays parallel to e(0)
        unit = errors[0, part] / np.linalg.norm(errors[0, part])
        np.testing.assert_allclose(errors[:, part] @ unit / np.linalg.norm(errors[0, part]),
                                   ratio, rtol=1e-3)


# -- mistakes --------------------------------------------------------------------------------

@pytest.mark.parametrize("gain", [0.0, -1.0])
def test_a_gain_that_is_not_positive_is_refused(gain):
    with pytest.raises(GraphError, match=r"parameter 'gain'.*\(0, inf\]"):
        pbvs("camera_in_desired", gain=gain)


def test_inputs_that_are_not_poses_are_refused():
    with pytest.raises(GraphError, match=r"test_pbvs.*input cdMo has shape \(6,\)"):
        pbvs("camera_in_desired").output(np.eye(4), np.zeros(6))
    with pytest.raises(GraphError, match="input cMo is not a rigid transform"):
        pbvs("camera_in_desired").output(2.0 * np.eye(4), np.eye(4))


# -- the C code, bit for bit ---------------------------------------------------------------

PBVS_DUT = """
servolink: 1
inputs: [p1, p2, p3, p4, p5, p6, q1, q2, q3, q4, q5, q6]
outputs: [v_cam, e_cam, v_obj, e_obj]
blocks:
  pv: {type: Mux, params: {count: 6}}
  qv: {type: Mux, params: {count: 6}}
  cMo: {type: PoseFromVector}
  cdMo: {type: PoseFromVector}
  camera: {type: PBVS, params: {gain: 0.7, translation: camera_in_desired}}
  object: {type: PBVS, params: {gain: 0.7, translation: object_in_camera}}
links:
  - p1 -> pv.u1
  - p2 -> pv.u2
  - p3 -> pv.u3
  - p4 -> pv.u4
  - p5 -> pv.u5
  - p6 -> pv.u6
  - q1 -> qv.u1
  - q2 -> qv.u2
  - q3 -> qv.u3
  - q4 -> qv.u4
  - q5 -> qv.u5
  - q6 -> qv.u6
  - pv.y -> cMo.p
  - qv.y -> cdMo.p
  - cMo.y -> camera.cMo, object.cMo
  - cdMo.y -> camera.cdMo, object.cdMo
  - camera.v -> v_cam
  - camera.e -> e_cam
  - object.v -> v_obj
  - object.e -> e_obj
"""


def test_pbvs_c_is_bit_identical_and_its_gain_tunable(tmp_path):
    c = CModel(tmp_path, PBVS_DUT, [f"p{i}" for i in range(1, 7)] + [f"q{i}" for i in
                                                                       range(1, 7)])
    rng = np.random.default_rng(11)
    for case in range(300):
        gain = 0.7 if case < 150 else 2.5
        if case == 150:
            c.model.set("camera.gain", gain)
            c.model.set("object.gain", gain)
        p, q = random_theta_u_vector(rng), random_theta_u_vector(rng)
        if case % 4 == 1:  # c*Mc = Rq Rp^T within 1e-3 of a half turn: the near-pi branch
            axis = rng.normal(size=3)
            half = pose([0, 0, 0, *(axis / np.linalg.norm(axis) * (math.pi - 1e-3))])
            q[3:] = vector(half @ pose([0, 0, 0, *p[3:]]))[3:]
        if case % 4 == 2:  # at the desired pose
            q = p.copy()
        cMo, cdMo = pose(p), pose(q)
        v_cam, e_cam = pbvs("camera_in_desired", gain).output(cMo, cdMo)
        v_obj, e_obj = pbvs("object_in_camera", gain).output(cMo, cdMo)
        got = c.run({**{f"p{i + 1}": p[i] for i in range(6)},
                     **{f"q{i + 1}": q[i] for i in range(6)}},
                    {"v_cam": 6, "e_cam": 6, "v_obj": 6, "e_obj": 6})
        for name, value in (("v_cam", v_cam), ("e_cam", e_cam), ("v_obj", v_obj),
                            ("e_obj", e_obj)):
            assert_bits(value, got[name], f"case {case} {name}")
