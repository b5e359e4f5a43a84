"""The vision blocks of the SCARA pick and place (issue 17, seed paper 004): Threshold,
WorkspaceMask, and BlobAnalysis's extent centroids and contour angles.

Expected values are worked out without the code under test: by hand (small masks written
out as text), by numpy re-implementations of the stated rules (Otsu's between-class
variance by brute force over every level, box means from cumulative sums, Gaussian means
in float64, point-in-polygon by the crossing rule), or from the drawn masks themselves
(extreme pixel indices). Rectangles for the angles are drawn by the exact centre rule in
numpy, so that the pixel quantisation the tolerance is derived from is known.
"""
import math

import cv2
import numpy as np
import pytest
from servolink.runtime.api import registry
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate


def run(block, *inputs):
    return simulate(block, [inputs])[0]


def grid(text):
    """A 0/255 mask from rows of '.' and '#'."""
    rows = [r.strip() for r in text.strip().splitlines()]
    return np.array([[255 if c == "#" else 0 for c in r] for r in rows], np.uint8)


def test_registered_in_the_vision_family():
    for name in ("Threshold", "WorkspaceMask"):
        cls = registry.get(name)
        assert cls.family == "vision" and f"type: {name}" in cls.doc()


# -- Threshold ----------------------------------------------------------------------------
def test_fixed_level_boundary_dark_is_at_or_below_bright_is_above():
    image = np.array([[0, 99, 100, 101, 255]], np.uint8)
    mask, level = run(make_block("Threshold", level=100), image)  # objects: dark
    assert mask.tolist() == [[255, 255, 255, 0, 0]] and level == 100.0
    mask, _ = run(make_block("Threshold", level=100, objects="bright"), image)
    assert mask.tolist() == [[0, 0, 0, 255, 255]]
    # the ends of the range: level 255 leaves nothing bright, level 0 only 0 dark
    assert run(make_block("Threshold", level=255, objects="bright"), image)[0].max() == 0
    assert run(make_block("Threshold", level=0), image)[0].tolist() == [[255, 0, 0, 0, 0]]


def otsu_by_brute_force(image):
    """Every level t: the between-class variance q0 q1 (m0 - m1)^2 of image <= t and
    image > t; the first t of the maximum, and the runner-up's variance."""
    values = image.ravel().astype(float)
    scores = []
    for t in range(256):
        low, high = values[values <= t], values[values > t]
        if low.size == 0 or high.size == 0:
            scores.append(-1.0)
            continue
        q0, q1 = low.size / values.size, high.size / values.size
        scores.append(q0 * q1 * (low.mean() - high.mean()) ** 2)
    scores = np.array(scores)
    best = int(np.argmax(scores))
    return best, scores[best], np.max(np.delete(scores, best))


def test_otsu_level_is_the_brute_force_maximum_of_between_class_variance():
    rng = np.random.default_rng(4)
    dark = rng.normal(60, 12, 3000)  # objects
    light = rng.normal(170, 20, 7000)  # background
    image = np.clip(np.round(np.concatenate([dark, light])), 0, 255).astype(np.uint8)
    image = image.reshape(100, 100)
    t, best, runner_up = otsu_by_brute_force(image)
    assert best - runner_up > 1e-6 * best  # a unique maximum: no tie for OpenCV to break
    mask, level = run(make_block("Threshold", method="otsu"), image)
    assert level == t
    assert (image == t).any()  # the boundary level is present, and counts as dark object
    np.testing.assert_array_equal(mask, np.where(image <= t, 255, 0))
    mask, level = run(make_block("Threshold", method="otsu", objects="bright"), image)
    np.testing.assert_array_equal(mask, np.where(image > t, 255, 0))


def box_mean(image, k):
    """The k x k mean with replicated borders, rounded to an integer: from cumulative
    sums (an odd k * k never ties at .5)."""
    r = k // 2
    padded = np.pad(image.astype(np.int64), r, mode="edge")
    c = np.zeros((padded.shape[0] + 1, padded.shape[1] + 1), np.int64)
    c[1:, 1:] = padded.cumsum(0).cumsum(1)
    h, w = image.shape
    total = c[k:k + h, k:k + w] - c[:h, k:k + w] - c[k:k + h, :w] + c[:h, :w]
    return np.floor(total / (k * k) + 0.5)


