"""SyntheticStereo's pan inputs as the vergence rig uses them: each camera turned on its own,
about the vertical through its optical centre, the pixels rendered from the turned camera.

Expected pixels come from a projection written here with numpy alone (camera axes built
from the pan angle, the sphere silhouette's centre scaled by Z^2 / (Z^2 - R^2)), not from
the block's camera()."""
import math

import numpy as np
import pytest
from servolink.runtime.api.testing import make_block

W, H, HFOV = 160, 120, 60.0
F = (W / 2) / math.tan(math.radians(HFOV / 2))  # 138.56 px
CX, CY = (W - 1) / 2, (H - 1) / 2
BASELINE = 0.12  # m, the vergence rig's L_c
RADIUS = 0.02
GREEN, GREY = np.array([40.0, 170.0, 40.0]), np.array([96.0, 96.0, 96.0])


def rig(objects):
    block = make_block("SyntheticStereo", Ts=0.05, connected=["pan_left", "pan_right"],
                       resolution=[W, H], hfov_deg=HFOV, baseline_m=BASELINE, noise_std=0.0,
                       objects=objects)
    block.start()
    return block


def centroid(img):
    """Coverage-weighted centroid: each pixel's coverage is where it lies between the grey
    background and the ball's flat green."""
    diff = GREEN - GREY
    cov = np.clip((img.astype(float) - GREY) @ diff / (diff @ diff), 0.0, 1.0)
    vs, us = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    return np.array([(cov * us).sum(), (cov * vs).sum()]) / cov.sum()


def hand_projection(point, camera_y, pan):
    """Silhouette centre (u, v) of a ball at rig point (x forward, y left, z up) in the
    camera at (0, camera_y, 0) turned by pan (rad, positive toward +y): the camera looks
    along (cos pan, sin pan, 0), its right is (sin pan, -cos pan, 0), its down (0, 0, -1)."""
    rel = np.asarray(point, float) - [0.0, camera_y, 0.0]
    forward = np.array([math.cos(pan), math.sin(pan), 0.0])
    right = np.array([math.sin(pan), -math.cos(pan), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    X, Y, Z = rel @ right, rel @ down, rel @ forward
    scale = Z / (Z * Z - RADIUS * RADIUS)  # centre of the cone's cut, not the projection
    return np.array([CX + F * X * scale, CY + F * Y * scale])


def frame(block, tick, pan_left, pan_right):
    block._clock.tick = tick
    left, right, _truth, visible = block.output(pan_left, pan_right)
    return left, right, visible


def test_panning_each_camera_toward_a_midline_ball_by_atan_centres_it():
    # Ball straight ahead of the rig's midpoint at Z = 0.8 m: from each camera it lies
    # atan((L_c / 2) / Z) = 4.29 deg off its axis, to the right of the left camera (pan
    # negative) and to the left of the right one (pan positive).
    Z = 0.8
    block = rig([{"color": "green", "radius_m": RADIUS, "position_m": [Z, 0.0, 0.0]}])
    turn = math.atan((BASELINE / 2) / Z)
    left, right, visible = frame(block, 0, -turn, turn)
    assert visible.tolist() == [True]
    assert centroid(left) == pytest.approx([CX, CY], abs=0.02)
    assert centroid(right) == pytest.approx([CX, CY], abs=0.02)
    # unpanned, each camera sees it off centre by about f tan(4.29 deg) = 10.4 px
    left0, right0, _ = frame(block, 1, 0.0, 0.0)
    assert centroid(left0)[0] - CX == pytest.approx(F * (BASELINE / 2) / Z, rel=0.01)
    assert CX - centroid(right0)[0] == pytest.approx(F * (BASELINE / 2) / Z, rel=0.01)


def test_independent_pans_render_where_the_hand_projection_says():
    # An off-midline, raised ball and two unrelated pans (one toward, one away from it).
    pos = [0.6, 0.05, 0.03]
    block = rig([{"color": "green", "radius_m": RADIUS, "position_m": pos}])
    pan_l, pan_r = math.radians(7.5), math.radians(-3.0)
    left, right, _ = frame(block, 0, pan_l, pan_r)
    assert centroid(left) == pytest.approx(hand_projection(pos, BASELINE / 2, pan_l),
                                           abs=0.03)
    assert centroid(right) == pytest.approx(hand_projection(pos, -BASELINE / 2, pan_r),
                                            abs=0.03)
    # the left camera turned past the ball's azimuth atan2(0.05 - 0.06, 0.6) = -0.95 deg,
    # so the ball moved right of centre in the left image by more than f tan(7.5 deg)
    assert centroid(left)[0] > CX + F * math.tan(math.radians(7.5))


def test_a_ball_turned_out_of_view_is_reported_not_visible():
    # 40 deg of pan moves a ball on the axis past the 30 deg half field of view.
    block = rig([{"color": "green", "radius_m": RADIUS, "position_m": [1.0, 0.06, 0.0]}])
    _l, _r, visible = frame(block, 0, math.radians(40), 0.0)
    assert visible.tolist() == [False]
