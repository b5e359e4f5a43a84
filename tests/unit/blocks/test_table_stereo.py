"""TableStereo, the simulated pick-and-place cell's two downward cameras (seed paper 004):
projection both ways, the paper's Table 1 disparities, exact edge coverage, top-face
centroids and extents, orientation under the half turn, side faces, lighting, noise and
errors. Expected values come from the pinhole formula with the numbers written out, from
Lambert's law written out, and from numpy/OpenCV measurements of the rendered images."""
import math

import cv2
import numpy as np
import pytest
from servolink.blocks.sim.table_stereo import box_geometry, paint_order, polygon_coverage
from servolink.runtime.api import registry
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block

# The defaults: 352 x 288, hfov 50 deg, the optical centres 982 mm above the table at
# Z = -249, i.e. at Z = 733, on either side of [400, 0] at +-234.6 / 2 along X.
F = 176.0 / math.tan(math.radians(25.0))  # 377.4332 px
CX, CY = 175.5, 143.5
LEFT = (517.3, 0.0, 733.0)
RIGHT = (282.7, 0.0, 733.0)
TABLE, OBJECT = 180.0, 40.0  # default table_color and object_color (grey)


def cameras(**params):
    block = make_block("TableStereo", Ts=0.1, **params)
    block.start()
    return block


def frame(block, objects, tick=0):
    block._clock.tick = tick
    return block.output(np.asarray(objects, dtype=float).reshape(-1, 8))


def box(x, y, z_top, height, length, width, yaw_deg=0.0, held=0.0):
    return [x, y, z_top, height, length, width, yaw_deg, held]


def coverage(img, table=TABLE, obj=OBJECT):
    """The object's coverage of each pixel of an unshaded (ambient 1) render: the image
    is table (1 - a) + object a in every channel."""
    return (table - np.asarray(img, dtype=np.float64)[..., 1]) / (table - obj)


def centroid(weight):
    vs, us = np.mgrid[0:weight.shape[0], 0:weight.shape[1]]
    return np.array([(weight * us).sum(), (weight * vs).sum()]) / weight.sum()


# -- geometry ---------------------------------------------------------------------------
def test_focal_length_and_camera_centres_from_the_defaults():
    block = cameras()
    assert block.focal_px == pytest.approx(377.4332, abs=1e-4)  # 176 / tan 25 deg
    assert block.principal_point == (CX, CY)
    assert block.camera_centre("left").tolist() == pytest.approx(LEFT)
    assert block.camera_centre("right").tolist() == pytest.approx(RIGHT)


def test_projection_of_known_points_by_the_pinhole_formula():
    # u = cx - f (X - X_c) / (Z_c - Z), v = cy + f (Y - Y_c) / (Z_c - Z)
    block = cameras()
    points = [[400.0, 0.0, -249.0], [500.0, 100.0, -149.0], [300.0, -50.0, 0.0]]
    left = [[175.5 - F * (400 - 517.3) / 982, 143.5],
            [175.5 - F * (500 - 517.3) / 882, 143.5 + F * 100 / 882],
            [175.5 - F * (300 - 517.3) / 733, 143.5 - F * 50 / 733]]
    right = [[175.5 - F * (400 - 282.7) / 982, 143.5],
             [175.5 - F * (500 - 282.7) / 882, 143.5 + F * 100 / 882],
             [175.5 - F * (300 - 282.7) / 733, 143.5 - F * 50 / 733]]
    assert block.project(points, "left") == pytest.approx(np.array(left), abs=1e-9)
    assert block.project(points, "right") == pytest.approx(np.array(right), abs=1e-9)
    # the first by hand: 175.5 + 377.4332 * 117.3 / 982 = 220.585
    assert block.project(points[0], "left")[0] == pytest.approx(220.585, abs=1e-3)
    # +u runs along robot -X, rows along +Y: X up 1 mm on the table moves u by -f / 982
    du = block.project([401.0, 0.0, -249.0])[0] - block.project([400.0, 0.0, -249.0])[0]
    assert du == pytest.approx(-F / 982)
    assert np.isnan(block.project([400.0, 0.0, 733.0])).all()  # in the camera's plane