def textured(seed=5, shape=(40, 50)):
    noise = np.random.default_rng(seed).integers(0, 256, shape).astype(np.uint8)
    return cv2.GaussianBlur(noise, (5, 5), 0)  # neighbours related, so equalities occur


@pytest.mark.parametrize("block_px, offset", [(3, 0), (11, 5), (31, -3)])
def test_adaptive_mean_against_cumulative_sums_boundary_included(block_px, offset):
    image = textured()
    local = box_mean(image, block_px) - offset
    assert (image == local).any()  # pixels right at their local level exist
    params = dict(method="adaptive", block_px=block_px, offset=offset)
    mask, level = run(make_block("Threshold", **params), image)
    assert math.isnan(level)
    np.testing.assert_array_equal(mask, np.where(image <= local, 255, 0))
    mask, _ = run(make_block("Threshold", objects="bright", **params), image)
    np.testing.assert_array_equal(mask, np.where(image > local, 255, 0))


@pytest.mark.parametrize("block_px", [11, 31])
def test_adaptive_gaussian_against_a_float64_weighted_mean(block_px):
    """The weights exp(-x^2 / 2 s^2), s = 0.3 ((k - 1) / 2 - 1) + 0.8, normalised; OpenCV
    rounds the mean in 8-bit fixed point, so a pixel may differ only where the exact mean
    is within 0.16 of a half (measured at most 0.148)."""
    image = textured(seed=6)
    s = 0.3 * ((block_px - 1) / 2 - 1) + 0.8
    x = np.arange(block_px) - (block_px - 1) / 2
    g = np.exp(-x * x / (2 * s * s))
    g /= g.sum()
    r, (h, w) = block_px // 2, image.shape
    padded = np.pad(image.astype(float), r, mode="edge")
    rows = sum(g[i] * padded[:, i:i + w] for i in range(block_px))
    mean = sum(g[i] * rows[i:i + h, :] for i in range(block_px))
    near_half = np.abs(mean - np.floor(mean) - 0.5) < 0.16
    expected = np.where(image <= np.floor(mean + 0.5) - 4, 255, 0)
    mask, _ = run(make_block("Threshold", method="adaptive", adaptive_method="gaussian",
                             block_px=block_px, offset=4), image)
    differ = mask != expected
    assert not (differ & ~near_half).any()
    assert differ.sum() < 0.02 * image.size  # and few of those near a half do


def test_threshold_refuses_colour_and_even_blocks_and_reuses_its_buffer():
    colour = np.zeros((4, 5, 3), np.uint8)
    with pytest.raises(GraphError) as err:
        run(make_block("Threshold"), colour)
    assert "test_threshold" in str(err.value) and "(4, 5, 3)" in str(err.value)
    assert "ColorConvert" in err.value.hint and "BGR2GRAY" in err.value.hint
    with pytest.raises(GraphError, match="grey image"):
        run(make_block("Threshold"), np.zeros((4, 5), np.float32))
    with pytest.raises(GraphError, match="parameter 'block_px'") as err:
        make_block("Threshold", method="adaptive", block_px=10)
    assert "odd" in err.value.hint
    block = make_block("Threshold")
    block.start()
    first = block.output(np.zeros((3, 3), np.uint8))[0]
    second = block.output(np.full((3, 3), 200, np.uint8))[0]
    assert second is first and second.tolist() == [[0] * 3] * 3


# -- WorkspaceMask ------------------------------------------------------------------------
def workspace(polygon, shape, **params):
    """The kept pixels (True) of an all-white image of the shape, fill 0."""
    out = run(make_block("WorkspaceMask", polygon=polygon, fill=0, **params),
              np.full(shape, 255, np.uint8))
    return out > 0


