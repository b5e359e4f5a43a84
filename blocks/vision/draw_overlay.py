import functools
import math

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.camera_model import load_for_block
from servolink.runtime.api.formatting import check_format, render
from servolink.runtime.api.params import Param

from ._buffers_and_checks import describe, reuse

_FIELDS = dict(x=1.0, y=-0.5, z=0.25, x_cm=100.0, y_cm=-50.0, z_cm=25.0, i=0, u=1.0, v=2.0)


# A label's text repeats from frame to frame (two decimals of a position that barely
# moves), and its ink depends on nothing else: measured once per text.
@functools.lru_cache(maxsize=1024)
def ink_box(text: str, scale: float, thickness: int) -> tuple[int, int, int, int] | None:
    """The pixels cv2.putText inks for `text` (Hershey simplex, anti-aliased), as an
    inclusive box (left, top, right, bottom) relative to the text origin; None if the text
    inks nothing. cv2.getTextSize gives the advance box, which the ink can leave: a 'j'
    hooks 1 to 3 px left of the origin, so the ink is measured by drawing the text once on
    a scratch mask sized from getTextSize."""
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    pad = h + thickness + 2
    mask = np.zeros((h + base + 2 * pad, w + 2 * pad), np.uint8)
    cv2.putText(mask, text, (pad, pad + h), cv2.FONT_HERSHEY_SIMPLEX, scale, 255, thickness,
                cv2.LINE_AA)
    x, y, ink_w, ink_h = cv2.boundingRect(mask)  # of the non-zero pixels: one call
    if ink_w == 0:
        return None
    return x - pad, y - pad - h, x + ink_w - 1 - pad, y + ink_h - 1 - pad - h


def fit_label(text: str, origin: tuple[int, int], shape: tuple[int, ...], scale: float,
              thickness: int) -> tuple[tuple[int, int], float]:
    """Where, and at what font scale, to draw `text` so that all its ink lies inside an
    image of `shape`: the wanted origin (left, baseline) moved just enough to bring the
    ink inside the frame; a label larger than the frame is first drawn smaller (the scale
    reduced in proportion until its ink fits)."""
    height, width = shape[:2]
    # ink_box measures the ink on a scratch mask padded by `pad` around the advance box,
    # so its box never leaves that padded box: when the padded box is inside the frame,
    # so is the ink, and the label stays where it was asked for (the usual case).
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    pad = h + thickness + 2
    if origin[0] - pad >= 0 and origin[0] + w + pad <= width - 1 and \
            origin[1] - h - pad >= 0 and origin[1] + base + pad <= height - 1:
        return origin, scale
    return fit_label_by_ink(text, origin, shape, scale, thickness)


def fit_label_by_ink(text: str, origin: tuple[int, int], shape: tuple[int, ...],
                     scale: float, thickness: int) -> tuple[tuple[int, int], float]:
    """fit_label from the measured ink alone, without its padded-box shortcut."""
    height, width = shape[:2]
    box = ink_box(text, scale, thickness)
    for _ in range(8):
        if box is None:
            return origin, scale
        ink_w, ink_h = box[2] - box[0] + 1, box[3] - box[1] + 1
        if ink_w <= width and ink_h <= height:
            break
        smaller = scale * min(width / ink_w, height / ink_h, 0.99)
        box, scale = ink_box(text, smaller, thickness), smaller
    if box is None:
        return origin, scale
    left, top, right, bottom = box
    x = max(min(origin[0], width - 1 - right), -left)  # a label too big keeps its start
    y = max(min(origin[1], height - 1 - bottom), -top)
    return (x, y), scale