def test_back_project_inverts_project_at_a_known_height():
    block = cameras()
    assert block.back_project([CX, CY], -249.0, "left").tolist() == pytest.approx(
        [517.3, 0.0, -249.0])
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0, 800, 20), rng.uniform(-300, 300, 20),
                           rng.uniform(-249, 0, 20)])
    for side in ("left", "right"):
        uv = block.project(pts, side)
        assert block.back_project(uv, pts[:, 2], side) == pytest.approx(pts, abs=1e-9)
    with pytest.raises(GraphError, match="not below the left camera"):
        block.back_project([CX, CY], 733.0)


def test_footprints_and_the_common_work_space_on_the_table():
    # The left image's outer edges (u = -0.5 .. 351.5) reach X = 517.3 -+ 176 * 982 / f
    # = 517.3 -+ 457.92; the right's 282.7 -+ 457.92; rows reach Y = -+144 * 982 / f.
    block = cameras()
    half_x, half_y = 176 * 982 / F, 144 * 982 / F
    left = block.footprint(-249.0, "left")
    assert left == pytest.approx(np.array([
        [517.3 + half_x, -half_y, -249], [517.3 - half_x, -half_y, -249],
        [517.3 - half_x, half_y, -249], [517.3 + half_x, half_y, -249]]))
    right = block.footprint(-249.0, "right")
    common_x = (right[:, 0].max() - left[:, 0].min())
    assert common_x == pytest.approx(2 * half_x - 234.6)  # 681.2 mm
    assert 2 * half_y == pytest.approx(749.3, abs=0.1)
    # that region, X 59.4 .. 740.6 and Y -374.7 .. 374.7, holds the SCARA's reach along
    # the X axis, 400 - 250 = 150 to 400 + 250 = 650 mm
    assert left[:, 0].min() < 150 and right[:, 0].max() > 650


# -- the paper's Table 1 ---------------------------------------------------------------
def test_table_1_disparities_by_the_formula():
    # f b / (982 - h): a top face 30 mm (Z = -219) and 114 mm (Z = -135) above the table
    assert F * 234.6 / (982 - 30) == pytest.approx(93.0, abs=0.05)
    assert F * 234.6 / (982 - 114) == pytest.approx(102.0, abs=0.05)
    block = cameras()
    for z, disparity in ((-219.0, 93.0), (-135.0, 102.0)):
        p = [400.0, 50.0, z]
        d = block.project(p, "left")[0] - block.project(p, "right")[0]
        assert d == pytest.approx(disparity, abs=0.05)


@pytest.mark.parametrize("height, disparity, z_robot", [(30.0, 93.0, -219.0),
                                                        (114.0, 102.0, -135.0)])
def test_table_1_disparities_measured_on_the_render(height, disparity, z_robot):
    # A 300 x 100 mm box at the rig's centre covers both cameras' nadirs (X 282.7 and
    # 517.3 inside 250 .. 550), so each camera sees its top face alone: the coverage
    # centroids' column difference is the top face's disparity.
    block = cameras(noise_std=0.0, ambient=1.0)
    left, right = block.render_ideal([box(400.0, 0.0, -249.0 + height, height, 300, 100)])
    d = centroid(coverage(left))[0] - centroid(coverage(right))[0]
    assert d == pytest.approx(disparity, abs=0.05)
    # ... which the paper's Eq. 9 turns into the height it calibrated for that object
    z = -1946.6 + 3640.9 * (1 - 103 / (103 + d))
    assert z == pytest.approx(z_robot, abs=0.5)


# -- exact coverage ------------------------------------------------------------------------
def test_polygon_coverage_is_the_exact_area_by_hand():
    half = polygon_coverage([[[0.0, -0.5], [0.5, -0.5], [0.5, 0.5], [0.0, 0.5]]], 0, 0, 1, 1)
    assert half[0, 0, 0] == pytest.approx(0.5, abs=1e-15)  # the right half of pixel (0, 0)
    corner = polygon_coverage([[[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5]]], 0, 0, 1, 1)
    assert corner[0, 0, 0] == pytest.approx(0.5, abs=1e-15)  # the diagonal halves it
    tiny = polygon_coverage([[[0.1, 0.1], [0.2, 0.1], [0.2, 0.3]]], 0, 0, 1, 1)
    assert tiny[0, 0, 0] == pytest.approx(0.1 * 0.2 / 2, abs=1e-15)
    # a square from u = 0.25 to 2.25 and v = -0.5 to 0.5: 0.25, 1, 0.75 in pixels 0, 1, 2
    strip = polygon_coverage([[[0.25, -0.5], [2.25, -0.5], [2.25, 0.5], [0.25, 0.5]]],
                             0, 0, 3, 1)
    assert strip[0, 0].tolist() == pytest.approx([0.25, 1.0, 0.75], abs=1e-15)