def test_square_keeps_its_outline_pixels():
    kept = workspace([[2, 1], [6, 1], [6, 4], [2, 4]], (6, 8))
    assert kept.astype(np.uint8).tolist() == (grid("""
        ........
        ..#####.
        ..#####.
        ..#####.
        ..#####.
        ........""") > 0).astype(np.uint8).tolist()


def test_triangle_inclusion_is_the_pixel_centre_rule_not_fill_polys():
    # hypotenuse from (9, 0) to (0, 4): inside or on is 4 u + 9 v <= 36, so row v keeps
    # u <= (36 - 9 v) / 4: 9, 6.75, 4.5, 2.25, 0
    expected = grid("""
        ##########
        #######...
        #####.....
        ###.......
        #.........""") > 0
    triangle = [[0, 0], [9, 0], [0, 4]]
    np.testing.assert_array_equal(workspace(triangle, (5, 10)), expected)
    # cv2.fillPoly alone sets one more pixel in rows 1-4, centres outside the edge
    raw = np.zeros((5, 10), np.uint8)
    cv2.fillPoly(raw, [np.array(triangle, np.int32)], 255)
    assert [int(n) for n in ((raw > 0) & ~expected).sum(axis=1)] == [0, 1, 1, 1, 1]
    # a right triangle whose hypotenuse passes through pixel centres: u + v <= 8 kept
    v, u = np.mgrid[0:9, 0:9]
    np.testing.assert_array_equal(workspace([[1, 1], [7, 1], [1, 7]], (9, 9)),
                                  (u >= 1) & (v >= 1) & (u + v <= 8))


def crossing_rule(polygon, shape):
    """Inside (even-odd crossings of a ray to -u) or on an edge, in float64."""
    v, u = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    inside = np.zeros(shape, bool)
    on = np.zeros(shape, bool)
    for (x0, y0), (x1, y1) in zip(polygon, np.roll(polygon, -1, axis=0)):
        length2 = (x1 - x0) ** 2 + (y1 - y0) ** 2
        if length2 == 0:
            continue
        cross = (x1 - x0) * (v - y0) - (y1 - y0) * (u - x0)
        along = (u - x0) * (x1 - x0) + (v - y0) * (y1 - y0)
        on |= (np.abs(cross) < 1e-9) & (along >= 0) & (along <= length2)
        if y0 != y1:
            spans = (y0 > v) != (y1 > v)
            inside ^= spans & (u < x0 + (v - y0) * (x1 - x0) / (y1 - y0))
    return inside | on


def test_random_star_polygons_follow_the_crossing_rule_inside_and_beyond_the_image():
    rng = np.random.default_rng(11)
    for trial in range(150):
        n = int(rng.integers(3, 9))
        angles = np.sort(rng.random(n) * 2 * np.pi)
        radii = rng.uniform(2, 45, n)
        centre = rng.uniform(10, 40, 2)
        polygon = np.c_[centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)]
        polygon = np.round(polygon * (4 if trial % 2 else 1)) / (4 if trial % 2 else 1)
        if not crossing_rule(polygon, (50, 50)).any():
            continue  # the block warns and fills everything: tested below
        np.testing.assert_array_equal(workspace(polygon.tolist(), (50, 50)),
                                      crossing_rule(polygon, (50, 50)), err_msg=str(polygon))


