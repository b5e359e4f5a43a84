"""Block-level tests of the vision family, expected values worked out by hand.

The colour test pixels, MO-A and BA-A are copied literally from docs/semantics.md sections 5,
6 and 7; do not compute them with the code under test.
"""
import math

import cv2
import numpy as np
import pytest
from servolink.runtime.api import registry
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate
from servolink.runtime.app.reference import block_reference
from tests.unit.runtime.app.datasheets import reference_inputs

THESIS = dict(hue=[[0, 10], [170, 180]], sat=[100, 255], val=[70, 255])


def run(block, *inputs):
    return simulate(block, [inputs])[0]


def grid(text):
    """A mask from rows of '.' and '#'."""
    rows = [r.strip() for r in text.strip().splitlines()]
    return np.array([[255 if c == "#" else 0 for c in r] for r in rows], np.uint8)


def test_registered_with_datasheets():
    for name in ("ColorConvert", "HSVThreshold", "Morphology", "BlobAnalysis",
                 "DrawOverlay", "Resize", "Blur"):
        cls = registry.get(name)
        assert cls.family == "vision" and f"type: {name}" in cls.doc()


def test_reference_feedthrough_by_hand():
    for name, ins in [("ColorConvert", {"image": "yes"}), ("Morphology", {"mask": "yes"}),
                      ("BlobAnalysis", {"mask": "yes", "weight": "yes", "image": "yes"})]:
        rows = reference_inputs(registry.get(name))
        assert "Default sample time: `inherit`." in block_reference(registry.get(name))
        assert {port: cells[1] for port, cells in rows.items()} == ins, name
    assert reference_inputs(registry.get("BlobAnalysis"))["weight"][0] == \
        "`weight` (optional, default none)"


# -- docs/semantics.md 6: colour test pixels (RGB input) -------------------------------------
# (RGB, OpenCV (H, S, V), red with the thesis thresholds?)
PIXELS = [
    ((255, 0, 0), (0, 255, 255), True),
    ((200, 30, 40), (178, 217, 200), True),   # band 2
    ((200, 40, 30), (2, 217, 200), True),     # band 1
    ((120, 60, 60), (0, 128, 120), True),     # S 127.5 rounds to 128
    ((60, 20, 20), (0, 170, 60), False),      # V too low
    ((255, 255, 255), (0, 0, 255), False),    # S = 0
    ((30, 200, 40), (62, 217, 200), False),
]


def test_colour_test_pixels_bgr_to_hsv_and_red():
    bgr = np.array([[rgb[::-1] for rgb, _, _ in PIXELS]], np.uint8)  # 1 x 7 x 3, BGR
    hsv = run(make_block("ColorConvert", conversion="BGR2HSV"), bgr)
    assert hsv.tolist() == [[list(h) for _, h, _ in PIXELS]]
    mask, weight = run(make_block("HSVThreshold", **THESIS), hsv)
    assert weight is None
    assert mask.dtype == np.uint8 and mask.shape == (1, 7)
    assert mask[0].tolist() == [255 if red else 0 for _, _, red in PIXELS]


def test_rgb2hsv_matches_bgr2hsv_on_swapped_channels():
    rgb = np.array([[rgb for rgb, _, _ in PIXELS]], np.uint8)
    hsv = run(make_block("ColorConvert", conversion="RGB2HSV"), rgb)
    assert hsv.tolist() == [[list(h) for _, h, _ in PIXELS]]


def test_unit_scale_thresholds_give_the_same_mask():
    unit = dict(hue=[[0, 10 / 180], [170 / 180, 1.0]], sat=[100 / 255, 1.0],
                val=[70 / 255, 1.0], scale="unit")
    hsv = np.array([[h for _, h, _ in PIXELS]], np.uint8)
    mask, _ = run(make_block("HSVThreshold", **unit), hsv)
    assert mask[0].tolist() == [255, 255, 255, 255, 0, 0, 0]


def test_hue_wrap_boundaries():
    # H = 179 and 0 in, 11 and 169 out; also the band edges 10 and 170 in.
    hsv = np.array([[(179, 200, 200), (0, 200, 200), (11, 200, 200), (169, 200, 200),
                     (10, 200, 200), (170, 200, 200)]], np.uint8)
    mask, _ = run(make_block("HSVThreshold", **THESIS), hsv)
    assert mask[0].tolist() == [255, 255, 0, 0, 255, 255]
    wrapped, _ = run(make_block("HSVThreshold", hue=[[170, 10]], sat=[100, 255],
                                val=[70, 255]), hsv)
    assert wrapped[0].tolist() == [255, 255, 0, 0, 255, 255]


def test_sat_and_val_bounds_inclusive():
    hsv = np.array([[(5, 100, 70), (5, 99, 70), (5, 100, 69), (5, 255, 255)]], np.uint8)
    mask, _ = run(make_block("HSVThreshold", **THESIS), hsv)
    assert mask[0].tolist() == [255, 0, 0, 255]


def test_soft_weight_is_chroma_fraction_in_the_hue_band():
    # chroma C = S V / 255: (5, 255, 255) -> 1; (5, 128, 255) -> 128/255; (5, 255, 51) ->
    # 51/255 = 0.2 even though V 51 is below the mask's 70; hue 60 -> 0 whatever S, V.
    hsv = np.array([[(5, 255, 255), (5, 128, 255), (5, 255, 51), (60, 255, 255)]], np.uint8)
    mask, weight = run(make_block("HSVThreshold", soft_weight=True, **THESIS), hsv)
    assert mask[0].tolist() == [255, 255, 0, 0]
    assert weight.dtype == np.float32
    np.testing.assert_allclose(weight[0], [1.0, 128 / 255, 0.2, 0.0], atol=1e-6)
    _, clipped = run(make_block("HSVThreshold", soft_weight=True, chroma_full=128, **THESIS),
                     hsv)
    np.testing.assert_allclose(clipped[0], [1.0, 1.0, 51 / 128, 0.0], atol=1e-6)


