"""Block-level tests of the sim family: SyntheticStereo's geometry, motion, clutter,
noise, flicker, pan and rig imperfections, with expected values worked out by hand."""
import math

import cv2
import numpy as np
import pytest
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api import registry
from servolink.runtime.api.testing import make_block

F = 160 / math.tan(math.radians(30))  # 277.128 px: 320 px wide, 60 deg field of view
CX, CY = 159.5, 119.5
B = 0.0509
R = 0.02


def ball(pos, color="red", radius=R):
    return {"color": color, "radius_m": radius, "position_m": list(pos)}


def rig(Ts=0.1, pans=(), **params):
    block = make_block("SyntheticStereo", Ts=Ts, connected=list(pans), **params)
    block.start()
    return block


def frame(block, tick=0, pan_left=0.0, pan_right=0.0):
    block._clock.tick = tick
    return block.output(pan_left, pan_right)


def red_centroid(img):
    """Coverage-weighted centroid of a red ball (BGR 30, 30, 220) on plain grey 96."""
    img = img.astype(np.float64)
    w = np.clip((img[..., 2] - np.maximum(img[..., 0], img[..., 1])) / 190.0, 0.0, 1.0)
    vs, us = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    return np.array([(w * us).sum(), (w * vs).sum()]) / w.sum()


def ellipse_centre(c_cam, f=F, cx=CX, cy=CY, radius=R):
    """Silhouette centre of a sphere at camera coordinates (right, down, forward): the
    projection scaled by z^2 / (z^2 - R^2) about the principal point."""
    x, y, z = c_cam
    s = z * z / (z * z - radius * radius)
    return np.array([cx + f * s * x / z, cy + f * s * y / z])


def test_truth_equals_the_configured_positions_and_images_are_bgr_uint8():
    pos = [[0.75, 0.01, 0.019], [1.2, -0.1, 0.05]]
    block = rig(noise_std=0.0, objects=[ball(pos[0]), ball(pos[1], "green")])
    left, right, truth, visible = frame(block)
    assert truth.dtype == np.float64 and truth.tolist() == pos
    assert visible.tolist() == [True, True]
    for img in (left, right):
        assert img.dtype == np.uint8 and img.shape == (240, 320, 3)


def test_ball_lands_where_the_pinhole_model_says():
    # (0.75, 0.01, 0.019): left camera at y = +b/2: u_l = cx - f (0.01 - 0.02545) / 0.75,
    # v = cy - f 0.019 / 0.75, then the silhouette scaling s = x^2 / (x^2 - R^2).
    x, y, z = 0.75, 0.01, 0.019
    left, right, _t, _v = frame(rig(noise_std=0.0, objects=[ball((x, y, z))]))
    # camera coordinates (right, down, forward) = (-(y - y_c), -z, x)
    assert red_centroid(left) == pytest.approx(ellipse_centre((-(y - B / 2), -z, x)), abs=0.02)
    assert red_centroid(right) == pytest.approx(ellipse_centre((-(y + B / 2), -z, x)), abs=0.02)


def test_nearer_ball_hides_the_farther_one():
    # Green at 0.5 m straight ahead covers a red ball at 1.0 m behind it: no red is left.
    block = rig(noise_std=0.0, objects=[ball((1.0, 0, 0)), ball((0.5, 0, 0), "green", 0.03)])
    left, *_ = frame(block)
    img = left.astype(int)
    assert (img[..., 2] - np.maximum(img[..., 0], img[..., 1]) > 20).sum() == 0
    # ... and listed the other way round, the same.
    block = rig(noise_std=0.0, objects=[ball((0.5, 0, 0), "green", 0.03), ball((1.0, 0, 0))])
    assert np.array_equal(frame(block)[0], left)


def test_sine_trajectory_at_given_times():
    # y(t) = 0.1 sin(2 pi 0.5 t): t = 0, 0.5, 1.0, 1.5 s -> 0, 0.1, 0, -0.1
    traj = {"center_m": [1.0, 0.0, 0.02], "amplitude_m": [0.0, 0.1, 0.0], "frequency_hz": 0.5}
    block = rig(Ts=0.5, noise_std=0.0, objects=[{"color": "red", "radius_m": R,
                                                 "trajectory": traj}])
    ys = [frame(block, k)[2][0, 1] for k in range(4)]
    assert ys == pytest.approx([0.0, 0.1, 0.0, -0.1], abs=1e-12)
    assert frame(block, 1)[2][0] == pytest.approx([1.0, 0.1, 0.02])


