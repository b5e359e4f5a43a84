"""IBVS (blocks/servoing/ibvs.py) against values worked out here: the interaction matrix
against finite differences of this file's own projection of 3D points seen from a camera
moved by this file's own exponential map; the closed loop's exp(-lambda t) decay; the
three interaction matrices against the seed paper's formula written with numpy; the
twist against numpy's pinv and lstsq; the adaptive gain against hand-computed values;
eye_to_hand's sign by moving the target; lost points; the parameter errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block

# the review's experiment (ViSP's servoSimuFourPoints2DCamVelocity)
SQUARE = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]])


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_twist(twist):
    """The pose (4 x 4) reached by moving along a constant twist [v, w] for unit time, in
    the moving frame: R = exp([w]x) by Rodrigues, t = V v with V = I + (1 - cos a)/a^2
    [w]x + (a - sin a)/a^3 [w]x^2, a = |w| (the SE(3) exponential)."""
    v, w = np.asarray(twist[:3], float), np.asarray(twist[3:], float)
    a = np.linalg.norm(w)
    W = skew(w)
    if a < 1e-12:
        R, V = np.eye(3) + W, np.eye(3) + W / 2.0
    else:
        R = np.eye(3) + math.sin(a) / a * W + (1.0 - math.cos(a)) / a ** 2 * W @ W
        V = np.eye(3) + (1.0 - math.cos(a)) / a ** 2 * W + (a - math.sin(a)) / a ** 3 * W @ W
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, V @ v
    return T


def pose(t, theta_u):
    """aTb from [t, theta-u] (vpHomogeneousMatrix(tx, ty, tz, tux, tuy, tuz))."""
    T = exp_twist(np.r_[np.zeros(3), theta_u])
    T[:3, 3] = t
    return T


def seen(cMo, points=SQUARE):
    """The points in the camera frame: (n, 2) normalized [x, y] and (n,) depths."""
    P = (cMo[:3, :3] @ points.T).T + cMo[:3, 3]
    return P[:, :2] / P[:, 2:], P[:, 2].copy()


def move_camera(cMo, twist, dt):
    """The camera moves along `twist` (its own frame) for dt: c'Mo = (cMc')^-1 cMo."""
    return np.linalg.inv(exp_twist(np.asarray(twist) * dt)) @ cMo


def paper_L(s, Z):
    """The seed paper's L_x (its section A), stacked per point, with numpy."""
    x, y = s[:, 0], s[:, 1]
    rows = np.zeros((2 * len(Z), 6))
    rows[0::2] = np.c_[-1 / Z, 0 * Z, x / Z, x * y, -(1 + x ** 2), y]
    rows[1::2] = np.c_[0 * Z, -1 / Z, y / Z, 1 + y ** 2, -x * y, -x]
    return rows


def ibvs(connected=("s", "s_star", "Z", "Z_star"), Ts=0.04, **params):
    block = make_block("IBVS", Ts=Ts, connected=connected, **params)
    block.start()
    return block


CMO_START = pose([0.15, -0.1, 1.0], [math.radians(10), math.radians(-10), math.radians(50)])
CDMO = pose([0.0, 0.0, 0.75], [0.0, 0.0, 0.0])


def test_interaction_matrix_is_the_derivative_of_the_projection():
    """(s(h) - s(0)) / h with the camera moved by h * v, re-projected, against L v."""
    rng = np.random.default_rng(3)
    block = ibvs(n_points=4)
    h = 1e-8
    for _ in range(20):
        cMo = pose(rng.uniform(-0.2, 0.2, 3) + [0, 0, 1.0], rng.uniform(-0.5, 0.5, 3))
        s, Z = seen(cMo)
        _, _, _, L, valid = block.output(s, s, Z, Z)
        assert valid
        twist = rng.uniform(-1.0, 1.0, 6)
        s_h, _ = seen(move_camera(cMo, twist, h))
        assert np.allclose((s_h - s).ravel() / h, L @ twist, rtol=0, atol=1e-6)