def test_threshold_tuning_takes_effect():
    hsv = np.array([[(5, 200, 200), (20, 200, 200)]], np.uint8)
    block = make_block("HSVThreshold", **THESIS)
    block.start()
    assert block.output(hsv)[0][0].tolist() == [255, 0]
    block.hue = [[15, 25]]
    block.check()
    block.params_changed({"hue"})
    assert block.output(hsv)[0][0].tolist() == [0, 255]


@pytest.mark.parametrize("params, name", [
    (dict(hue=[[0, 200]]), "hue"),
    (dict(hue=[[0, 10, 20]]), "hue"),
    (dict(hue="red"), "hue"),
    (dict(hue=[]), "hue"),
    (dict(sat=[200, 100]), "sat"),
    (dict(val=[0, 300]), "val"),
    (dict(hue=[[0, 0.1]], sat=[0.4, 1], val=[0.3, 2], scale="unit"), "val"),
])
def test_threshold_parameter_errors_name_the_parameter(params, name):
    with pytest.raises(GraphError, match=f"parameter '{name}'"):
        make_block("HSVThreshold", **params)


# -- ColorConvert ----------------------------------------------------------------------

def test_color_convert_shapes_and_buffer_reuse():
    img = np.zeros((4, 5, 3), np.uint8)
    img[..., 2] = 255  # pure red in BGR
    gray_block = make_block("ColorConvert", conversion="BGR2GRAY")
    a, b = simulate(gray_block, [(img,), (img,)])
    assert a is b and a.shape == (4, 5)
    assert int(a[0, 0]) == 76  # 0.299 * 255 = 76.2
    back = run(make_block("ColorConvert", conversion="GRAY2BGR"), a)
    assert back.shape == (4, 5, 3) and back[0, 0].tolist() == [76, 76, 76]
    rgb = run(make_block("ColorConvert", conversion="BGR2RGB"), img)
    assert rgb[0, 0].tolist() == [255, 0, 0]
    with pytest.raises(GraphError, match="BGR2GRAY needs a 3-channel"):
        run(make_block("ColorConvert", conversion="BGR2GRAY"), a)


# -- docs/semantics.md 7: MO-A --------------------------------------------------------------
MO_A = """
..........
..........
..###.....
..#.#.....
..###.....
.......#..
..........
..........
"""
MO_A_CLOSE = """
..........
..........
..###.....
..###.....
..###.....
.......#..
..........
..........
"""
MO_A_CLOSE_OPEN = """
..........
..........
..###.....
..###.....
..###.....
..........
..........
..........
"""


def test_mo_a_close_then_open():
    a = grid(MO_A)
    close = run(make_block("Morphology", ops=["close"], kernel=[3, 3], shape="rect"), a)
    assert close.tolist() == grid(MO_A_CLOSE).tolist()
    both = run(make_block("Morphology", ops=["close", "open"], kernel=[3, 3]), a)
    assert both.tolist() == grid(MO_A_CLOSE_OPEN).tolist()
    assert a.tolist() == grid(MO_A).tolist()  # input untouched


def test_mo_a_open_first_destroys_the_ring():
    out = run(make_block("Morphology", ops=["open", "close"], kernel=[3, 3]), grid(MO_A))
    assert not out.any()
    only_open = run(make_block("Morphology", ops=["open"], kernel=[3, 3]), grid(MO_A))
    assert not only_open.any()


def test_erosion_does_not_eat_objects_at_the_border():
    # A 4 x 4 block in the top-left corner: erosion by 3 x 3 removes only its inner
    # edge (row 3, column 3); outside the image counts as object (MO-5).
    mask = np.zeros((8, 8), np.uint8)
    mask[0:4, 0:4] = 255
    out = run(make_block("Morphology", ops=["erode"], kernel=[3, 3]), mask)
    expected = np.zeros((8, 8), np.uint8)
    expected[0:3, 0:3] = 255
    assert out.tolist() == expected.tolist()
    # and dilation does not grow from outside: an empty image stays empty
    empty = run(make_block("Morphology", ops=["dilate"], kernel=[3, 3]),
                np.zeros((5, 5), np.uint8))
    assert not empty.any()


def test_morphology_kernel_tuning_rebuilds_the_element():
    mask = np.zeros((9, 9), np.uint8)
    mask[4, 4] = 255
    block = make_block("Morphology", ops=["dilate"], kernel=[3, 3], shape="rect")
    block.start()
    assert np.count_nonzero(block.output(mask)) == 9
    block.kernel, block.shape = np.array([5.0, 3.0]), "cross"
    block.params_changed({"kernel", "shape"})
    assert np.count_nonzero(block.output(mask)) == 5 + 3 - 1  # a 5-wide, 3-high cross


@pytest.mark.parametrize("params, name", [
    (dict(ops=["close", "smooth"]), "ops"),
    (dict(kernel=[0, 3]), "kernel"),
    (dict(kernel=[2.5, 3]), "kernel"),
    (dict(shape="disk"), "shape"),
])
def test_morphology_parameter_errors(params, name):
    with pytest.raises(GraphError, match=f"parameter '{name}'"):
        make_block("Morphology", **params)