def test_waypoint_trajectory_interpolates_holds_and_loops():
    pts = [[0.0, 1.0, 0.0, 0.0], [2.0, 1.0, 0.2, 0.0], [4.0, 2.0, 0.2, 0.0]]
    obj = {"color": "red", "radius_m": R, "trajectory": {"waypoints": pts}}
    block = rig(Ts=1.0, noise_std=0.0, objects=[obj])
    got = np.array([frame(block, k)[2][0] for k in (1, 3, 6)])
    # t = 1: halfway along the first leg; t = 3: halfway along the second; t = 6: held
    assert got == pytest.approx(np.array([[1.0, 0.1, 0.0], [1.5, 0.2, 0.0], [2.0, 0.2, 0.0]]))
    obj["trajectory"]["loop"] = True
    block = rig(Ts=1.0, noise_std=0.0, objects=[obj])
    assert frame(block, 5)[2][0].tolist() == pytest.approx([1.0, 0.1, 0.0])  # 5 mod 4 = 1


def red_mask(img):
    """The thesis's red threshold (Table 3.2): hue 0-10 or 170-180, S >= 100, V >= 70."""
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    return cv2.inRange(hsv, (0, 100, 70), (10, 255, 255)) | \
        cv2.inRange(hsv, (170, 100, 70), (180, 255, 255))


@pytest.mark.parametrize("seed", range(6))
def test_clutter_never_passes_the_red_threshold(seed):
    block = rig(Ts=1 / 30, pans=["pan_left", "pan_right"], background="clutter", seed=seed,
                objects=[], noise_std=2.0, blur_sigma_px=0.8,
                flicker={"amplitude": 0.15, "frequency_hz": 100})
    for tick, pan in enumerate((0.0, 0.7, -1.9, 3.0)):
        left, right, _t, _v = frame(block, tick, pan, pan + 0.01)
        assert red_mask(left).sum() == 0 and red_mask(right).sum() == 0
        assert left.std() > 10  # it is cluttered, not flat


def test_red_ball_on_clutter_passes_the_threshold():
    block = rig(background="clutter", objects=[ball((0.5, 0.0, 0.0))])
    left, *_ = frame(block)
    # radius f R / x = 11 px: about pi 11^2 = 380 px pass
    assert 300 < (red_mask(left) > 0).sum() < 450


def test_noise_statistics_on_a_flat_patch():
    # Plain grey 96, noise_std 4 DN: after rounding, std = sqrt(16 + 1/12) = 4.01 DN.
    block = rig(objects=[], noise_std=4.0)
    stds, means = [], []
    for k in range(4):
        left, right, _t, _v = frame(block, k)
        for img in (left, right):
            patch = img[20:220, 20:300].astype(float)
            stds.append(patch.std())
            means.append(patch.mean())
    assert np.mean(stds) == pytest.approx(4.01, rel=0.03)
    assert np.mean(means) == pytest.approx(96.0, abs=0.1)
    # frames differ (fresh noise), but the same seed repeats them
    assert not np.array_equal(frame(block, 0)[0], frame(block, 1)[0])
    assert np.array_equal(frame(block, 2)[0], frame(rig(objects=[], noise_std=4.0), 2)[0])


def test_flicker_changes_mean_brightness_as_specified():
    # g(t) = 1 + 0.2 sin(2 pi 10 t), Ts = 0.025 s: t = 0.025 -> 1.2, 0.05 -> 1.0,
    # 0.075 -> 0.8; the grey 96 background reads 115.2, 96, 76.8.
    block = rig(Ts=0.025, objects=[], noise_std=0.0,
                flicker={"amplitude": 0.2, "frequency_hz": 10, "banding": False})
    means = [frame(block, k)[0].astype(float).mean() for k in (1, 2, 3)]
    assert means == pytest.approx([115.2, 96.0, 76.8], abs=0.5)