def test_current_desired_and_mean_against_the_paper_formula():
    rng = np.random.default_rng(4)
    s, s_star = rng.uniform(-0.3, 0.3, (4, 2)), rng.uniform(-0.3, 0.3, (4, 2))
    Z, Z_star = rng.uniform(0.5, 2.0, 4), rng.uniform(0.5, 2.0, 4)
    expected = {"current": paper_L(s, Z), "desired": paper_L(s_star, Z_star),
                "mean": (paper_L(s, Z) + paper_L(s_star, Z_star)) / 2}
    for interaction, L_expected in expected.items():
        block = ibvs(n_points=4, interaction=interaction, lambda_0=0.8)
        v, e, e_norm, L, valid = block.output(s, s_star, Z, Z_star)
        assert valid and np.allclose(L, L_expected, rtol=1e-15, atol=0)
        assert np.array_equal(e, (s - s_star).ravel())
        assert e_norm == pytest.approx(np.linalg.norm(s - s_star), rel=1e-15)
        assert np.allclose(v, -0.8 * np.linalg.pinv(L_expected) @ e, rtol=1e-12, atol=1e-14)
    # without Z the current matrix takes the desired depths (constant-depth approximation)
    block = ibvs(connected=("s", "s_star", "Z_star"), n_points=4)
    _, _, _, L, _ = block.output(s, s_star, None, Z_star)
    assert np.allclose(L, paper_L(s, Z_star), rtol=1e-15, atol=0)
    # a flat row-major vector (a Mux's output) is the same as the n x 2 array
    flat = block.output(s.ravel(), s_star.ravel(), None, Z_star)
    assert np.array_equal(flat[0], block.output(s, s_star, None, Z_star)[0])


def test_closed_loop_error_decays_as_exp_minus_lambda_t():
    """L = L_e with true depths, a small initial error (the camera 3 mm and 0.2 deg off
    the desired pose), Ts = 1 ms: ||e(t)|| / ||e(0)|| = exp(-lambda t) within 1 %, to
    t = 3 / lambda."""
    lam, Ts = 1.5, 0.001
    block = ibvs(n_points=4, lambda_0=lam, Ts=Ts)
    s_star, Z_star = seen(CDMO)
    cMo = move_camera(CDMO, [0.5, -0.3, 0.4, 0.5, 0.3, -0.8], 0.004)
    first = None
    for k in range(int(3 / lam / Ts) + 1):
        s, Z = seen(cMo)
        v, _, e_norm, _, valid = block.output(s, s_star, Z, Z_star)
        assert valid
        first = e_norm if first is None else first
        if k % 250 == 0:
            assert e_norm / first == pytest.approx(math.exp(-lam * k * Ts), rel=0.01), k
        cMo = move_camera(cMo, v, Ts)
    assert e_norm / first == pytest.approx(math.exp(-3.0), rel=0.01)  # t = 2 s


def test_the_review_experiment_converges_to_the_desiredpose():
    """ViSP's four points from cMo (0.15, -0.1, 1, 10 deg, -10 deg, 50 deg) to cdMo
    (0, 0, 0.75), lambda = 1, Ts = 0.040 s: after 20 s the camera is at the desired pose
    (e(t) ~ exp(-t) once near it: 20 s leaves ~1e-9 of the start)."""
    block = ibvs(n_points=4, lambda_0=1.0)
    s_star, Z_star = seen(CDMO)
    cMo = CMO_START
    for _ in range(500):
        s, Z = seen(cMo)
        v, _, e_norm, _, _ = block.output(s, s_star, Z, Z_star)
        cMo = move_camera(cMo, v, 0.04)
    assert e_norm < 1e-6
    assert np.allclose(cMo, CDMO, atol=1e-5)