@pytest.mark.slow
def test_polygon_coverage_against_brute_force_sampling():
    # rotated rectangles, against 200 x 200 point samples per pixel (error <= ~1e-4) and
    # their total against L x W (exact)
    rng = np.random.default_rng(7)
    n = 200
    offsets = (np.arange(n) + 0.5) / n - 0.5
    grid = (np.arange(16)[:, None] + offsets).ravel()
    U, V = np.meshgrid(grid, grid)
    for _ in range(4):
        c = rng.uniform(6, 10, 2)
        length, width = rng.uniform(0.4, 8, 2)
        a = rng.uniform(0, math.pi)
        e1 = np.array([math.cos(a), math.sin(a)]) * length / 2
        e2 = np.array([-math.sin(a), math.cos(a)]) * width / 2
        poly = np.array([c - e1 - e2, c + e1 - e2, c + e1 + e2, c - e1 + e2])
        cov = polygon_coverage(poly[None], 0, 0, 16, 16)[0]
        q = np.stack([U - c[0], V - c[1]], axis=-1)
        inside = (np.abs(q @ e1) <= e1 @ e1) & (np.abs(q @ e2) <= e2 @ e2)
        sampled = inside.reshape(16, n, 16, n).mean(axis=(1, 3))
        assert np.abs(cov - sampled).max() < 3e-4
        assert cov.sum() == pytest.approx(length * width, abs=1e-12)
        # either orientation of the vertices gives the same coverage
        assert np.array_equal(polygon_coverage(poly[None, ::-1], 0, 0, 16, 16)[0], cov)


# -- top faces ------------------------------------------------------------------------------
def test_top_face_centroid_lands_on_the_projected_centre_sub_pixel():
    # An 80 x 50 mm box 30 mm tall whose footprint holds the left camera's nadir
    # (517.3, 0) sees no side face there: its image is the top face alone, parallel to the
    # image plane, so its centroid is the projection of the top face's centre. 80 mm at
    # 952 mm is 31.7 px, 50 mm 19.8 px. Moved in fractions of a pixel, it follows.
    block = cameras(noise_std=0.0, ambient=1.0)
    for dx, dy in ((0.0, 0.0), (0.61, -0.23), (1.07, 0.9), (-0.4, 1.7)):
        top = [531.7 + dx, 13.4 + dy, -219.0]
        left, _right = block.render_ideal([box(*top, 30, 80, 50, 25.0)])
        expected = block.project(top, "left")
        assert centroid(coverage(left)) == pytest.approx(expected, abs=0.01)
        # the same on the 8-bit output (rounding to whole DN: 0.5 / 140 of a pixel)
        uint8 = frame(block, [box(*top, 30, 80, 50, 25.0)])[0]
        assert centroid(coverage(uint8)) == pytest.approx(expected, abs=0.05)


def test_top_face_extents_are_the_projected_corners():
    # yaw 0: the top face's u extent runs from the projection of X + 40 to that of
    # X - 40 (f 80 / 952 = 31.72 px), its v extent f 50 / 952 = 19.82 px. A row's
    # coverage adds up to the width; the partly covered end pixels put the edges.
    block = cameras(noise_std=0.0, ambient=1.0)
    x, y = 520.0, -6.0
    left, _right = block.render_ideal([box(x, y, -219.0, 30, 80, 50)])
    a = coverage(left)
    u_lo = block.project([x + 40, y, -219.0])[0]
    u_hi = block.project([x - 40, y, -219.0])[0]
    v_lo = block.project([x, y - 25, -219.0])[1]
    v_hi = block.project([x, y + 25, -219.0])[1]
    assert u_hi - u_lo == pytest.approx(F * 80 / 952) and v_hi - v_lo == pytest.approx(
        F * 50 / 952)
    row, col = int(round((v_lo + v_hi) / 2)), int(round((u_lo + u_hi) / 2))
    assert a[row].sum() == pytest.approx(u_hi - u_lo, abs=2e-3)
    assert a[:, col].sum() == pytest.approx(v_hi - v_lo, abs=2e-3)
    first = int(np.argmax(a[row] > 1e-6))
    assert first + 0.5 - a[row, first] == pytest.approx(u_lo, abs=1e-3)
    last = int(np.nonzero(a[row] > 1e-6)[0][-1])
    assert last - 0.5 + a[row, last] == pytest.approx(u_hi, abs=1e-3)