class DrawOverlay(Block):
    """Draw blob results on a copy of a colour image: markers, boxes, circles, XYZ labels.

    The output is the input image copied into a buffer reused from tick to tick, with,
    for each row k of `centroids` ([u, v] px): a cross marker at the centroid
    (draw_markers); the bounding box `bboxes[k]` = [x, y, w, h] (draw_boxes, when
    connected); a circle of the equivalent diameter, radius sqrt(diameters_sq[k]) / 2,
    drawn at sub-pixel precision (draw_circles, when connected); and a text label
    `label.format(...)` to the right of the centroid, from `xyz[k]` = [x, y, z] in metres
    (rig frame). The label's fields: x, y, z (metres), x_cm, y_cm, z_cm (centimetres),
    i (row, 0-based), u, v (centroid, px); default "X {x:.2f} Y {y:.2f} Z {z:.2f} m".
    Rows of xyz with a NaN are invalid: no label. When `index` is connected and not None,
    only row `index` (0-based) gets a label, as the thesis model showed one object's
    position; otherwise every row does. Markers, boxes and circles are drawn for every row.
    The input image is never modified.

    With `calibration` (the stereo file DisparityLocalization used; CAM-6) each valid row
    of xyz is also projected back into the left camera (its intrinsics and distortion,
    Project's geometry) and marked there with a small circle: where the triangulated
    position falls in the image, next to the blob's centroid it came from.

        overlay: {type: DrawOverlay, params: {color: [0, 255, 0], label: "Z {z_cm:.1f} cm"}}
    """

    inputs = (In("image", kind="image", doc="uint8 H x W x 3 BGR image to draw on (copied)"),
              In("centroids", kind="array", doc="M x 2 [u, v] px"),
              In("xyz", kind="array", optional=True, default=None,
                 doc="M x 3 positions, m (NaN rows invalid)"),
              In("bboxes", kind="array", optional=True, default=None, doc="M x 4 [x, y, w, h]"),
              In("diameters_sq", kind="vector", optional=True, default=None,
                 doc="M equivalent diameters squared, px^2"),
              In("index", kind="scalar", optional=True, default=None,
                 doc="the one row to label (0-based, an int), or None"))
    outputs = (Out("image", kind="image", initial=None,
                   doc="annotated copy of the image, uint8 H x W x 3"),)
    color = Param("vector", [0, 255, 0], length=3, min=0, max=255, tunable=True,
                  doc="BGR colour of everything drawn")
    thickness = Param("int", 1, min=1, max=50, units="px", tunable=True, doc="line thickness")
    font_scale = Param("float", 0.4, min=0.0, max=20.0, strict_min=True, tunable=True,
                       doc="text size (cv2.FONT_HERSHEY_SIMPLEX scale; at 20 a letter is "
                           "about 440 px high, and fitting a far larger label takes seconds)")
    label = Param("str", "X {x:.2f} Y {y:.2f} Z {z:.2f} m", tunable=True,
                  doc="format of the XYZ label: fields x y z (m), x_cm y_cm z_cm, i, u, v")
    draw_markers = Param("bool", True, tunable=True, doc="cross at each centroid")
    draw_boxes = Param("bool", True, tunable=True, doc="bounding boxes (when connected)")
    draw_circles = Param("bool", True, tunable=True,
                         doc="equivalent-diameter circles (when diameters_sq is connected)")
    calibration = Param("str", None, doc="stereo calibration file: mark each xyz projected "
                                         "into the left camera")

    def configure(self):
        self._stereo = None if self.calibration is None else \
            load_for_block(self, "calibration", self.calibration, stereo=True)

    def check(self):
        check_format(self.label, _FIELDS, param="label")

    def start(self):
        self._buf = None
        self._derive()

    def params_changed(self, names):
        self._derive()

    def _derive(self):
        self._color = tuple(float(c) for c in self.color)
        if self.calibration is not None and getattr(self, "_stereo", None) is None:
            self.configure()

    def output(self, image, centroids, xyz, bboxes, diameters_sq, index):
        if self._buf is None or self._buf.shape != image.shape:
            if not isinstance(image, np.ndarray) or image.ndim != 3 or image.dtype != np.uint8:
                raise self.error(f"input 'image' must be a uint8 H x W x 3 image, got "
                                 f"{describe(image)}")
            self._buf = reuse(None, image.shape, np.uint8)
        out = self._buf
        np.copyto(out, image)
        color = self._color
        t = self.thickness
        n = 0 if centroids is None else len(centroids)
        rows_c = np.asarray(centroids, dtype=float).reshape(n, -1).tolist() if n else []
        boxes = None if bboxes is None or len(bboxes) == 0 else \
            np.asarray(bboxes).reshape(len(bboxes), -1).astype(np.int64, copy=False).tolist()
        for k in range(n):
            u, v = rows_c[k][0], rows_c[k][1]
            if not (math.isfinite(u) and math.isfinite(v)):
                continue
            pu, pv = round(u * 16), round(v * 16)  # 4 fractional bits (shift=4)
            if self.draw_markers:
                cv2.drawMarker(out, (round(u), round(v)), color, cv2.MARKER_CROSS, 7, t)
            if self.draw_boxes and boxes is not None and k < len(boxes):
                x, y, w, h = boxes[k][:4]
                cv2.rectangle(out, (x, y), (x + w - 1, y + h - 1), color, t)
            if self.draw_circles and diameters_sq is not None and k < len(diameters_sq):
                r = math.sqrt(max(float(diameters_sq[k]), 0.0)) / 2
                cv2.circle(out, (pu, pv), round(r * 16), color, t, cv2.LINE_AA, 4)
        if xyz is not None and self.calibration is not None and len(xyz):
            pts = np.asarray(xyz, dtype=float).reshape(-1, 3)
            uv = self._stereo.left.project(self._stereo.rig_to_left(pts))
            for pu, pv in uv:
                if math.isfinite(pu) and math.isfinite(pv):
                    cv2.circle(out, (round(pu * 16), round(pv * 16)), 3 * 16, color, t,
                               cv2.LINE_AA, 4)
        if xyz is not None:
            rows = range(min(n, len(xyz))) if index is None else \
                [int(index)] if 0 <= int(index) < min(n, len(xyz)) else []
            for k in rows:
                x, y, z = (float(c) for c in xyz[k][:3])
                if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
                    continue
                u, v = float(centroids[k][0]), float(centroids[k][1])
                text = render(self.label, x=x, y=y, z=z, x_cm=100 * x, y_cm=100 * y,
                              z_cm=100 * z, i=k, u=u, v=v)
                # Beside the object, but kept inside the frame so no label is cut off.
                origin, scale = fit_label(text, (round(u) + 6, round(v) - 6), out.shape,
                                          self.font_scale, t)
                cv2.putText(out, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, color, t,
                            cv2.LINE_AA)
        return out