def test_fill_colours_tuning_and_errors(capsys):
    image = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)
    kept = image.copy()
    block = make_block("WorkspaceMask", polygon=[[1, 1], [3, 1], [3, 2], [1, 2]],
                       fill=[10, 20, 30])
    block.start()
    out = block.output(image)
    np.testing.assert_array_equal(image, kept)  # the input is untouched
    np.testing.assert_array_equal(out[1:3, 1:4], image[1:3, 1:4])
    assert out[0, 0].tolist() == [10, 20, 30] and out[3, 5].tolist() == [10, 20, 30]
    assert (out[1:3, 1:4] != [10, 20, 30]).any()
    assert block.output(image) is out  # the buffer is reused
    # tuning the polygon moves the work space: the old one is filled again
    values = block.changed({"polygon": [[4, 0], [5, 0], [5, 3], [4, 3]]})
    for name, value in values.items():  # as a tuning commit does (runtime/build/model.py)
        setattr(block, name, value)
    block.params_changed(set(values))
    out = block.output(image)
    np.testing.assert_array_equal(out[:, 4:6], image[:, 4:6])
    assert (out[:, :4] == [10, 20, 30]).all()
    # one grey level fills every channel of a colour image
    grey = make_block("WorkspaceMask", polygon=[[1, 1], [3, 1], [3, 2]])
    assert run(grey, image)[0, 0].tolist() == [255, 255, 255]
    with pytest.raises(GraphError, match="parameter 'fill'"):
        run(make_block("WorkspaceMask", polygon=[[1, 1], [3, 1], [3, 2]], fill=[1, 2, 3]),
            np.zeros((4, 6), np.uint8))
    with pytest.raises(GraphError, match="parameter 'polygon'") as err:
        make_block("WorkspaceMask", polygon=[])
    assert "no vertex is not a polygon" in str(err.value) and "three" in err.value.hint
    with pytest.raises(GraphError, match="parameter 'polygon'"):
        make_block("WorkspaceMask", polygon=[[0, 0], [5, 5]])
    with pytest.raises(GraphError, match="parameter 'polygon'"):
        make_block("WorkspaceMask")  # required
    with pytest.raises(GraphError, match="parameter 'fill'"):
        make_block("WorkspaceMask", polygon=[[1, 1], [3, 1], [3, 2]], fill=[1, 2])
    capsys.readouterr()
    assert not workspace([[20, 20], [30, 20], [30, 30]], (5, 5)).any()
    assert "holds no pixel" in capsys.readouterr().err