# -- docs/semantics.md 5: BA-A --------------------------------------------------------------
BA_A = """
.....###
.....###
........
.##.....
.##.....
.###....
"""
# 0-based OpenCV values (docs/semantics.md BA-A, the table)
BL_CENTROID, BL_BOX = [12 / 7, 29 / 7], [1, 3, 3, 3]   # bottom-left: [1.7143 4.1429]
TR_CENTROID, TR_BOX = [6.0, 0.5], [5, 0, 3, 2]          # top-right


def blobs(mask, weight=None, **params):
    connected = ("mask", "weight") if weight is not None else ("mask",)
    block = make_block("BlobAnalysis", connected=connected, **params)
    row = (mask, weight) if weight is not None else (mask,)
    return dict(zip(("count", "centroids", "areas", "bboxes", "diameters_sq", "major_axes",
                     "minor_axes", "orientations"), simulate(block, [row])[0]))


@pytest.mark.parametrize("method", ["auto", "contours", "labels"])
def test_ba_a_column_major(method):
    out = blobs(grid(BA_A), method=method)
    assert out["count"] == 2
    np.testing.assert_allclose(out["centroids"], [BL_CENTROID, TR_CENTROID], atol=1e-12)
    assert out["areas"].tolist() == [7.0, 6.0]
    assert out["bboxes"].dtype == np.int32
    assert out["bboxes"].tolist() == [BL_BOX, TR_BOX]
    np.testing.assert_allclose(out["diameters_sq"], [8.9127, 7.6394], atol=1e-4)
    assert out["centroids"].dtype == np.float64 and out["centroids"].shape == (2, 2)


@pytest.mark.parametrize("method", ["contours", "labels"])
def test_ba_a_row_major_swaps_the_rows(method):
    out = blobs(grid(BA_A), order="row_major", method=method)
    np.testing.assert_allclose(out["centroids"], [TR_CENTROID, BL_CENTROID], atol=1e-12)
    assert out["bboxes"].tolist() == [TR_BOX, BL_BOX]


def test_ba_a_min_area_7():
    out = blobs(grid(BA_A), min_area=7)
    assert out["count"] == 1
    assert out["bboxes"].tolist() == [BL_BOX]


@pytest.mark.parametrize("order, box", [("column_major", BL_BOX), ("row_major", TR_BOX)])
def test_ba_a_maximum_count_1(order, box):
    out = blobs(grid(BA_A), max_blobs=1, order=order)
    assert out["count"] == 1 and out["bboxes"].tolist() == [box]


def test_ba_a_4_connectivity_splits_the_diagonal():
    # the bottom-left blob is 4-connected too; a diagonal pair is two blobs with 4
    diag = grid("""
    ......
    .#....
    ..#...
    ......
    """)
    assert blobs(diag, connectivity=8)["count"] == 1
    out = blobs(diag, connectivity=4)
    assert out["count"] == 2 and out["bboxes"].tolist() == [[1, 1, 1, 1], [2, 2, 1, 1]]


ORDERS = """
..........
.##.......
.##...####
......####
..........
....#.....
.#..#.....
.#..#.....
"""
# blobs: A rows 1-2 cols 1-2 (area 4), B rows 2-3 cols 6-9 (8), C col 1 rows 6-7 (2),
# D col 4 rows 5-7 (3). Column-major: A and C share column 1, A's first row (1) is above
# C's (6): A, C, D, B. Row-major: A (row 1), B (2), D (5), C (6). Area: B, A, D, C.
A_, B_, C_, D_ = [1, 1, 2, 2], [6, 2, 4, 2], [1, 6, 1, 2], [4, 5, 1, 3]


@pytest.mark.parametrize("method", ["contours", "labels"])
@pytest.mark.parametrize("order, expected", [
    ("column_major", [A_, C_, D_, B_]),
    ("row_major", [A_, B_, D_, C_]),
    ("area_desc", [B_, A_, D_, C_]),
])
def test_sort_orders_and_max_blobs_truncation(method, order, expected):
    mask = grid(ORDERS)
    out = blobs(mask, order=order, method=method)
    assert out["bboxes"].tolist() == expected
    for n in (1, 2, 3):
        cut = blobs(mask, order=order, method=method, max_blobs=n)
        assert cut["count"] == n and cut["bboxes"].tolist() == expected[:n]
        assert len(cut["centroids"]) == len(cut["areas"]) == n
    # a bound above any image's blob count is no limit, and costs nothing: nothing is
    # sized by it (a tuning fuzz once drew 2**62, which an array sized by it refused)
    for n in (4, 10**6, 2**62):
        assert blobs(mask, order=order, method=method, max_blobs=n)["bboxes"].tolist() == \
            expected


def test_exclude_border_drops_touching_blobs():
    mask = grid("""
    ##......
    ##......
    ...##...
    ...##...
    ......##
    """)
    assert blobs(mask)["count"] == 3
    out = blobs(mask, exclude_border=True)
    assert out["count"] == 1 and out["bboxes"].tolist() == [[3, 2, 2, 2]]
    assert blobs(mask, exclude_border=True, method="labels")["bboxes"].tolist() == \
        [[3, 2, 2, 2]]


def test_no_blobs_gives_empty_lists_of_the_right_shape():
    out = blobs(np.zeros((5, 5), np.uint8))
    assert out["count"] == 0
    assert out["centroids"].shape == (0, 2) and out["bboxes"].shape == (0, 4)
    assert out["areas"].shape == (0,)