def test_adaptive_gain_values_and_slope():
    """vpAdaptiveGain(4, 0.4, 30): lambda(x) = 3.6 exp(-30 x / 3.6) + 0.4, by hand:
    lambda(0) = 4; lambda(0.1) = 3.6 exp(-0.8333...) + 0.4 = 3.6 * 0.434598 + 0.4
    = 1.964553; lambda(10) = 0.4 + 3.6 exp(-83.3) (~ 2e-36); the slope at 0 is
    -3.6 * 30 / 3.6 = -30."""
    block = ibvs(n_points=4, gain="adaptive", lambda_0=4.0, lambda_inf=0.4, slope_0=30.0)
    assert block.adaptive_gain(0.0) == 4.0
    assert block.adaptive_gain(0.1) == pytest.approx(1.964553, abs=1e-6)
    assert block.adaptive_gain(10.0) == pytest.approx(0.4, rel=1e-15)
    h = 1e-7
    assert (block.adaptive_gain(h) - block.adaptive_gain(0.0)) / h == pytest.approx(-30.0,
                                                                                   rel=1e-5)
    # the law evaluates it at x = ||L^+ e||_inf (vpServo: lambda(e1), e1 = J^+ e)
    rng = np.random.default_rng(5)
    s, s_star = rng.uniform(-0.3, 0.3, (4, 2)), rng.uniform(-0.3, 0.3, (4, 2))
    Z = rng.uniform(0.5, 2.0, 4)
    v, _, _, L, _ = block.output(s, s_star, Z, Z)
    e1 = np.linalg.pinv(L) @ (s - s_star).ravel()
    x = np.max(np.abs(e1))
    assert np.allclose(v, -(3.6 * math.exp(-30 * x / 3.6) + 0.4) * e1, rtol=1e-12, atol=1e-14)
    # equal gains: the constant gain (ViSP: a difference within DBL_EPSILON has no slope)
    flat = ibvs(n_points=4, gain="adaptive", lambda_0=0.4, lambda_inf=0.4, slope_0=30.0)
    assert flat.adaptive_gain(0.0) == flat.adaptive_gain(5.0) == 0.4


def test_eye_to_hand_is_the_opposite_twist_and_moving_the_target_by_it_converges():
    """The camera is still; v is the target's twist in the camera frame: the points move
    as P' = exp(Ts v) P (expressed in the camera frame), and the error decays."""
    in_hand = ibvs(n_points=4, lambda_0=1.0)
    to_hand = ibvs(n_points=4, lambda_0=1.0, configuration="eye_to_hand")
    s_star, Z_star = seen(CDMO)
    s, Z = seen(CMO_START)
    v_in = in_hand.output(s, s_star, Z, Z_star)[0]
    v_to = to_hand.output(s, s_star, Z, Z_star)[0]
    assert np.array_equal(v_to, -v_in) and np.any(v_in)
    cMo = CMO_START
    norms = []
    for _ in range(300):
        s, Z = seen(cMo)
        v, _, e_norm, _, _ = to_hand.output(s, s_star, Z, Z_star)
        norms.append(e_norm)
        cMo = exp_twist(np.asarray(v) * 0.04) @ cMo  # the target moves, seen from the camera
    assert norms[-1] < 1e-4 * norms[0]


def test_pan_tilt_dofs_give_the_least_squares_fit_of_minus_lambda_e():
    rng = np.random.default_rng(6)
    block = ibvs(n_points=4, dofs=[3, 4], lambda_0=2.0)
    for _ in range(10):
        s, s_star = rng.uniform(-0.3, 0.3, (4, 2)), rng.uniform(-0.3, 0.3, (4, 2))
        Z = rng.uniform(0.5, 2.0, 4)
        v, e, _, L, _ = block.output(s, s_star, Z, Z)
        assert v[[0, 1, 2, 5]].tolist() == [0.0] * 4 and np.all(v[[3, 4]] != 0)
        L_r = L[:, [3, 4]]
        fit, *_ = np.linalg.lstsq(L_r, -2.0 * e, rcond=None)  # an independent solver
        assert np.allclose(v[[3, 4]], fit, rtol=1e-12, atol=1e-14)
        # the residual is orthogonal to the columns: L_r v_r is -lambda e projected on them
        assert np.allclose(L_r.T @ (L_r @ v[[3, 4]] + 2.0 * e), 0.0, atol=1e-12)
    # dofs in another order: the same twist
    other = ibvs(n_points=4, dofs=[4, 3], lambda_0=2.0).output(s, s_star, Z, Z)[0]
    assert np.allclose(other, v, rtol=1e-14, atol=0)


