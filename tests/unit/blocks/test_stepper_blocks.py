"""The stepper ranging blocks (issue 15, seed 002): StepperPlant, TriangleRanging,
ReferenceStore and ObjectMatcher, each against values worked out by hand or by numpy
geometry independent of the block's own formula, with real OpenCV on drawn images."""
import math

import cv2
import numpy as np
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate

# -- StepperPlant ---------------------------------------------------------------------


def test_plant_moves_whole_steps_after_the_tick_that_commands_them():
    # By hand, step 0.9 deg, max 20 a tick; wanted = command + carry, rounded half up:
    # k0 0.4 -> 0 (carry 0.4)   k1 0.8 -> 1 (carry -0.2)   k2 0.2 -> 0 (carry 0.2)
    # k3 -2.8 -> -3 (carry 0.2) k4 30.2 -> 30, clipped to 20, the excess dropped.
    # The output at tick k is the position before tick k's command.
    plant = make_block("StepperPlant", step_deg=0.9, max_steps_per_tick=20)
    out = simulate(plant, [(0.4,), (0.4,), (0.4,), (-3.0,), (30.0,), (0.0,)])
    assert [position for _, position in out] == [0, 0, 1, 1, -2, 18]
    expected_pan_deg = [0.0, 0.0, -0.9, -0.9, 1.8, -16.2]  # -position * 0.9
    assert [math.degrees(pan) for pan, _ in out] == pytest.approx(expected_pan_deg)


def test_plant_steps_are_stepper_serials_one_tick_later():
    # StepperSerial (over loop://) reports the steps sent including this tick's; the
    # plant, where the motor stands at the start of the tick: the same numbers, shifted.
    commands = [(c,) for c in np.random.default_rng(3).uniform(-30, 30, 40)]
    serial = make_block("StepperSerial", port="loop://", max_steps_per_tick=20,
                        connected=["steps"])
    plant = make_block("StepperPlant", max_steps_per_tick=20)
    sent = [position for position, _ in simulate(serial, commands)]
    serial.stop()
    made = [position for _, position in simulate(plant, commands + [(0.0,)])]
    assert made[1:] == sent


def test_plant_pan_wraps_to_half_a_turn_and_two_motors_are_a_vector():
    plant = make_block("StepperPlant", motors=2, step_deg=0.9)
    # [201, -400] steps: 180.9 deg clockwise (pan -180.9 deg, wrapped to +179.1) and a
    # whole turn anticlockwise (pan 0)
    (_, (pan, position)) = simulate(plant, [([201, -400],), ([0, 0],)])
    assert position == [201, -400]
    assert np.degrees(pan) == pytest.approx([179.1, 0.0])
    with pytest.raises(GraphError, match="steps.*accepted: 2 finite numbers"):
        simulate(plant, [([1, 2, 3],)])


# -- TriangleRanging ------------------------------------------------------------------


def ranging(d1, d2, **params):
    return simulate(make_block("TriangleRanging", **params), [(d1, d2)])[0]


def test_triangle_by_hand():
    # D1 = D2 = 45, BC = 0.2: BF = 0.2 sin 45 = 0.14142, D3 = 90, AB = 0.14142,
    # AG = AB sin 45 = 0.1, GB = 0.1, GE = 0.1 - 0.1 = 0, AE = 0.1.
    assert ranging(45.0, 45.0, min_distance_m=0.0) == (pytest.approx(0.1), True)
    # D1 = 90, D2 = 45: BF = 0.14142, D3 = 45, AB = 0.2, AG = 0.2, GB = 0, GE = 0.1,
    # AE = sqrt(0.04 + 0.01) = 0.22361 (A 0.2 m straight ahead of the left camera).
    assert ranging(90.0, 45.0) == (pytest.approx(math.sqrt(0.05)), True)