def test_blob_inside_a_hole_is_its_own_blob():
    mask = grid("""
    .......
    .#####.
    .#...#.
    .#.#.#.
    .#...#.
    .#####.
    .......
    """)
    for method in ("contours", "labels"):
        out = blobs(mask, method=method)
        assert out["count"] == 2
        assert out["areas"].tolist() == [16.0, 1.0]
        np.testing.assert_allclose(out["centroids"], [[3, 3], [3, 3]])


# -- blob statistics on drawn shapes ---------------------------------------------------

def test_large_disc_centroid_area_and_axes():
    # pixel-centre sampled disc: (u - 100.3125)^2 + (v - 80.6875)^2 <= 30^2
    v, u = np.mgrid[0:200, 0:220]
    mask = (((u - 100.3125) ** 2 + (v - 80.6875) ** 2 <= 30 ** 2) * 255).astype(np.uint8)
    out = blobs(mask)
    assert out["count"] == 1
    cu, cv = out["centroids"][0]
    assert abs(cu - 100.3125) < 0.05 and abs(cv - 80.6875) < 0.05
    assert out["areas"][0] == np.count_nonzero(mask)
    assert abs(out["areas"][0] - math.pi * 30 ** 2) / (math.pi * 30 ** 2) < 0.01
    assert out["diameters_sq"][0] == pytest.approx(4 * out["areas"][0] / math.pi)
    assert out["major_axes"][0] == pytest.approx(60, abs=0.3)
    assert out["minor_axes"][0] == pytest.approx(60, abs=0.3)


def test_cv2_circle_drawn_at_a_sub_pixel_centre():
    # cv2.circle with shift=4: centre (100 + 5/16, 80 + 11/16) = (100.3125, 80.6875). It
    # fills pixels to about r + 0.5, so the equivalent diameter is about 61.
    mask = np.zeros((200, 220), np.uint8)
    cv2.circle(mask, (100 * 16 + 5, 80 * 16 + 11), 30 * 16, 255, -1, cv2.LINE_8, 4)
    out = blobs(mask)
    u, v = out["centroids"][0]
    assert abs(u - 100.3125) < 0.05 and abs(v - 80.6875) < 0.05
    assert out["areas"][0] == np.count_nonzero(mask)
    assert math.sqrt(out["diameters_sq"][0]) == pytest.approx(61, abs=0.5)


def test_rectangle_area_and_box_exact():
    mask = np.zeros((30, 40), np.uint8)
    mask[5:12, 10:30] = 255  # 7 rows x 20 columns
    out = blobs(mask)
    assert out["areas"].tolist() == [140.0]
    assert out["bboxes"].tolist() == [[10, 5, 20, 7]]
    np.testing.assert_allclose(out["centroids"], [[19.5, 8.0]])
    # ellipse of a 20 x 7 rectangle: uu = (20^2 - 1)/12 + 1/12 = 400/12, vv = 49/12
    assert out["major_axes"][0] == pytest.approx(4 * math.sqrt(400 / 12))
    assert out["minor_axes"][0] == pytest.approx(4 * math.sqrt(49 / 12))
    assert out["orientations"][0] == pytest.approx(0.0)


@pytest.mark.parametrize("angle_deg, expected_rad", [(0, 0.0), (30, -math.pi / 6),
                                                     (-45, math.pi / 4), (90, math.pi / 2)])
def test_ellipse_axes_and_orientation(angle_deg, expected_rad):
    # cv2.ellipse turns its axes clockwise on screen (v down) by angle_deg; orientation
    # is counter-clockwise from +u, so a 30 deg cv2 ellipse has orientation -pi/6. Like
    # cv2.circle it fills about half a pixel beyond its half axes 60 and 25.
    mask = np.zeros((200, 200), np.uint8)
    cv2.ellipse(mask, (100, 100), (60, 25), angle_deg, 0, 360, 255, -1)
    out = blobs(mask)
    assert out["major_axes"][0] == pytest.approx(121, rel=0.01)
    assert out["minor_axes"][0] == pytest.approx(51, rel=0.01)
    diff = (out["orientations"][0] - expected_rad + math.pi / 2) % math.pi - math.pi / 2
    assert abs(diff) < 0.01
    assert -math.pi / 2 <= out["orientations"][0] <= math.pi / 2


