"""DrawOverlay keeps every label whole inside the frame, at any edge.

A label is "fully present" when its ink in the block's output is exactly the ink of the
same text drawn by cv2.putText on a large canvas, far from any edge (integer origins, so
the anti-aliased raster is the same pattern, translated). The block draws on a black
image, so every non-black pixel is label ink; markers are switched off.
"""
import cv2
import numpy as np
import pytest

from servolink.runtime.api.testing import make_block, simulate

FONT = cv2.FONT_HERSHEY_SIMPLEX
XYZ = np.array([[0.75, -0.05, -0.046]])  # default label: "X 0.75 Y -0.05 Z -0.05 m"
DEFAULT = "X 0.75 Y -0.05 Z -0.05 m"


def _ink(image: np.ndarray) -> np.ndarray:
    """The label's pixels cropped to their bounding box (one channel)."""
    mask = image.max(axis=2) if image.ndim == 3 else image
    ys, xs = np.nonzero(mask)
    assert len(xs), "nothing was drawn"
    return mask[ys.min():ys.max() + 1, xs.min():xs.max() + 1]


def _reference(text: str, scale: float, thickness: int) -> np.ndarray:
    """The text drawn far from every edge of a large canvas."""
    (w, h), base = cv2.getTextSize(text, FONT, scale, thickness)
    canvas = np.zeros((3 * (h + base) + 40, 3 * w + 40), np.uint8)
    cv2.putText(canvas, text, (w + 20, 2 * h + 20), FONT, scale, 255, thickness, cv2.LINE_AA)
    return _ink(canvas)


def _aspect(ink: np.ndarray) -> float:
    """Width over height: the same for a label drawn smaller, not for one cut off."""
    return ink.shape[1] / ink.shape[0]


def _draw(shape, u, v, **params) -> np.ndarray:
    block = make_block("DrawOverlay", draw_markers=False, color=[255, 255, 255],
                       connected=("image", "centroids", "xyz"), **params)
    image = np.zeros(shape + (3,), np.uint8)
    return simulate(block, [(image, np.array([[u, v]], float), XYZ)])[0]


# the thesis frame, 320 x 240; the label is drawn at (u + 6, v - 6) when it fits there
@pytest.mark.parametrize("u, v", [
    (160, 120),    # the middle: the label fits where it is wanted
    (315, 120),    # near the right edge: 6 px right of u leaves no room for the label
    (319, 120),    # on the last column
    (160, 239),    # on the last row: the descent of ',' and '-' would fall below
    (318, 238),    # the bottom right corner
    (400, 300),    # a centroid off the frame (extrapolated), beyond the corner
    (0, 0),        # the top left corner: the label's cap height would be above row 0
    (-30, -30),    # off the frame, before the corner
])
# sizes at which the label fits the 320 px frame under every supported OpenCV: 4.6's
# Hershey metrics are wider (0.65/2: 292 px there, 221 px under 5.1); a label wider than
# the frame has its own test below
@pytest.mark.parametrize("scale, thickness", [(0.4, 1), (0.6, 2), (0.65, 2)])
def test_label_is_whole_at_every_edge(u, v, scale, thickness):
    out = _draw((240, 320), u, v, font_scale=scale, thickness=thickness)
    assert np.array_equal(_ink(out), _reference(DEFAULT, scale, thickness))


def test_label_beside_the_object_when_it_fits():
    # u = 100, v = 120: origin (106, 114), so the ink starts at column 106 or 107 (the
    # 'X' glyph's left bearing) and its bottom is on row 114 or just below (',' and '-'
    # of this label have no descent under the baseline beyond 1 px).
    out = _draw((240, 320), 100, 120)
    ys, xs = np.nonzero(out.max(axis=2))
    assert xs.min() in (106, 107) and ys.max() in (114, 115)


def test_a_glyph_reaching_left_of_its_origin_stays_in_the_frame():
    # 'j' hangs its hook 1 to 3 px left of the text origin (measured: 1 px at scale 0.4,
    # 2 px at 1.0); at the left edge the origin must move right by that much.
    for scale in (0.4, 1.0):
        out = _draw((240, 320), -50, 120, label="j {z:.2f}", font_scale=scale)
        assert np.array_equal(_ink(out), _reference("j -0.05", scale, 1)), scale


def test_a_label_wider_than_the_frame_is_drawn_smaller_and_whole():
    # At font_scale 0.9 the default label is about 300 px wide (cv2.getTextSize), more
    # than a 200 px frame: it is drawn at a smaller scale, whole. The scale is the block's
    # choice (fit_label); that what is drawn is the whole label at that scale is checked
    # against putText on a large canvas, and the scale against the frame.
    (w, _), _ = cv2.getTextSize(DEFAULT, FONT, 0.9, 1)
    assert w > 200
    out = _draw((240, 200), 100, 120, font_scale=0.9)
    ink = _ink(out)
    assert _aspect(ink) == pytest.approx(_aspect(_reference(DEFAULT, 0.9, 1)), rel=0.15)
    from servolink.blocks.vision.draw_overlay import fit_label
    _, scale = fit_label(DEFAULT, (106, 114), (240, 200), 0.9, 1)
    assert scale < 0.9
    assert np.array_equal(ink, _reference(DEFAULT, scale, 1))
    # shrunk in proportion: the ink fills the frame's width but for a few per cent
    assert 0.9 * 200 <= ink.shape[1] <= 200


def test_a_label_taller_than_the_frame_is_drawn_smaller_and_whole():
    # A 12 px high strip: at scale 0.9 "Z -4.6 cm" is 20 px tall (getTextSize); it is
    # drawn small enough to fit, whole.
    (_, h), _ = cv2.getTextSize("Z -4.6 cm", FONT, 0.9, 1)
    assert h > 12
    out = _draw((12, 320), 50, 6, label="Z {z_cm:.1f} cm", font_scale=0.9)
    ink = _ink(out)
    assert _aspect(ink) == pytest.approx(_aspect(_reference("Z -4.6 cm", 0.9, 1)), rel=0.15)
    from servolink.blocks.vision.draw_overlay import fit_label
    _, scale = fit_label("Z -4.6 cm", (56, 0), (12, 320), 0.9, 1)
    assert np.array_equal(ink, _reference("Z -4.6 cm", scale, 1))
    assert 9 <= ink.shape[0] <= 12


def test_fit_label_moves_the_ink_box_just_inside():
    from servolink.blocks.vision.draw_overlay import fit_label, ink_box
    # worked by hand from the measured ink box (left, top, right, bottom) of the text
    left, top, right, bottom = ink_box(DEFAULT, 0.4, 1)
    assert left >= 0 and top < 0 and right > 100 and bottom >= 0
    # wanted beyond the right edge of a 320 x 240 frame: the rightmost ink column is 319
    (x, y), scale = fit_label(DEFAULT, (400, 120), (240, 320), 0.4, 1)
    assert (x + right, y, scale) == (319, 120, 0.4)
    # wanted above the top: the top ink row is 0
    (x, y), _ = fit_label(DEFAULT, (10, -5), (240, 320), 0.4, 1)
    assert (x, y + top) == (10, 0)
    # wanted below the bottom: the lowest ink row is 239
    (x, y), _ = fit_label(DEFAULT, (10, 500), (240, 320), 0.4, 1)
    assert y + bottom == 239
    # a text with no ink is left where it is
    assert fit_label("   ", (500, 500), (240, 320), 0.4, 1) == ((500, 500), 0.4)