def test_triangle_agrees_with_the_geometry_of_the_rig():
    # A anywhere in front of the rig (E at the origin, B at y = +0.1, C at y = -0.1):
    # the inner angles from atan2 (numpy), and AE the distance from E, hypot(x, y).
    rng = np.random.default_rng(7)
    for x, y in zip(rng.uniform(0.25, 3.0, 50), rng.uniform(-0.6, 0.6, 50)):
        d1 = 90.0 + np.degrees(np.arctan2(y - 0.1, x))
        d2 = 90.0 - np.degrees(np.arctan2(y + 0.1, x))
        distance, valid = ranging(d1, d2, min_distance_m=0.0)
        assert valid and distance == pytest.approx(math.hypot(x, y), rel=1e-9)


@pytest.mark.parametrize("d1, d2", [
    (90.0, 90.0),            # parallel lines of sight: they never meet
    (100.0, 85.0),           # they meet behind the cameras
    (89.99, 89.98),          # D3 = 0.03 deg < min_angle_deg: nearly parallel
    (-5.0, 60.0), (math.nan, 60.0), (60.0, math.inf),
    (45.0, 45.0),            # AE = 0.1 m, below the paper's 20 cm
])
def test_triangle_that_does_not_close_in_range_is_not_valid(d1, d2):
    distance, valid = ranging(d1, d2)
    assert valid is False and math.isnan(distance)


# -- ReferenceStore and ObjectMatcher ---------------------------------------------------

RED, GREEN, ORANGE = (30, 30, 220), (40, 170, 40), (20, 120, 235)


def scene(*discs, size=(160, 120)):
    """A grey frame with anti-aliased filled discs ((u, v), radius, bgr) drawn by OpenCV
    at 1/16 px (shift 4), so a centre need not be a whole pixel."""
    img = np.full((size[1], size[0], 3), 96, np.uint8)
    for (u, v), r, color in discs:
        cv2.circle(img, (round(u * 16), round(v * 16)), round(r * 16), color,
                   thickness=-1, lineType=cv2.LINE_AA, shift=4)
    return img


def stored(image, tmp_path=None, roi=(44, 54, 12, 12)):
    """ReferenceStore's (histogram, outline) of the object in roi."""
    params = {"roi": list(roi)}
    if tmp_path is not None:
        params["file"] = str(tmp_path / "object.npz")
    store = make_block("ReferenceStore", **params)
    (histogram, outline, ok), = simulate(store, [(image, True)])
    assert ok
    return histogram, outline


def match(image, reference, **params):
    """ObjectMatcher's (found, score, u, v, bbox, shape_distance) for a (histogram,
    outline) reference."""
    return simulate(make_block("ObjectMatcher", **params), [(image, *reference)])[0]


def test_matcher_finds_the_stored_object_at_its_centre_and_not_the_others():
    preview = scene(((50, 60), 15, RED))
    reference = stored(preview)
    # elsewhere, beside a green and an orange disc: the filled disc is symmetric about
    # its drawn centre, so its centroid is that centre, to the binary region's
    # quantisation (a few tenths of a pixel at the anti-aliased edge)
    frame = scene(((112.25, 70.5), 12, RED), ((40, 40), 14, GREEN), ((70, 90), 10, ORANGE))
    found, score, u, v, bbox, _ = match(frame, reference)
    assert found and score > 0.9
    assert (u, v) == (pytest.approx(112.25, abs=0.2), pytest.approx(70.5, abs=0.2))
    assert abs(bbox[2] - 24) <= 2 and bbox[0] < 112.25 < bbox[0] + bbox[2]


def test_matcher_without_the_object_finds_nothing():
    reference = stored(scene(((50, 60), 15, RED)))
    found, score, u, v, *_ = match(scene(((40, 40), 14, GREEN), ((90, 60), 14, ORANGE)),
                                   reference)
    # orange's hue (OpenCV 13) is two 6-unit bins from red's 0: nothing back-projects
    assert not found and score == 0.0 and math.isnan(u) and math.isnan(v)
    found, *_ = match(scene(((50, 60), 15, RED)), (np.zeros((30, 32), np.float32), None))
    assert not found  # no reference stored yet


