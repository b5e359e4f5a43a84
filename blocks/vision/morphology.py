import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from ._buffers_and_checks import describe, int_pair, reuse

OPS = {"erode": cv2.MORPH_ERODE, "dilate": cv2.MORPH_DILATE,
       "open": cv2.MORPH_OPEN, "close": cv2.MORPH_CLOSE}
# Each operation as erosions and dilations; close then open is dilate, erode, erode,
# dilate, and the two erosions in the middle run as one pass of two iterations.
_PRIMITIVES = {"erode": ("erode",), "dilate": ("dilate",), "open": ("erode", "dilate"),
               "close": ("dilate", "erode")}
SHAPES = {"rect": cv2.MORPH_RECT, "ellipse": cv2.MORPH_ELLIPSE, "cross": cv2.MORPH_CROSS}


class Morphology(Block):
    """Binary (or grayscale) morphology: a sequence of erode, dilate, open, close.

    erode: min of the input under the structuring element's 1-cells; dilate: max under
    the reflected element; open = erode then dilate; close = dilate then erode, each with
    the same element (docs/semantics.md MO-1, MO-4). `ops` are applied in order: the thesis
    uses [close, open] (fill holes, then remove specks; MO-A shows the order matters).
    Borders (MO-5): OpenCV's default constant border is +inf for erosion and -inf for
    dilation, so pixels outside the image never erode an object touching the border and
    never grow one. The element is `kernel` = [width, height] of `shape` rect, ellipse or
    cross (cv2.getStructuringElement), anchored at its centre; for even sizes OpenCV's
    centre is n // 2 (0-based), one pixel from MATLAB's floor((n + 1) / 2) (MO-6): use odd
    sizes for MATLAB-identical results. An empty `ops` list passes the input through.

    The output is a buffer reused from tick to tick; the element is rebuilt when kernel or
    shape is tuned.

        clean: {type: Morphology, params: {ops: [close, open], kernel: [3, 3], shape: rect}}
    """

    releases_gil = True  # whole-image OpenCV calls
    inputs = (In("mask", kind="image", doc="uint8 H x W 0/255 mask (any 2-D image works)"),)
    outputs = (Out("mask", kind="image", initial=None,
                   doc="the mask after the ops, same shape and dtype"),)
    ops = Param("union", ["close", "open"], tunable=True,
                options=(Param("list", items=Param("choice", choices=tuple(OPS))),
                         Param("choice", choices=tuple(OPS))),
                doc="operations applied in order (one, or a list)")
    kernel = Param("vector", [3, 3], length=2, min=1, max=127, units="px", tunable=True,
                   doc="structuring element [width, height], integers from 1 to 127 (wider "
                       "than any mask cleaning needs; an ellipse costs about k^2 per pixel, "
                       "some 15 ms a pass at 320x240 and 127 px)")
    shape = Param("choice", "rect", choices=tuple(SHAPES), tunable=True,
                  doc="structuring element shape")

    def check(self):
        ops = self.ops
        if isinstance(ops, str):
            ops = [ops]
        if not isinstance(ops, (list, tuple)) or not all(
                isinstance(op, str) and op in OPS for op in ops):
            raise self.error(f"{ops!r} is not a list of operations", param="ops",
                             hint="give a list of erode, dilate, open, close, e.g. "
                                  "[close, open]")
        int_pair(self, "kernel", self.kernel)

    def _derive(self):
        ops = [self.ops] if isinstance(self.ops, str) else list(self.ops)
        steps: list[list] = []
        for primitive in (p for op in ops for p in _PRIMITIVES[op]):
            if steps and steps[-1][0] is (cv2.erode if primitive == "erode" else cv2.dilate):
                steps[-1][1] += 1
            else:
                steps.append([cv2.erode if primitive == "erode" else cv2.dilate, 1])
        self._codes = steps
        self._element = cv2.getStructuringElement(SHAPES[self.shape],
                                                  int_pair(self, "kernel", self.kernel))

    def params_changed(self, names):
        self._derive()

    def start(self):
        self._derive()
        self._bufs = [None, None]

    def output(self, mask):
        codes = self._codes
        if not codes:
            return mask
        bufs = self._bufs
        if bufs[0] is None or bufs[0].shape != mask.shape or bufs[0].dtype != mask.dtype:
            if not isinstance(mask, np.ndarray) or mask.ndim != 2:
                raise self.error(f"input 'mask' must be a 2-D image, got {describe(mask)}")
            bufs[0] = reuse(None, mask.shape, mask.dtype)
            bufs[1] = reuse(None, mask.shape, mask.dtype)
        element = self._element
        src = mask
        for i, (operation, iterations) in enumerate(codes):
            dst = bufs[i & 1]
            operation(src, element, dst=dst, iterations=iterations)
            src = dst
        return src