def test_rolling_shutter_banding():
    # 100 Hz flicker, line time 0.1 ms: row v has g = 1 + 0.25 sin(2 pi 100 (t + 1e-4 v));
    # at t = 0: row 0 -> 1, row 25 -> 1.25, row 50 -> 1, row 75 -> 0.75 (x 96 DN).
    block = rig(objects=[], noise_std=0.0,
                flicker={"amplitude": 0.25, "frequency_hz": 100, "line_time_s": 1e-4})
    rows = frame(block, 0)[0][:, :, 1].astype(float).mean(axis=1)
    assert rows[[0, 25, 50, 75]] == pytest.approx([96.0, 120.0, 96.0, 72.0], abs=0.5)


def test_pan_turns_the_camera():
    # A ball at azimuth 10 deg from the left camera, 1 m away horizontally. Panning the
    # left camera by 10 deg puts it on the optical axis (u = cx); by 4 deg, at
    # u = cx - f tan(6 deg) scaled by the silhouette factor of its depth cos(6 deg) m.
    phi, dist = math.radians(10), 1.0
    pos = (dist * math.cos(phi), B / 2 + dist * math.sin(phi), 0.0)
    block = rig(pans=["pan_left", "pan_right"], noise_std=0.0, objects=[ball(pos)])
    left, right, _t, _v = frame(block, 0, phi, 0.0)
    assert red_centroid(left) == pytest.approx([CX, CY], abs=0.02)
    left, *_ = frame(block, 1, math.radians(4), 0.0)
    a = phi - math.radians(4)
    expect = ellipse_centre((-dist * math.sin(a), 0.0, dist * math.cos(a)))
    assert red_centroid(left) == pytest.approx(expect, abs=0.02)
    assert expect[0] == pytest.approx(CX - F * math.tan(a), abs=0.2)


def test_pan_moves_the_background_with_the_camera():
    # Turning left by 0.05 rad moves the scene right by about f tan(0.05) = 13.9 px.
    block = rig(pans=["pan_left", "pan_right"], background="clutter", objects=[],
                noise_std=0.0)
    still = frame(block, 0, 0.0)[0][100:140].astype(np.float32)
    turned = frame(block, 1, 0.05)[0][100:140].astype(np.float32)
    errs = [np.abs(turned[:, 140 + s:180 + s] - still[:, 140:180]).mean() for s in range(25)]
    assert int(np.argmin(errs)) == 14


def test_vertical_offset_shows_as_v_r_minus_v_l():
    block = rig(noise_std=0.0, objects=[ball((0.6, 0.0, 0.03))], vertical_offset_px=3.0)
    left, right, _t, _v = frame(block)
    assert red_centroid(right)[1] - red_centroid(left)[1] == pytest.approx(3.0, abs=0.02)


def test_focal_ratio_scales_the_right_image():
    # f_r = 1.1 f: the right ball's offsets from the principal point grow by 10 %.
    x, y, z = 0.6, 0.05, 0.03
    block = rig(noise_std=0.0, objects=[ball((x, y, z))], focal_ratio_right=1.1)
    right = frame(block)[1]
    expect = ellipse_centre((-(y + B / 2), -z, x), f=1.1 * F)
    assert red_centroid(right) == pytest.approx(expect, abs=0.02)


def test_roll_rotates_the_right_image_counter_clockwise():
    # A ball 50 px right of the principal point in the right image; roll 10 deg turns it
    # counter-clockwise on screen: (du, dv) = (50 cos 10, -50 sin 10) = (49.24, -8.68).
    x = 0.6
    du = 50.0
    y = -B / 2 - du * x / F  # u_r = cx - f (y + b/2) / x = cx + 50
    block = rig(noise_std=0.0, objects=[ball((x, y, 0.0))], roll_deg=10.0)
    s = x * x / (x * x - R * R)  # the silhouette scaling, unchanged by roll
    a = math.radians(10)
    got = red_centroid(frame(block)[1]) - [CX, CY]
    assert got == pytest.approx([s * du * math.cos(a), -s * du * math.sin(a)], abs=0.03)