# -- BlobAnalysis: extent centroids -------------------------------------------------------
def fill_poly_rectangle(mask, centre, length, width, angle_deg):
    """A rotated rectangle drawn with cv2.fillPoly at 1/256 px (its long side at
    angle_deg counter-clockwise as seen)."""
    a = math.radians(angle_deg)
    along, across = np.array([math.cos(a), -math.sin(a)]), np.array([math.sin(a), math.cos(a)])
    corners = [np.asarray(centre) + s * length / 2 * along + t * width / 2 * across
               for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    cv2.fillPoly(mask, [np.round(np.array(corners) * 256).astype(np.int32)], 255, shift=8)


@pytest.mark.parametrize("method", ["contours", "labels"])
def test_extent_centroids_of_rotated_rectangles_are_their_extreme_pixels_mid_points(method):
    rng = np.random.default_rng(2)
    mask = np.zeros((120, 160), np.uint8)
    placed = []
    for i, angle in enumerate((0, 17, 45, 72, 90, 133)):
        centre = (25 + 50 * (i % 3) + rng.random(), 30 + 60 * (i // 3) + rng.random())
        one = np.zeros_like(mask)
        fill_poly_rectangle(one, centre, 34, 13, angle)
        v, u = np.nonzero(one)
        first = np.nonzero(one.T)  # column-major scan: (column, row) of the first pixel
        placed.append(((int(first[0][0]), int(first[1][0])),
                       [(u.min() + u.max()) / 2, (v.min() + v.max()) / 2]))
        mask |= one
    blobs = make_block("BlobAnalysis", connected=("mask",), centroids="extent", method=method)
    count, centroids, areas, boxes = run(blobs, mask, None)[:4]
    assert count == 6
    np.testing.assert_array_equal(centroids, [c for _first, c in sorted(placed)])
    np.testing.assert_array_equal(centroids, boxes[:, :2] + (boxes[:, 2:] - 1) / 2)
    assert areas.sum() == np.count_nonzero(mask)  # areas stay the binary pixel counts


# -- BlobAnalysis: contour angles ---------------------------------------------------------
def test_contour_angle_by_hand_and_ties_take_opencvs_first_point():
    # 7 x 3 bar, extent centre (5, 3); nearest boundary centres (5, 2) and (5, 4), both at
    # 1 px; OpenCV's contour starts at the top-left pixel and runs down the left side, so
    # (5, 4) is met first: offset (0, +1), y = -v: atan2(-1, 0) = -90, folded to +90
    bar = grid("""
        ...........
        ...........
        ..#######..
        ..#######..
        ..#######..
        ...........""")
    blobs = make_block("BlobAnalysis", connected=("mask",), centroids="extent",
                       contour_angles=True)
    out = run(blobs, bar, None)
    assert out[1].tolist() == [[5.0, 3.0]] and out[8].tolist() == [90.0]
    # 3 x 7 bar, centre (2, 3): (1, 3) first (left side), offset (-1, 0): 180 -> 0
    assert run(blobs, np.ascontiguousarray(bar[:, 1:7].T), None)[8].tolist() == [0.0]
    # off: NaN per blob, nothing computed; no blobs: empty
    plain = run(make_block("BlobAnalysis", connected=("mask",)), bar, None)
    assert plain[8].shape == (1,) and np.isnan(plain[8]).all()
    assert run(blobs, np.zeros((4, 4), np.uint8), None)[8].shape == (0,)


def exact_rectangle(shape, centre, length, width, angle_deg):
    """Pixels whose centres are inside or on the rectangle (long side at angle_deg)."""
    a = math.radians(angle_deg)
    v, u = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    du, dv = u - centre[0], v - centre[1]
    along = du * math.cos(a) - dv * math.sin(a)
    across = du * math.sin(a) + dv * math.cos(a)
    inside = (np.abs(along) <= length / 2) & (np.abs(across) <= width / 2)
    return inside.astype(np.uint8) * 255


def fold(angle):
    """Into (-90, 90]."""
    angle = (angle + 90.0) % 180.0 - 90.0
    return 90.0 if angle == -90.0 else angle


def nearest_point_bound(width, angle_deg):
    """How far (deg) the nearest boundary pixel's direction can be from the short axis.

    With the exact centre rule a boundary pixel (a 4-neighbour outside) lies at depth
    t in [0, d) inside a long side, d = max(|cos a|, |sin a|); the extent centre is within
    0.5 px of the true centre per axis, so it is n >= width / 2 - e from the nearer long
    side, e = (|cos a| + |sin a|) / 2. Some boundary pixel lies within s0 = sqrt(2) / 2
    of the perpendicular's foot (its neighbours along the edge are at most sqrt(2) apart),
    at squared distance <= n^2 + s0^2; the nearest one, at depth < d, then has
    (n - d)^2 + s^2 <= n^2 + s0^2: |s| <= sqrt(2 n d - d^2 + s0^2) along the edge, seen at
    atan(|s| / (n - d)) or less off the perpendicular, which is the short axis whatever
    the centre's error. (The far side gives a smaller bound; the short sides are much
    further away for these sizes.)
    """
    c, s = abs(math.cos(math.radians(angle_deg))), abs(math.sin(math.radians(angle_deg)))
    d, n = max(c, s), width / 2 - (c + s) / 2
    return math.degrees(math.atan(math.sqrt(2 * n * d - d * d + 0.5) / (n - d)))


@pytest.mark.parametrize("length, width", [(30, 12), (60, 24)])
def test_contour_angles_point_along_the_short_axis_of_rotated_rectangles(length, width):
    rng = np.random.default_rng(length)
    blobs = make_block("BlobAnalysis", connected=("mask",), centroids="extent",
                       contour_angles=True)
    errors = []
    for angle in range(0, 180, 10):
        for _ in range(3):  # sub-pixel placements
            centre = (60 + rng.random(), 50 + rng.random())
            mask = exact_rectangle((100, 120), centre, length, width, angle)
            out = run(blobs, mask, None)
            assert out[0] == 1
            error = abs(fold(out[8][0] - (angle + 90)))
            assert error <= nearest_point_bound(width, angle), (angle, centre, out[8][0])
            # the moments' orientation is the long axis, to 1 deg
            assert abs(fold(math.degrees(out[7][0]) - angle)) <= 1.0, (angle, out[7][0])
            errors.append(error)
    # the bound is the worst case; typical errors are well inside it
    assert np.sqrt(np.mean(np.square(errors))) < 0.5 * nearest_point_bound(width, 45)


def test_contour_angles_on_the_label_path_and_other_centroids_agree():
    mask = exact_rectangle((80, 90), (40.3, 38.6), 40, 16, 30)
    for method in ("contours", "labels"):
        for centroids in ("binary", "extent"):
            out = run(make_block("BlobAnalysis", connected=("mask",), method=method,
                                 centroids=centroids, contour_angles=True), mask, None)
            assert abs(fold(out[8][0] - 120)) <= nearest_point_bound(16, 30)


# -- BlobAnalysis: the paper's tags, column-major -----------------------------------------
@pytest.mark.parametrize("method", ["contours", "labels"])
def test_tags_run_left_to_right_then_top_to_bottom_as_matlabs_bwlabel(method):
    """The paper tags objects "from left to right and up to down", MATLAB's bwlabel order:
    the first pixel met scanning down the columns, left to right. Seven squares and bars,
    (u range, v range), ordered by hand: by first column, then by first row in it."""
    objects = {"A": ((5, 12), (40, 47)), "B": ((5, 12), (5, 12)), "C": ((20, 27), (20, 27)),
               "D": ((22, 40), (2, 6)), "E": ((50, 57), (50, 57)), "F": ((50, 57), (10, 17)),
               "G": ((65, 70), (30, 35))}
    mask = np.zeros((60, 80), np.uint8)
    for (u0, u1), (v0, v1) in objects.values():
        mask[v0:v1 + 1, u0:u1 + 1] = 255
    by_hand = {"column_major": "BACDFEG",  # columns 5 (rows 5, 40), 20, 22, 50 (10, 50), 65
               "row_major": "DBFCGAE"}  # rows 2, 5, 10, 20, 30, 40, 50
    for order, tags in by_hand.items():
        blobs = make_block("BlobAnalysis", connected=("mask",), centroids="extent",
                           method=method, order=order)
        count, centroids = run(blobs, mask, None)[:2]
        assert count == 7
        expected = [[(objects[k][0][0] + objects[k][0][1]) / 2,
                     (objects[k][1][0] + objects[k][1][1]) / 2] for k in tags]
        assert centroids.tolist() == expected, order


# -- the paper's chain --------------------------------------------------------------------
def test_workspace_threshold_blobs_chain_on_a_grey_table():
    """Dark boxes (grey 40) on a light table (grey 200) at 288 x 352, one box outside the
    common work space: the chain keeps two, tagged left to right, extent centres and
    short-axis angles as drawn (exact-rule rectangles, by hand: long sides at 0 and 60 deg,
    so short axes at 90 and 150 = -30 deg)."""
    table = np.full((288, 352), 200, np.uint8)
    for centre, angle in (((100.0, 150.0), 0), ((240.0, 120.0), 60), ((20.0, 150.0), 90)):
        table[exact_rectangle(table.shape, centre, 60, 24, angle) > 0] = 40
    keep = make_block("WorkspaceMask", polygon=[[40, 30], [330, 30], [330, 270], [40, 270]])
    binary = make_block("Threshold", method="otsu")
    blobs = make_block("BlobAnalysis", connected=("mask",), centroids="extent",
                       contour_angles=True)
    for block in (keep, binary, blobs):
        block.start()
    assert blobs.output(binary.output(table)[0], None)[0] == 3  # without the work space
    mask, level = binary.output(keep.output(table))
    assert 40 <= level < 200
    count, centroids = blobs.output(mask, None)[:2]
    angles = blobs.output(mask, None)[8]
    assert count == 2
    np.testing.assert_allclose(centroids, [[100.0, 150.0], [240.0, 120.0]], atol=0.5)
    for got, short_axis in zip(angles, (90.0, -30.0)):
        assert abs(fold(got - short_axis)) <= nearest_point_bound(24, short_axis - 90)