@pytest.mark.parametrize("yaw", [0.0, 30.0, -50.0, 75.0, 90.0, -15.0])
def test_image_orientation_is_the_yaw_under_the_half_turn(yaw):
    # A robot direction phi is the image direction phi + 180 = phi (mod 180): a flat
    # 120 x 40 mm box under the left camera (top face only), thresholded by Otsu as the
    # graph would (dark objects on the lit table, shading and noise on), has its
    # second-moment axis at theta = yaw (ccw on screen, x = u, y = -v, so
    # theta = -atan2(2 mu11, mu20 - mu02) / 2 with OpenCV's v-down moments).
    block = cameras(noise_std=2.0)
    left, _right = frame(block, [box(520.3, 2.0, -244.0, 5, 120, 40, yaw)])
    grey = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY)
    _t, mask = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY_INV | cv2.THRESH_OTSU)
    m = cv2.moments(mask, binaryImage=True)
    theta = -0.5 * math.degrees(math.atan2(2 * m["mu11"], m["mu20"] - m["mu02"]))
    diff = (theta - yaw + 90.0) % 180.0 - 90.0
    assert abs(diff) < 0.5
    # the mask holds the box alone: its area is the top face's, f^2 120 x 40 / 977^2 =
    # 716.4 px, within a mask's whole pixels (at yaw 0: 46 x 15 of 46.35 x 15.45 px)
    assert m["m00"] == pytest.approx(F * F * 120 * 40 / 977 ** 2, rel=0.05)


# -- side faces and light ----------------------------------------------------------------
def lambert(points, normal, lights=((50.0, 0.0, 733.0), (750.0, 0.0, 733.0))):
    """sum_i 100 max(0, n.(L_i - p)) / |L_i - p|^3, the docstring's E, written out."""
    total = 0.0
    for light in lights:
        d = np.subtract(light, points)
        total += 100.0 * max(0.0, float(np.dot(normal, d))) / float(np.linalg.norm(d)) ** 3
    return total


E_REF = lambert((400.0, 0.0, -249.0), (0, 0, 1))  # the table below the rig's centre


def shade(e, ambient=0.35):
    return ambient + (1 - ambient) * e / E_REF


def test_the_camera_sees_the_side_facing_it_between_the_top_face_and_the_principal_point():
    # A 60 mm cube-ish box, 100 mm tall, at X = 317.3 (200 mm toward -X of the left
    # camera), Y = 0: in the left image (+u = -X) it lies right of the principal point.
    # Its top face (Z = -149, depth 882) spans u = 175.5 + f 170 / 882 .. 175.5 + f 230 /
    # 882 = 248.25 .. 273.92; its +X face (at X = 347.3, facing the camera at 517.3)
    # runs from its top edge (248.25) down to the table (depth 982: 175.5 + f 170 / 982 =
    # 240.84), on the principal point's side of the top face. The -X face looks away and
    # is not drawn: beyond the top face's far edge (273.92) is table. The +-Y faces are
    # edge-on (the camera is at Y = 0) and not drawn either.
    block = cameras(noise_std=0.0)
    objects = [box(317.3, 0.0, -149.0, 100, 60, 60)]
    left, _right = block.render_ideal(objects)
    bare, _ = block.render_ideal(np.zeros((0, 8)))
    near_top, far_top = 175.5 + F * 170 / 882, 175.5 + F * 230 / 882
    foot = 175.5 + F * 170 / 982
    assert (near_top, far_top, foot) == pytest.approx((248.25, 273.92, 240.84), abs=0.01)
    rows = slice(138, 150)  # |v - cy| < 11.5: inside the side face's v extent
    # the silhouette runs from the side face's foot to the top face's far edge: the
    # pixels it touches in every one of these rows are 241 .. 274
    darker = left[rows, :, 1] < bare[rows, :, 1] - 1e-3
    cols = np.nonzero(darker.all(axis=0))[0]
    assert (cols.min(), cols.max()) == (round(foot), round(far_top))
    assert len(cols) == cols.max() - cols.min() + 1
    # past the far edge: table, untouched
    assert np.array_equal(left[rows, 275:], bare[rows, 275:])
    # the side face's shade: lit by the lamp at X = 750 only (the one at X = 50 is behind
    # it), at its centre (347.3, 0, -199) with normal +X; the top face's by both lamps
    side = OBJECT * shade(lambert((347.3, 0.0, -199.0), (1, 0, 0)))
    top = OBJECT * shade(lambert((317.3, 0.0, -149.0), (0, 0, 1)))
    assert left[144, 244, 1] == pytest.approx(side, abs=1e-3)
    assert left[144, 261, 1] == pytest.approx(top, abs=1e-3)
    assert side < top  # top faces bright, sides darker