def test_each_frame_is_a_fresh_array():
    block = rig(Ts=0.5, objects=[{"color": "red", "radius_m": R, "trajectory": {
        "center_m": [0.5, 0, 0], "amplitude_m": [0, 0.1, 0], "frequency_hz": 0.5}}])
    first = frame(block, 0)[0]
    kept = first.copy()
    frame(block, 1)
    assert np.array_equal(first, kept)


def test_ball_behind_the_camera_is_not_visible():
    block = rig(noise_std=0.0, objects=[ball((-1.0, 0, 0)), ball((1.0, 2.0, 0))])
    left, right, _t, visible = frame(block)
    assert visible.tolist() == [False, False]
    assert (left == 96).all() and (right == 96).all()


@pytest.mark.parametrize("objects, match", [
    ([{"color": "red", "position_m": [1, 0, 0]}], "'radius_m' is required"),
    ([{"color": "purple", "radius_m": 0.02, "position_m": [1, 0, 0]}], "purple"),
    ([{"color": [0, 0, 300], "radius_m": 0.02, "position_m": [1, 0, 0]}],
     "item 0: 'color': [0, 0, 300] is out of range"),
    ([{"radius_m": -1, "position_m": [1, 0, 0]}], r"'radius_m': -1.0 is out of range"),
    ([{"radius_m": 0.02, "position_m": [1, 0]}], "position_m"),
    ([{"radius_m": 0.02}], "exactly one of position_m and trajectory"),
    ([{"radius_m": 0.02, "positon_m": [1, 0, 0]}], "did you mean 'position_m'"),
    ([{"radius_m": 0.02, "trajectory": {"amplitude_m": 0.1}}], "center_m"),
    ([{"radius_m": 0.02, "trajectory": {"waypoints": [[1, 0, 0, 0], [0, 1, 0, 0]]}}],
     "increase"),
    ("a ball", "'a ball' is not a list of"),
])
def test_object_errors_name_the_parameter(objects, match):
    with pytest.raises(GraphError, match="objects") as info:
        make_block("SyntheticStereo", objects=objects)
    assert match in str(info.value) + str(info.value.hint)


def test_other_parameter_errors():
    with pytest.raises(GraphError, match="flicker.*unknown key 'amp'"):
        make_block("SyntheticStereo", flicker={"amp": 0.1})
    with pytest.raises(GraphError, match="flicker.*amplitude"):
        make_block("SyntheticStereo", flicker={"amplitude": 2})
    with pytest.raises(GraphError, match="frame_rate_hz"):
        make_block("SyntheticStereo", Ts=0.1, frame_rate_hz=30.0)
    make_block("SyntheticStereo", Ts=0.1, frame_rate_hz=10.0)
    with pytest.raises(GraphError, match="background"):
        make_block("SyntheticStereo", background="forest")


def test_datasheet():
    cls = registry.get("SyntheticStereo")
    doc = cls.doc()
    assert "type: SyntheticStereo" in doc and "baseline_m: 0.0509" in doc
    assert cls.family == "sim"


def test_windowed_blur_equals_blurring_the_whole_frame():
    # Blur is linear: the block blurs its cached background once and only a window around
    # the balls each frame; the result must be the whole composite blurred, then flickered.
    objs = [ball((0.3, 0.02, 0.01)), ball((0.8, -0.1, 0.05), "green"), ball((2.0, 0.3, -0.1))]
    fl = {"amplitude": 0.1, "frequency_hz": 100, "line_time_s": 1e-4}
    block = rig(background="clutter", objects=objs, noise_std=0.0, blur_sigma_px=1.3,
                flicker=fl)
    left, right, _t, _v = frame(block, 0)
    rows = np.arange(240) * 1e-4
    gain = (1 + 0.1 * np.sin(2 * math.pi * 100 * rows)).astype(np.float32)[:, None, None]
    for side, img in (("left", left), ("right", right)):
        whole = cv2.GaussianBlur(block.render_ideal(side), (0, 0), 1.3,
                                 borderType=cv2.BORDER_REPLICATE) * gain
        assert np.abs(img.astype(int) - cv2.convertScaleAbs(whole).astype(int)).max() <= 1
