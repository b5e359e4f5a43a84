import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from ._buffers_and_checks import describe, reuse

_SHIFT = 8  # fillPoly's fractional bits: vertices to 1/256 px
_MARGIN = 2  # px around the image on fillPoly's canvas
_LIMIT = 16384.0  # px: |vertex| * 2^_SHIFT fits int32 and float32 holds it exactly


class WorkspaceMask(Block):
    """Keep only the work space of an image: pixels outside `polygon` are set to `fill`.

    The seed paper colours the pixels outside the two cameras' common view so that no
    object is found there. `polygon` lists the work space's vertices [u, v] in px (u
    column, v row, pixel centres at integers: docs/vision-conventions.md), in order
    around a simple polygon (edges that do not cross). A pixel is inside, and keeps its
    value, when its centre is inside the polygon or on its outline (an edge or a vertex);
    every other pixel becomes `fill`, a grey level (for any image; a colour image gets
    it in every channel) or a colour [B, G, R]. The default 255, white, is the background
    of a Threshold with dark objects.

    cv2.fillPoly alone does not give this rule: it fills each row between the edges'
    crossings rounded to whole pixels and draws the outline too, so it also sets pixels
    whose centres lie up to about half a pixel outside a sloped edge. The mask is
    therefore cv2.fillPoly's (vertices to 1/256 px) with every pixel within 1.5 px of
    the outline decided again by cv2.pointPolygonTest (+1 inside, 0 on the outline, -1
    outside; it reads the vertices as float32, exact for vertices that are multiples of
    1/256 px, as they are drawn). It is computed on the first image and again when `polygon` is
    tuned or the image size changes, not per frame: a frame costs one masked copy
    (cv2.copyTo) into the output buffer, which holds `fill` outside and is reused from
    tick to tick.

    Ports: image (in), image (out, same shape and dtype). Sample time: inherited.
    Feedthrough: image.

        workspace: {type: WorkspaceMask, params: {polygon: [[40, 20], [311, 20], [311, 267]]}}
    """

    releases_gil = True  # a whole-image OpenCV copy
    inputs = (In("image", kind="image", doc="uint8 image, grey H x W or colour H x W x C"),)
    outputs = (Out("image", kind="image", initial=None,
                   doc="the image with every pixel outside the polygon set to fill"),)
    polygon = Param("matrix", min=-_LIMIT, max=_LIMIT, units="px", tunable=True,
                    doc="the work space's vertices [[u, v], ...], at least 3, in order")
    fill = Param("vector", [255], min=0, max=255, integer=True, units="grey level",
                 tunable=True, doc="the value outside: a grey level, or [B, G, R]")

    def check(self):
        vertices = self.polygon
        if vertices.shape[1] != 2 or vertices.shape[0] < 3:
            given = "no vertex" if vertices.size == 0 else f"{vertices.tolist()}"
            raise self.error(f"{given} is not a polygon", param="polygon",
                             hint="give at least three [u, v] vertices in px, e.g. "
                                  "[[0, 0], [351, 0], [351, 287], [0, 287]]")
        if len(self.fill) not in (1, 3):
            raise self.error(f"{self.fill.tolist()} is neither a grey level nor a colour",
                             param="fill", hint="give one grey level 0..255 (e.g. 255) or "
                                                "[B, G, R]")

    def start(self):
        self._inside = self._out = None

    def params_changed(self, names):
        if self._inside is not None and "polygon" in names:
            self._inside = self._workspace(*self._inside.shape)
        self._out = None  # painted again, and fill checked against the image, next frame

    def output(self, image):
        out = self._out
        if out is None or out.shape != image.shape or out.dtype != image.dtype:
            self._allocate(image)
        return cv2.copyTo(image, self._inside, self._out)

    def _workspace(self, rows: int, cols: int) -> np.ndarray:
        """The work space of a rows x cols image: uint8, 255 inside or on the outline."""
        vertices = np.asarray(self.polygon, dtype=float)
        # fillPoly clamps a row's span to the canvas, so a span wholly left of the image
        # would set its first column: draw on a canvas _MARGIN px larger, keep the middle
        fixed = [np.round((vertices + _MARGIN) * (1 << _SHIFT)).astype(np.int32)]
        canvas = np.zeros((rows + 2 * _MARGIN, cols + 2 * _MARGIN), np.uint8)
        cv2.fillPoly(canvas, fixed, 255, cv2.LINE_8, _SHIFT)
        near = np.zeros_like(canvas)
        cv2.polylines(near, fixed, True, 255, 3, cv2.LINE_8, _SHIFT)
        inside = canvas[_MARGIN:_MARGIN + rows, _MARGIN:_MARGIN + cols].copy()
        outline = vertices.astype(np.float32).reshape(-1, 1, 2)
        test = cv2.pointPolygonTest
        for v, u in zip(*np.nonzero(near[_MARGIN:_MARGIN + rows, _MARGIN:_MARGIN + cols])):
            inside[v, u] = 255 if test(outline, (float(u), float(v)), False) >= 0 else 0
        if not inside.any():
            self.warn(f"the polygon holds no pixel of the {cols} x {rows} image: every "
                      f"pixel is filled")
        return inside

    def _allocate(self, image):
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8 \
                or image.ndim not in (2, 3):
            raise self.error(f"input 'image' must be a uint8 H x W or H x W x C image, got "
                             f"{describe(image)}")
        channels = 1 if image.ndim == 2 else image.shape[2]
        if len(self.fill) != 1 and len(self.fill) != channels:
            raise self.error(f"fill {self.fill.astype(int).tolist()} has {len(self.fill)} "
                             f"values, the image {channels} channel(s)", param="fill",
                             hint="give one grey level, or one value per channel")
        if self._inside is None or self._inside.shape != image.shape[:2]:
            self._inside = self._workspace(*image.shape[:2])
        self._out = reuse(None, image.shape, np.uint8)
        value = self.fill.astype(int).tolist()
        self._out[...] = value[0] if len(value) == 1 else value