def test_the_right_camera_sees_the_other_side_of_the_same_box():
    # From the right camera (X = 282.7) the same box lies left of the principal point
    # (u = 175.5 - f 34.6 / 882 = 160.7) and the face it sees is the -X one at X = 287.3,
    # a sliver from u = 175.5 - f 4.6 / 982 = 173.73 (foot) to 175.5 - f 4.6 / 882 =
    # 173.53 (top edge): again between the top face and the principal point.
    block = cameras(noise_std=0.0)
    _left, right = block.render_ideal([box(317.3, 0.0, -149.0, 100, 60, 60)])
    _l, bare = block.render_ideal(np.zeros((0, 8)))
    top_edge, foot = 175.5 - F * 4.6 / 882, 175.5 - F * 4.6 / 982
    assert (top_edge, foot) == pytest.approx((173.53, 173.73), abs=0.01)
    # pixel 174 (173.5 .. 174.5) holds 0.03 px of top face and 0.2 px of side face
    side = OBJECT * shade(lambert((287.3, 0.0, -199.0), (-1, 0, 0)))
    top = OBJECT * shade(lambert((317.3, 0.0, -149.0), (0, 0, 1)))
    a_top, a_side = top_edge - 173.5, foot - top_edge
    expected = bare[143, 174, 1] * (1 - a_top - a_side) + top * a_top + side * a_side
    assert right[143, 174, 1] == pytest.approx(expected, abs=0.02)
    assert np.array_equal(right[143, 175:], bare[143, 175:])


def test_the_table_shows_the_lights_gradient():
    # The exposure is set on the table below the rig's centre (400, 0), left pixel
    # (220.585, 143.5): there it is table_color. The left image's corner pixel (0, 0)
    # sees the table at X = 517.3 + 175.5 982 / f, Y = -143.5 982 / f, farther from both
    # lamps and lit at a slant: shade 0.35 + 0.65 E / E_ref, E by Lambert's law.
    block = cameras(noise_std=0.0)
    left, right = block.render_ideal(np.zeros((0, 8)))
    assert left.dtype == np.float32 and left.shape == (288, 352, 3)
    corner = (517.3 + 175.5 * 982 / F, -143.5 * 982 / F, -249.0)
    assert left[0, 0, 0] == pytest.approx(TABLE * shade(lambert(corner, (0, 0, 1))),
                                          rel=1e-5)
    assert left[0, 0, 0] < 0.8 * TABLE
    # the pixel nearest the reference point is within the gradient of a third of a pixel
    assert left[143, 221, 0] == pytest.approx(TABLE, abs=0.1)
    # the rig is symmetric about X = 400: the right image is the left one mirrored
    assert right == pytest.approx(left[:, ::-1], abs=1e-3)


def test_ambient_1_switches_shading_off():
    block = cameras(noise_std=0.0, ambient=1.0)
    left, _right = block.render_ideal([box(300.0, 100.0, -149.0, 100, 60, 40, 20)])
    values = np.unique(left[..., 0])
    assert values[0] == pytest.approx(OBJECT) and values[-1] == pytest.approx(TABLE)