def test_rank_deficient_sets_give_the_minimum_norm_twist():
    """One point: L is 2 x 6 of rank 2; three collinear points: 6 x 6 of rank 5. The twist
    is numpy's pinv with the same rcond (minimum norm, exact fit where possible)."""
    one = ibvs(n_points=1)
    v, e, _, L, valid = one.output([[0.1, -0.2]], [[0.0, 0.0]], [1.2], [1.0])
    assert valid and np.allclose(v, -np.linalg.pinv(L) @ e, rtol=1e-12, atol=1e-15)
    assert np.allclose(L @ v, -e, atol=1e-15)
    points = np.array([[-0.2, 0.1, 1.0], [0.3, -0.1, 1.5], [0.05, 0.0, 1.25]])  # midpoint
    s, Z = points[:, :2] / points[:, 2:], points[:, 2]
    s_star = s + [[0.01, 0.0], [0.0, -0.01], [0.02, 0.01]]
    three = ibvs(n_points=3)
    v, e, _, L, _ = three.output(s, s_star, Z, Z)
    sigma = np.linalg.svd(L, compute_uv=False)
    assert sigma[-1] < 1e-12 * sigma[0]
    assert np.allclose(v, -np.linalg.pinv(L, rcond=1e-6) @ e, rtol=1e-10, atol=1e-13)


def test_a_lost_point_zeroes_v_and_clears_valid():
    block = ibvs(n_points=4)
    s_star, Z_star = seen(CDMO)
    s, Z = seen(CMO_START)
    assert block.output(s, s_star, Z, Z_star)[4]
    for where in ("s", "Z", "Z_star"):
        args = {"s": s.copy(), "Z": Z.copy(), "Z_star": Z_star.copy()}
        args[where].flat[2] = np.nan
        v, e, e_norm, L, valid = block.output(args["s"], s_star, args["Z"], args["Z_star"])
        if where == "Z_star":  # the current L does not use the desired depths
            assert valid and np.any(v)
            continue
        assert valid is False and v.tolist() == [0.0] * 6
        assert np.isnan(L).any() and (math.isnan(e_norm) == (where == "s"))
    behind = Z.copy()
    behind[1] = -0.3  # a point behind the camera
    assert not block.output(s, s_star, behind, Z_star)[4]
    s_inf = s.copy()
    s_inf[0, 0] = np.inf
    v, *_, valid = block.output(s_inf, s_star, Z, Z_star)
    assert not valid and v.tolist() == [0.0] * 6


@pytest.mark.parametrize("params, param", [
    ({"n_points": 0}, "n_points"), ({"n_points": 33}, "n_points"),
    ({"dofs": [3, 3]}, "dofs"), ({"dofs": [6]}, "dofs"), ({"dofs": [1.5]}, "dofs"),
    ({"dofs": []}, "dofs"), ({"interaction": "both"}, "interaction"),
    ({"lambda_0": 0.0}, "lambda_0"), ({"rcond": 0.0}, "rcond"),
    ({"gain": "adaptive", "lambda_0": 0.5, "lambda_inf": 1.0}, "lambda_inf"),
    ({"configuration": "eye_on_hand"}, "configuration")])
def test_bad_parameters_name_the_parameter(params, param):
    with pytest.raises(GraphError) as info:
        ibvs(**params)
    assert info.value.param == param and info.value.hint


def test_missing_depths_and_wrong_sizes_are_errors():
    with pytest.raises(GraphError, match="desired depths") as info:
        ibvs(connected=("s", "s_star", "Z"), interaction="desired")
    assert info.value.param == "interaction" and "Z_star" in info.value.hint
    with pytest.raises(GraphError, match="no depth input"):
        ibvs(connected=("s", "s_star"))
    block = ibvs(n_points=4)
    with pytest.raises(GraphError, match="input 's' has 6 values") as info:
        block.output(np.zeros((3, 2)), np.zeros((4, 2)), np.ones(4), np.ones(4))
    assert info.value.param == "n_points" and "(4, 2)" in info.value.hint