def render_disc(cx, cy, r, size=(40, 40), ball=(40, 30, 200), bg=(128, 128, 128),
                sigma=0.0, rng=None, ss=16):
    """An anti-aliased disc: each pixel is coverage * ball + (1 - coverage) * bg, the
    coverage from ss x ss sub-samples. The coverage centroid is the disc's centre to
    better than 0.01 px, so (cx, cy) is the truth."""
    h, w = size
    o = (np.arange(ss) + 0.5) / ss - 0.5
    ys = np.arange(h)[:, None, None, None] + o[None, None, :, None]
    xs = np.arange(w)[None, :, None, None] + o[None, None, None, :]
    cov = (((xs - cx) ** 2 + (ys - cy) ** 2) <= r * r).mean(axis=(2, 3))
    img = cov[..., None] * np.array(ball, float) + (1 - cov[..., None]) * np.array(bg, float)
    if sigma:
        img = img + rng.normal(0.0, sigma, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def red_chain():
    return (make_block("ColorConvert", conversion="BGR2HSV"),
            make_block("HSVThreshold", soft_weight=True, **THESIS),
            make_block("Morphology", ops=["close", "open"], kernel=[3, 3]),
            make_block("BlobAnalysis", connected=("mask", "weight")),
            make_block("BlobAnalysis", connected=("mask",)))


def centroid_errors(sigma, bg, n=40, seed=7):
    convert, threshold, morph, weighted, binary = red_chain()
    for b in (convert, threshold, morph, weighted, binary):
        b.start()
    rng = np.random.default_rng(seed)
    err_w, err_b = [], []
    for _ in range(n):
        cx, cy = 20 + rng.random(), 20 + rng.random()
        img = render_disc(cx, cy, 2.5, bg=bg, sigma=sigma, rng=rng)
        mask, weight = threshold.output(convert.output(img))
        clean = morph.output(mask)
        cw = weighted.output(clean, weight)[1]
        cb = binary.output(clean, None)[1]
        assert len(cw) == 1
        err_w.append(cw[0] - (cx, cy))
        err_b.append(cb[0] - (cx, cy))
    return np.array(err_w), np.array(err_b)


@pytest.mark.parametrize("bg", [(128, 128, 128), (255, 255, 255), (20, 20, 20)])
def test_weighted_centroid_of_small_anti_aliased_disc(bg):
    err_w, err_b = centroid_errors(0.0, bg)
    assert np.abs(err_w).max() < 0.05           # every frame, both axes
    assert np.abs(err_b).max() > 0.15           # the binary mask's quantisation bias


def test_weighted_centroid_with_sensor_noise_is_unbiased():
    err_w, err_b = centroid_errors(2.0, (128, 128, 128), n=80)
    assert np.abs(err_w.mean(axis=0)).max() < 0.01   # bias
    assert np.sqrt((err_w ** 2).mean()) < 0.05        # rms per axis
    assert np.sqrt((err_b ** 2).mean()) > 3 * np.sqrt((err_w ** 2).mean())


def test_weighted_excludes_other_blobs_and_edge_px_0_is_the_mask():
    mask = np.zeros((10, 12), np.uint8)
    mask[3:6, 2:5] = 255   # blob 1, 3 x 3 around (3, 4)
    mask[3:6, 6:9] = 255   # blob 2, one column apart
    weight = (mask / 255).astype(np.float32)
    weight[4, 5] = 0.5     # a half-covered pixel between them: counted by both
    weight[4, 1] = 0.5     # left of blob 1: only blob 1's ring
    out = blobs(mask, weight)
    # blob 1: 9 px at centroid (3, 4) plus 0.5 at (5, 4) and 0.5 at (1, 4): u stays 3
    np.testing.assert_allclose(out["centroids"][0], [3.0, 4.0])
    assert out["areas"][0] == pytest.approx(10.0)
    # blob 2: 9 px at (7, 4) plus 0.5 at (5, 4): u = (63 + 2.5) / 9.5
    np.testing.assert_allclose(out["centroids"][1], [65.5 / 9.5, 4.0])
    zero = blobs(mask, weight, edge_px=0)
    np.testing.assert_allclose(zero["centroids"], [[3.0, 4.0], [7.0, 4.0]])
    assert zero["areas"].tolist() == [9.0, 9.0]


def test_weight_none_falls_back_to_binary():
    out = blobs(grid(BA_A), weight=None)
    np.testing.assert_allclose(out["centroids"], [BL_CENTROID, TR_CENTROID])


@pytest.mark.parametrize("seed", range(6))
def test_contour_and_label_paths_agree_on_random_masks(seed):
    rng = np.random.default_rng(seed)
    mask = ((rng.random((60, 80)) < 0.35) * 255).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    weight = rng.random((60, 80)).astype(np.float32)
    for params in (dict(), dict(order="row_major", max_blobs=5),
                   dict(order="area_desc", max_blobs=7, min_area=3),
                   dict(exclude_border=True, max_blobs=3)):
        a = blobs(mask, weight, method="contours", **params)
        b = blobs(mask, weight, method="labels", **params)
        assert a["count"] == b["count"] > 0
        for key in a:
            np.testing.assert_allclose(a[key], b[key], rtol=1e-12, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("params, name", [
    (dict(connectivity=6), "connectivity"),
    (dict(min_area=10, max_area=5), "min_area"),
    (dict(max_blobs=0), "max_blobs"),
    (dict(order="largest"), "order"),
    (dict(edge_px=-1), "edge_px"),
    (dict(method="contours", connectivity=4), "method"),
])
def test_blob_parameter_errors(params, name):
    with pytest.raises(GraphError, match=f"parameter '{name}'"):
        make_block("BlobAnalysis", **params)


# -- DrawOverlay -----------------------------------------------------------------------

def label_regions(before, after):
    changed = np.any(before != after, axis=2).astype(np.uint8)
    changed = cv2.dilate(changed, np.ones((9, 9), np.uint8))
    return cv2.connectedComponents(changed)[0] - 1


def test_draw_overlay_one_label_or_all_and_input_untouched():
    image = np.full((120, 320, 3), 40, np.uint8)
    keep = image.copy()
    centroids = np.array([[20.0, 30.0], [120.0, 60.0], [220.0, 90.0]])
    xyz = np.array([[2.33, 0.1, 0.0], [2.0, -0.2, 0.05], [1.5, 0.0, 0.1]])
    block = make_block("DrawOverlay", draw_markers=False,
                       connected=("image", "centroids", "xyz", "index"))
    everything = simulate(block, [(image, centroids, xyz, None)])[0].copy()
    assert np.array_equal(image, keep)
    assert label_regions(image, everything) == 3
    one = simulate(block, [(image, centroids, xyz, 1)])[0].copy()
    assert label_regions(image, one) == 1
    assert np.array_equal(image, keep)
    # the one label is the middle object's: nothing changes near the others
    assert np.array_equal(one[:, :100], image[:, :100])
    xyz[2] = np.nan
    assert label_regions(image, simulate(block, [(image, centroids, xyz, None)])[0]) == 2


def test_draw_overlay_boxes_circles_markers():
    image = np.zeros((60, 60, 3), np.uint8)
    block = make_block("DrawOverlay", color=[0, 0, 255],
                       connected=("image", "centroids", "bboxes", "diameters_sq"))
    out = simulate(block, [(image, np.array([[30.0, 30.0]]),
                            np.array([[10, 12, 20, 18]], np.int32), np.array([100.0]))])[0]
    assert out is not image and not image.any()
    assert out[12, 10].tolist() == [0, 0, 255] and out[29, 29].tolist() == [0, 0, 255]
    assert out[30, 30].tolist() == [0, 0, 255]  # marker centre
    assert out[30, 35, 2] > 0                   # circle of radius 5 (diameter^2 100)
    assert not out[0:10].any()


def test_draw_overlay_label_format_errors():
    with pytest.raises(GraphError, match="parameter 'label'"):
        make_block("DrawOverlay", label="X {q}")
    block = make_block("DrawOverlay", label="Z {z_cm:.0f} cm #{i}")
    assert block.label.format(x=0, y=0, z=2.33, x_cm=0, y_cm=0, z_cm=233, i=0, u=0,
                              v=0) == "Z 233 cm #0"


# -- Resize and Blur -------------------------------------------------------------------

def test_resize_shapes():
    image = np.zeros((480, 640, 3), np.uint8)
    assert run(make_block("Resize", scale=0.5), image).shape == (240, 320, 3)
    assert run(make_block("Resize", width=100), image).shape == (75, 100, 3)
    assert run(make_block("Resize", width=320, height=100), image).shape == (100, 320, 3)
    assert run(make_block("Resize", height=48, interpolation="area"),
               np.zeros((480, 640), np.uint8)).shape == (48, 64)


def test_box_blur_of_an_impulse():
    image = np.zeros((5, 5), np.uint8)
    image[2, 2] = 9
    out = run(make_block("Blur", kind="box", ksize=3), image)
    expected = np.zeros((5, 5), np.uint8)
    expected[1:4, 1:4] = 1
    assert out.tolist() == expected.tolist()
    assert image[2, 2] == 9


def test_median_and_gaussian_blur():
    image = np.zeros((5, 5), np.uint8)
    image[2, 2] = 200
    assert not run(make_block("Blur", kind="median", ksize=3), image).any()
    g = run(make_block("Blur", kind="gaussian", ksize=3, sigma=0.0),
            image.astype(np.float32))
    # ksize 3, sigma 0 -> OpenCV's fixed kernel [1/4, 1/2, 1/4]
    assert g[2, 2] == pytest.approx(50.0) and g[1, 1] == pytest.approx(12.5)
    with pytest.raises(GraphError, match="parameter 'ksize'"):
        make_block("Blur", kind="median", ksize=4)


def test_morphology_matches_opencv_morphologyex_sequences():
    import cv2
    rng = np.random.default_rng(7)
    for ops in (["close", "open"], ["open", "close"], ["erode", "erode", "dilate"],
                ["dilate", "close", "erode"], ["open"]):
        for shape, code in (("rect", cv2.MORPH_RECT), ("ellipse", cv2.MORPH_ELLIPSE),
                            ("cross", cv2.MORPH_CROSS)):
            for kernel in ([3, 3], [5, 3]):
                mask = ((rng.random((40, 50)) > 0.6) * 255).astype(np.uint8)
                block = make_block("Morphology", ops=ops, kernel=kernel, shape=shape)
                got = simulate(block, [(mask,)])[0]
                element = cv2.getStructuringElement(code, tuple(kernel))
                names = {"erode": cv2.MORPH_ERODE, "dilate": cv2.MORPH_DILATE,
                         "open": cv2.MORPH_OPEN, "close": cv2.MORPH_CLOSE}
                want = mask
                for op in ops:
                    want = cv2.morphologyEx(want, names[op], element)
                assert np.array_equal(got, want), (ops, shape, kernel)


@pytest.mark.parametrize("seed", range(6))
def test_crowded_boxes_and_weights_match_a_plain_reference(seed):
    """Blobs whose boxes meet (L shapes, islands in holes, neighbours one pixel apart) and
    blobs on the image border: contours (which skip the per-box labelling when no other
    box meets a blob's box) and labels give the same blobs, and the weighted centroids
    equal a plain numpy evaluation of the documented definition."""
    rng = np.random.default_rng(seed)
    mask = np.zeros((60, 80), np.uint8)
    for _ in range(14):
        x, y = int(rng.integers(-3, 78)), int(rng.integers(-3, 58))
        w, h = int(rng.integers(1, 12)), int(rng.integers(1, 12))
        cv2.rectangle(mask, (x, y), (x + w, y + h), 255, -1 if rng.random() < 0.6 else 1)
    weight = rng.random(mask.shape).astype(np.float32)
    a = blobs(mask, weight, method="contours", max_blobs=100)
    b = blobs(mask, weight, method="labels", max_blobs=100)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    n, labels = cv2.connectedComponents(mask, connectivity=8)
    vv, uu = np.mgrid[0:60, 0:80]
    expected = {}
    for lab in range(1, n):
        own = labels == lab
        region = cv2.dilate(own.view(np.uint8), np.ones((3, 3), np.uint8)) != 0
        region &= ~((mask != 0) & ~own)
        wsum = float(weight[region].sum(dtype=np.float64))
        ys, xs = np.nonzero(own)
        key = (int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1),
               int(ys.max() - ys.min() + 1))
        expected.setdefault(key, []).append(
            (float((weight * uu)[region].sum(dtype=np.float64)) / wsum,
             float((weight * vv)[region].sum(dtype=np.float64)) / wsum, wsum))
    assert a["count"] == n - 1
    for (u, v), area, box in zip(a["centroids"], a["areas"], a["bboxes"]):
        got = expected[tuple(int(c) for c in box)]
        assert any(abs(u - eu) < 1e-6 and abs(v - ev) < 1e-6 and abs(area - ea) < 1e-3
                   for eu, ev, ea in got)


def test_fit_label_shortcut_equals_the_measured_ink_everywhere():
    """Labels all over a frame, inside, at and beyond every edge, with hooks (j) and tall
    letters: the padded-box shortcut gives the same origin and scale as the ink."""
    from servolink.blocks.vision.draw_overlay import fit_label, fit_label_by_ink
    rng = np.random.default_rng(3)
    for text in ("X 0.71 Y 0.30 Z 0.15 m", "jjj", "|Hj|", "Z -4.6 cm"):
        for scale, thickness in ((0.4, 1), (1.0, 2), (2.5, 3)):
            for _ in range(150):
                origin = (int(rng.integers(-40, 360)), int(rng.integers(-40, 280)))
                assert fit_label(text, origin, (240, 320, 3), scale, thickness) == \
                    fit_label_by_ink(text, origin, (240, 320, 3), scale, thickness)


# -- unmixed centroids (BlobAnalysis's image input) ------------------------------------------
def cluttered_backdrop(size, seed):
    """Green on the left, blue on the right (the split near the disc), a vertical ramp and
    a blurred grey texture: a background whose colour changes under the disc's edge."""
    h, w = size
    rng = np.random.default_rng(seed)
    bg = np.empty((h, w, 3))
    bg[:, : w // 2] = (40, 170, 40)
    bg[:, w // 2:] = (190, 90, 40)
    bg += np.linspace(-30, 30, h)[:, None, None]
    texture = cv2.GaussianBlur(rng.normal(0, 14, size).astype(np.float32), (0, 0), 1.2)
    return np.clip(bg + texture[..., None], 0, 255)


def unmixed_and_chroma_errors(radius, sigma, phases, seed=3, size=(48, 48)):
    """Per-frame u and v errors of the unmixed and the chroma-weighted centroid of a red
    disc over cluttered_backdrop, the disc's centre at u = 23 + phase (the backdrop splits
    at u = 24, so the edge crosses it) and a random v phase. The truth is (cx, cy):
    render_disc's coverage centroid is the disc's centre."""
    convert, threshold, morph, weighted, _ = red_chain()
    unmixed = make_block("BlobAnalysis", connected=("mask", "image"))
    for b in (convert, threshold, morph, weighted, unmixed):
        b.check()
        b.start()
    rng = np.random.default_rng(seed)
    err_u, err_c = [], []
    for phase in phases:
        cx, cy = 23 + phase, 22 + rng.random()
        img = render_disc(cx, cy, radius, size=size, ball=(30, 30, 220),
                          bg=cluttered_backdrop(size, seed), sigma=sigma, rng=rng)
        mask, weight = threshold.output(convert.output(img))
        clean = morph.output(mask)
        cu = unmixed.output(clean, None, img)[1]
        cw = weighted.output(clean, weight)[1]
        assert len(cu) == len(cw) == 1
        err_u.append(cu[0] - (cx, cy))
        err_c.append(cw[0] - (cx, cy))
    return np.array(err_u), np.array(err_c)


@pytest.mark.parametrize("radius", [2.4, 6.0])
def test_unmixed_centroid_does_not_swing_with_the_phase_over_clutter(radius):
    phases = np.arange(10) / 10
    # The backdrop steps from green to blue under the disc and ramps at 1.25 DN/px: the
    # background behind an edge is read 2-3 px beside it, which costs up to ~0.015 px.
    err_u, err_c = unmixed_and_chroma_errors(radius, 0.0, phases)
    assert np.abs(err_u).max() < 0.02                      # every phase, both axes
    # the chroma weight over the same frames: its u error moves with the phase
    assert np.ptp(err_c[:, 0]) > 10 * max(np.ptp(err_u[:, 0]), 0.005)


def test_unmixed_centroid_with_sensor_noise():
    err_u, err_c = unmixed_and_chroma_errors(2.4, 2.0, np.linspace(0, 1, 40, endpoint=False))
    assert np.abs(err_u.mean(axis=0)).max() < 0.015         # bias (the backdrop's, above)
    assert np.sqrt((err_u ** 2).mean()) < 0.015             # rms per axis
    assert np.sqrt((err_c ** 2).mean()) > 5 * np.sqrt((err_u ** 2).mean())


@pytest.mark.parametrize("bg", [(40, 170, 40), (128, 128, 128)])
def test_unmixed_centroid_of_a_small_disc_at_every_phase(bg):
    # A 2.4 px disc (the thesis ball at 2.3 m): the opening leaves nearly covered pixels
    # out of the mask, and a covered part's centre is not its pixel's centre; both would
    # show as errors of up to 0.05 and 0.009 px that change with the phase. The truth is
    # the disc's centre (render_disc's own sampling and rounding: under 0.003 px).
    convert, threshold, morph, _, _ = red_chain()
    unmixed = make_block("BlobAnalysis", connected=("mask", "image"))
    for b in (convert, threshold, morph, unmixed):
        b.check()
        b.start()
    errors = []
    for pu in np.arange(10) / 10:
        for pv in np.arange(10) / 10:
            img = render_disc(20 + pu, 20 + pv, 2.4, ball=(30, 30, 220), bg=bg)
            mask, _ = threshold.output(convert.output(img))
            errors.append(unmixed.output(morph.output(mask), None, img)[1][0]
                          - (20 + pu, 20 + pv))
    assert np.abs(errors).max() < 0.006


def test_unmixed_grey_image_other_blobs_and_edge_px_0():
    # a dark disc on a lit grey ramp, one channel; a second blob 5 px to its right. The
    # ramp (0.64 DN/px) biases the unmixed centroid a little: the background is read ~2.5 px
    # outside each edge pixel, so each edge's blend is off by ~1.6 DN of the 160 DN contrast,
    # in opposite directions on the two sides (~0.01 px here, about 0.02 at 1.25 DN/px).
    size = (40, 48)
    ramp = np.tile(np.linspace(150, 180, size[1]), (size[0], 1))[..., None].repeat(3, 2)
    img = render_disc(17.3, 19.6, 4.0, size=size, ball=(20, 20, 20), bg=ramp)[..., 0]
    img[16:24, 26:30] = 20
    mask = ((img < 100) * 255).astype(np.uint8)
    block = make_block("BlobAnalysis", connected=("mask", "image"))
    out = simulate(block, [(mask, None, img)])[0]
    assert out[0] == 2
    np.testing.assert_allclose(out[1][0], [17.3, 19.6], atol=0.015)
    np.testing.assert_allclose(out[1][1], [27.5, 19.5], atol=0.01)   # sharp edges
    binary = simulate(make_block("BlobAnalysis", connected=("mask", "image"), edge_px=0),
                      [(mask, None, img)])[0]
    np.testing.assert_allclose(binary[1], blobs(mask)["centroids"])


def test_unmixed_without_contrast_keeps_the_mask():
    # object and background the same colour: no blend says anything, the mask decides
    mask = np.zeros((12, 12), np.uint8)
    mask[3:7, 4:9] = 255
    img = np.full((12, 12, 3), 90, np.uint8)
    out = simulate(make_block("BlobAnalysis", connected=("mask", "image")),
                   [(mask, None, img)])[0]
    np.testing.assert_allclose(out[1][0], [6.0, 4.5])
    assert out[2][0] == 20.0


def test_unmixed_centroids_do_not_depend_on_where_the_image_lies_in_memory():
    # Vectorised float loops round their aligned blocks and their remainder differently;
    # the block's result must not change with the input's alignment (the same frame in
    # a thread pool or not, in a camera buffer or a copy): bit-identical at 64 offsets.
    size = (48, 64)
    img = render_disc(20.3, 22.6, 2.4, size=size, ball=(30, 30, 220),
                      bg=cluttered_backdrop(size, 5))
    img = render_disc(45.7, 25.1, 6.2, size=size, ball=(30, 30, 220), bg=img.astype(float))
    convert, threshold, morph, _, _ = red_chain()
    for b in (convert, threshold, morph):
        b.start()
    mask = morph.output(threshold.output(convert.output(img))[0]).copy()
    block = make_block("BlobAnalysis", connected=("mask", "image"))
    reference = simulate(block, [(mask, None, img)])[0][1]
    assert len(reference) == 2
    for offset in range(64):
        raw = np.zeros(img.size + 64, np.uint8)
        moved = raw[offset:offset + img.size].reshape(img.shape)
        moved[...] = img
        assert np.array_equal(block.output(mask, None, moved)[1], reference), offset


def test_unmixed_input_errors():
    with pytest.raises(GraphError, match="centroids: unmixed needs input 'image'"):
        make_block("BlobAnalysis", connected=("mask", "weight"), centroids="unmixed")
    with pytest.raises(GraphError, match="centroids: weighted needs input 'weight'"):
        make_block("BlobAnalysis", connected=("mask",), centroids="weighted")
    running = make_block("BlobAnalysis", connected=("mask", "weight"))
    with pytest.raises(GraphError, match="centroids: unmixed needs input 'image'"):
        running.changed({"centroids": "unmixed"})  # live tuning is checked too
    block = make_block("BlobAnalysis", connected=("mask", "image"))
    with pytest.raises(GraphError, match="input 'image' is a uint8 array of shape"):
        simulate(block, [(np.zeros((8, 8), np.uint8), None, np.zeros((8, 9, 3), np.uint8))])


def test_centroids_choice_with_both_inputs_connected():
    # the thesis subsystem connects both: the choice decides, auto takes the image
    mask = np.zeros((10, 12), np.uint8)
    mask[3:6, 2:5] = 255
    weight = (mask / 255).astype(np.float32)
    weight[4, 5] = 0.5                       # a half-covered pixel right of the blob
    img = np.where(mask[..., None] > 0, 200, 40).astype(np.uint8).repeat(3, 2)
    img[4, 1] = 120                          # the image's half-covered pixel is on the left
    run_with = {c: simulate(make_block("BlobAnalysis", connected=("mask", "weight", "image"),
                                       centroids=c), [(mask, weight, img)])[0][1][0]
                for c in ("auto", "binary", "weighted", "unmixed")}
    np.testing.assert_allclose(run_with["binary"], [3.0, 4.0])
    np.testing.assert_allclose(run_with["weighted"], [(27 + 2.5) / 9.5, 4.0])
    assert run_with["unmixed"][0] < 3.0      # pulled left by the image's edge pixel
    np.testing.assert_array_equal(run_with["auto"], run_with["unmixed"])