# -- boxes together -------------------------------------------------------------------
def test_a_held_box_hides_the_one_below_it_whatever_the_row_order():
    below = box(400.0, 0.0, -219.0, 30, 80, 40, 0.0)
    held = box(405.0, 5.0, -100.0, 40, 60, 60, 45.0, held=1.0)
    block = cameras(noise_std=0.0)
    one = block.render_ideal([below, held])
    other = block.render_ideal([held, below])
    assert np.array_equal(one[0], other[0]) and np.array_equal(one[1], other[1])
    # the held box's top face (Z = -100, normal up) is whole, at its own shade
    u, v = block.project([405.0, 5.0, -100.0], "left")
    top = OBJECT * shade(lambert((405.0, 5.0, -100.0), (0, 0, 1)))
    assert one[0][int(round(v)), int(round(u)), 0] == pytest.approx(top, abs=1e-3)
    # held = 1 draws like held = 0
    held[7] = 0.0
    assert np.array_equal(block.render_ideal([below, held])[0], one[0])


def test_paint_order_draws_the_box_on_the_cameras_side_of_a_separating_plane_last():
    camera = np.array(LEFT)
    table_box = box_geometry(np.array(box(400.0, 0.0, -219.0, 30, 80, 40)))
    held_box = box_geometry(np.array(box(410.0, 0.0, -150.0, 40, 60, 60, 45)))
    assert paint_order([held_box, table_box], camera) == [1, 0]
    assert paint_order([table_box, held_box], camera) == [0, 1]
    # Side by side on the table: the short box nearer the camera's nadir (X = 517.3)
    # and a tall one beyond it; by distance to the centres the tall one (centre 50 mm up)
    # would come last, but the plane X = 360 between them puts the camera on the short
    # box's side: it can hide the tall one's foot, so it is drawn last.
    tall = box_geometry(np.array(box(300.0, 0.0, -149.0, 100, 60, 60)))
    short = box_geometry(np.array(box(400.0, 0.0, -239.0, 10, 60, 60)))
    assert np.linalg.norm(tall[0].mean(axis=0) - camera) < np.linalg.norm(
        short[0].mean(axis=0) - camera)
    assert paint_order([short, tall], camera) == [1, 0]


# -- running --------------------------------------------------------------------------
def test_outputs_are_bgr_uint8_and_n_0_shows_the_table():
    block = cameras(noise_std=0.0)
    bare = block.render_ideal(np.zeros((0, 8)))
    for objects in (np.zeros((0, 8)), np.zeros(0), []):
        left, right = frame(block, objects)
        for img, clean in zip((left, right), bare):
            assert img.dtype == np.uint8 and img.shape == (288, 352, 3)
            assert np.array_equal(img, np.round(clean).astype(np.uint8))
    other = cameras(noise_std=0.0, resolution=[320, 240])
    assert frame(other, [])[0].shape == (240, 320, 3)


def test_noise_statistics_and_reproducibility():
    # Unshaded table (ambient 1): the clean image is 180 everywhere, so the output minus
    # 180 is the noise rounded to whole DN: mean 0, variance 3^2 + 1/12.
    block = cameras(noise_std=3.0, ambient=1.0, seed=5)
    left, right = frame(block, [], tick=0)
    for img in (left, right):
        noise = img.astype(np.float64) - TABLE
        assert abs(noise.mean()) < 0.05
        assert noise.std() == pytest.approx(math.sqrt(9 + 1 / 12), rel=0.02)
    assert not np.array_equal(left, right)
    later = frame(block, [], tick=1)
    assert not np.array_equal(later[0], left)
    again = frame(cameras(noise_std=3.0, ambient=1.0, seed=5), [], tick=0)
    assert np.array_equal(again[0], left) and np.array_equal(again[1], right)
    other_seed = frame(cameras(noise_std=3.0, ambient=1.0, seed=6), [], tick=0)
    assert not np.array_equal(other_seed[0], left)