def test_matcher_threshold_decides():
    reference = stored(scene(((50, 60), 15, RED)))
    # a red ring around a darker red middle (saturation 207 against 220: another of the
    # 32 saturation bins): the ring back-projects, the filled contour takes in the middle,
    # so its histogram has a second bin the reference lacks and the score is below 1
    frame = scene(((80, 60), 15, RED), ((80, 60), 8, (30, 30, 160)))
    found, score, *_ = match(frame, reference)
    assert found and 0.6 < score < 0.99
    assert match(frame, reference, threshold=score + 1e-6)[0] is False
    assert match(frame, reference, threshold=score - 1e-6)[0] is True
    # Bhattacharyya, scored 1 - distance: 1 for the same distribution (a plain red disc),
    # less for the ring
    plain = match(scene(((80, 60), 15, RED)), reference, metric="bhattacharyya")[1]
    ring = match(frame, reference, metric="bhattacharyya")[1]
    assert plain == pytest.approx(1.0, abs=1e-6) and 0.0 < ring < plain


def test_store_keeps_the_reference_in_its_file(tmp_path):
    first, outline = stored(scene(((50, 60), 15, RED)), tmp_path)
    later = make_block("ReferenceStore", file=str(tmp_path / "object.npz"))
    (histogram, kept, ok), = simulate(later, [(scene(), False)])  # no capture this run
    assert ok and np.array_equal(histogram, first) and np.array_equal(kept, outline)
    assert first.max() == 255.0 and first.shape == (30, 32)


def test_store_outlines_the_object_around_the_roi():
    # the red disc of radius 15 at (50, 60), beside a green one: its outline's area is
    # the disc's, pi 15^2 = 707 px^2, to the edge pixels' share (about 2 pi r / 2 = 47)
    _, outline = stored(scene(((50, 60), 15, RED), ((100, 60), 15, GREEN)))
    assert cv2.contourArea(outline) == pytest.approx(math.pi * 15 ** 2, abs=50)
    assert outline.min(axis=0).tolist() >= [34, 44] and \
        outline.max(axis=0).tolist() <= [66, 76]


def test_matcher_compares_the_shape_by_hu_moments():
    reference = stored(scene(((50, 60), 15, RED)))

    def square(u, v, half):
        img = scene()
        cv2.rectangle(img, (u - half, v - half), (u + half, v + half), RED, thickness=-1)
        return img

    # the same colours: a disc of another size is the object (I1 distance of discs: a
    # few thousandths); a square is 0.03 from a disc: the object under the default
    # shape_max 0.05, not under 0.025; a 2:1 ellipse (0.17) is not
    found, _, _, _, _, disc = match(scene(((110, 60), 10, RED)), reference)
    assert found and disc < 0.01
    found, score, u, _, _, to_square = match(square(110, 60, 12), reference)
    assert found and 0.025 < to_square < 0.05
    found, score, u, *_ = match(square(110, 60, 12), reference, shape_max=0.025)
    assert not found and score > 0.9 and math.isnan(u)
    ellipse = scene()
    cv2.ellipse(ellipse, (100, 60), (24, 12), 0, 0, 360, RED, thickness=-1)
    found, *_, to_ellipse = match(ellipse, reference)
    assert not found and to_ellipse > 0.1
    # below shape_min_area (150 px^2) the shape is not judged: a 2:1 ellipse of
    # pi 12 6 = 226 px^2 is refused, with the limit above its area it is found
    small = scene()
    cv2.ellipse(small, (100, 60), (12, 6), 0, 0, 360, RED, thickness=-1)
    assert not match(small, reference)[0]
    assert match(small, reference, shape_min_area=300)[0]
    # without an outline, colour alone decides
    assert match(square(110, 60, 12), (reference[0], None))[0]


def test_store_refuses_an_empty_or_misplaced_roi():
    with pytest.raises(GraphError, match="roi.*empty"):
        make_block("ReferenceStore", roi=[10, 10, 0, 5])
    with pytest.raises(GraphError, match="roi.*outside the 160 x 120 image"):
        simulate(make_block("ReferenceStore", roi=[150, 100, 20, 20]), [(scene(), True)])
    with pytest.raises(GraphError, match="no coloured pixel in roi"):
        simulate(make_block("ReferenceStore", roi=[0, 0, 10, 10]), [(scene(), True)])
