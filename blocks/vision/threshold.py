import math

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from ._buffers_and_checks import describe, reuse

_ADAPTIVE = {"mean": cv2.ADAPTIVE_THRESH_MEAN_C, "gaussian": cv2.ADAPTIVE_THRESH_GAUSSIAN_C}
# which side of the level is object: OpenCV's BINARY sets src > level, BINARY_INV the rest
_SIDE = {"bright": cv2.THRESH_BINARY, "dark": cv2.THRESH_BINARY_INV}


class Threshold(Block):
    """Threshold a grey image into a binary mask: a fixed level, Otsu's, or a local one.

    mask = 255 on the object's side of the level, else 0 (the mask convention of
    HSVThreshold and Morphology). With `objects` dark (the default: the seed paper's
    "black colors are objects") the object is image <= level; with bright it is
    image > level. The level is:
      fixed:    `level`, an integer grey level; level 255 with bright objects finds
                nothing, with dark objects everything.
      otsu:     Otsu's level t (cv2.THRESH_OTSU): the grey level maximising the
                between-class variance q0 q1 (m0 - m1)^2 of the classes image <= t and
                image > t, the smallest such t on ties; a uniform image gives 0.
      adaptive: per pixel T = m - offset, m the mean of the block_px x block_px
                neighbourhood rounded to a grey level (adaptive_method mean), or its
                Gaussian-weighted mean (gaussian: weights exp(-x^2 / 2 s^2), s = 0.3
                ((block_px - 1) / 2 - 1) + 0.8, OpenCV's fixed kernels for block_px <= 9,
                summed in 8-bit fixed point, which may round to the other grey level
                where the exact mean is within 0.15 of a half), borders replicated
                (cv2.adaptiveThreshold): dark objects are image <= m - offset, bright ones
                image > m - offset. A positive offset asks a dark object to be that much
                darker than its surroundings; the neighbourhood should be about twice an
                object's size, or its inside is compared with itself.
    The comparisons are OpenCV's: THRESH_BINARY (image > level) for bright objects,
    THRESH_BINARY_INV (not image > level) for dark ones, in all three methods.
    Output `level` is the level used: `level` (fixed), t (otsu), NaN (adaptive: one per
    pixel).

    The input is one grey plane, uint8 H x W: a camera's BGR image goes through a
    ColorConvert block (conversion BGR2GRAY, 0.299 R + 0.587 G + 0.114 B) first. The mask
    is a buffer reused from tick to tick.

    Ports: image (in), mask and level (out). Sample time: inherited. Feedthrough: image.

        binary: {type: Threshold, params: {method: otsu, objects: dark}}
    """

    releases_gil = True  # whole-image OpenCV calls
    inputs = (In("image", kind="image", doc="grey image, uint8 H x W"),)
    outputs = (Out("mask", kind="image", initial=None, doc="uint8 H x W 0/255 mask, 255 = object"),
               Out("level", kind="scalar", initial=math.nan,
                   doc="the level used (fixed's, Otsu's; NaN for adaptive)"))
    method = Param("choice", "fixed", choices=("fixed", "otsu", "adaptive"), tunable=True,
                   doc="fixed level, Otsu's level of each image, or a local mean minus offset")
    level = Param("int", 128, min=0, max=255, units="grey level", tunable=True,
                  doc="fixed: dark objects are image <= level, bright ones image > level")
    objects = Param("choice", "dark", choices=tuple(_SIDE), tunable=True,
                    doc="which side of the level is object: dark (<= level) or bright (>)")
    block_px = Param("int", 101, min=3, units="px", tunable=True,
                     doc="adaptive: side of the neighbourhood, odd")
    offset = Param("int", 10, min=-255, max=255, units="grey level", tunable=True,
                   doc="adaptive: subtracted from the neighbourhood's mean (OpenCV's C)")
    adaptive_method = Param("choice", "mean", choices=tuple(_ADAPTIVE), tunable=True,
                            doc="adaptive: plain mean or Gaussian-weighted mean")

    def check(self):
        if self.block_px % 2 == 0:
            raise self.error(f"{self.block_px} is even: the neighbourhood needs a centre "
                             f"pixel", param="block_px",
                             hint=f"give an odd size >= 3, e.g. {self.block_px + 1}")

    def start(self):
        self._mask = None

    def output(self, image):
        if self._mask is None or self._mask.shape != image.shape:
            self._allocate(image)
        side = _SIDE[self.objects]
        if self.method == "adaptive":
            cv2.adaptiveThreshold(image, 255, _ADAPTIVE[self.adaptive_method], side,
                                  self.block_px, self.offset, dst=self._mask)
            return self._mask, math.nan
        if self.method == "otsu":
            side |= cv2.THRESH_OTSU
        level, _ = cv2.threshold(image, self.level, 255, side, dst=self._mask)
        return self._mask, float(level)

    def _allocate(self, image):
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 2:
            colour = isinstance(image, np.ndarray) and image.ndim == 3
            raise self.error(f"input 'image' must be a uint8 H x W grey image, got "
                             f"{describe(image)}",
                             hint="put a ColorConvert block (conversion: BGR2GRAY, or "
                                  "RGB2GRAY for RGB input) before it" if colour else
                                  "give one uint8 grey plane")
        self._mask = reuse(None, image.shape, np.uint8)