def test_the_same_world_is_drawn_once_and_gets_fresh_noise():
    block = cameras(noise_std=2.0)
    objects = np.array([box(400.0, 0.0, -219.0, 30, 80, 40, 10)])
    first = frame(block, objects, tick=0)
    second = frame(block, objects.copy(), tick=1)  # equal values, another array
    assert block.renders == 1
    assert not np.array_equal(first[0], second[0])
    # the difference is noise only: the clean images agree to within the noise
    assert np.abs(first[0].astype(int) - second[0].astype(int)).mean() < 3.0
    moved = objects.copy()
    moved[0, 0] += 0.5
    frame(block, moved, tick=2)
    assert block.renders == 2
    quiet = cameras(noise_std=0.0)
    assert np.array_equal(frame(quiet, objects, 0)[0], frame(quiet, objects, 1)[0])


def test_a_box_moving_over_still_ones_draws_as_a_fresh_render_would():
    # the still boxes' layers are reused; the picture is the one a new block draws
    still = [box(400.0, 0.0, -219.0, 30, 80, 40, 10), box(300.0, -120.0, -199.0, 50, 60, 30)]
    block = cameras(noise_std=0.0)
    for step in range(3):
        held = box(380.0 + 7.3 * step, -30.0, -150.0, 40, 50, 50, 30, held=1.0)
        images = frame(block, still + [held], tick=step)
        fresh = frame(cameras(noise_std=0.0), still + [held])
        assert np.array_equal(images[0], fresh[0]) and np.array_equal(images[1], fresh[1])
    assert block.renders == 3


def test_noise_std_can_be_tuned_while_running():
    block = cameras(noise_std=0.0, ambient=1.0)
    assert np.array_equal(frame(block, [])[0], np.full((288, 352, 3), 180, np.uint8))
    block.noise_std = 4.0
    block.params_changed({"noise_std"})
    noise = frame(block, [], tick=1)[0].astype(np.float64) - TABLE
    assert noise.std() == pytest.approx(math.sqrt(16 + 1 / 12), rel=0.02)


# -- errors ---------------------------------------------------------------------------------
@pytest.mark.parametrize("params, where", [
    ({"hfov_deg": 0.0}, "hfov_deg"),
    ({"resolution": [4, 4]}, "resolution"),
    ({"camera_height_mm": 0.0}, "camera_height_mm"),
    ({"ambient": 1.5}, "ambient"),
    ({"table_color": [300, 0, 0]}, "table_color"),
    ({"lights": [{"position_mm": [0, 0, -300], "power_w": 100}]}, "lights"),
    ({"lights": [{"position_mm": [0, 0, 500], "power_w": 0}]}, "lights"),
    ({"lights": [{"position_mm": [0, 0]}]}, "lights"),
])
def test_bad_parameters_name_the_block_and_the_parameter(params, where):
    with pytest.raises(GraphError) as info:
        make_block("TableStereo", **params)
    assert info.value.param == where
    assert "test_tablestereo" in str(info.value) and where in str(info.value)
    assert info.value.hint


def test_no_lights_is_fine_without_shading():
    block = cameras(noise_std=0.0, ambient=1.0, lights=[])
    assert frame(block, [])[0].min() == 180


@pytest.mark.parametrize("objects, match", [
    (np.zeros((2, 7)), "shape"),
    ([box(400, 0, -219, 0, 80, 40)], "row 0 has height, length, width 0, 80, 40"),
    ([box(400, 0, -219, 30, 80, 40), box(400, 0, -219, 30, -1, 40)], "row 1"),
    ([box(400, 0, float("nan"), 30, 80, 40)], "not finite"),
    ([box(400, 0, 733, 30, 80, 40)], "not below the cameras"),
])
def test_bad_objects_name_the_block_and_the_input(objects, match):
    block = cameras()
    block._clock.tick = 0
    with pytest.raises(GraphError, match=match) as info:
        block.output(np.asarray(objects, dtype=float))
    assert "test_tablestereo" in str(info.value) and "objects" in str(info.value)
    assert "[X, Y, Z_top, height, length, width, yaw_deg, held]" in str(info.value) or \
        "below the cameras" in str(info.value)


def test_registered_in_the_sim_family():
    cls = registry.get("TableStereo")
    assert cls.family == "sim"
    assert [p.name for p in cls.outputs] == ["left", "right"]
    assert [p.name for p in cls.inputs] == ["objects"]
