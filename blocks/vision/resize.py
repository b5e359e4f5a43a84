import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from ._buffers_and_checks import describe, reuse

INTERPOLATIONS = {"nearest": cv2.INTER_NEAREST, "linear": cv2.INTER_LINEAR,
                  "area": cv2.INTER_AREA, "cubic": cv2.INTER_CUBIC,
                  "lanczos": cv2.INTER_LANCZOS4}


class Resize(Block):
    """Resize an image: cv2.resize to width x height, or by a scale factor.

    Size: width and height both > 0 give that size; one of them > 0 (the other 0) keeps
    the aspect ratio (the other side rounded); both 0 use scale: round(W scale) x
    round(H scale), at least 1 x 1. Interpolation: nearest, linear (bilinear), area (pixel
    area averaging: best for shrinking), cubic, lanczos (OpenCV's INTER_*). Pixel centres
    map as OpenCV does: u_out = (u_in + 0.5) * W_out / W_in - 0.5.

    The output is a buffer reused from tick to tick.

        half: {type: Resize, params: {scale: 0.5, interpolation: area}}
    """

    releases_gil = True  # whole-image OpenCV calls
    inputs = (In("image", kind="image", doc="any H x W or H x W x C image"),)
    outputs = (Out("image", kind="image", initial=None, doc="resized image"),)
    width = Param("int", 0, min=0, max=16384, units="px", tunable=True,
                  doc="output width (0: see doc; at most 16384 px, the largest camera "
                      "resolution servolink accepts)")
    height = Param("int", 0, min=0, max=16384, units="px", tunable=True,
                   doc="output height (0: see doc; at most 16384 px)")
    scale = Param("float", 1.0, min=0.0, strict_min=True, max=8.0, tunable=True,
                  doc="factor for both sides when width and height are 0 (at most 8: a "
                      "1920x1080 frame becomes 15360x8640, 400 MB)")
    interpolation = Param("choice", "linear", choices=tuple(INTERPOLATIONS), tunable=True,
                          doc="OpenCV interpolation")

    def start(self):
        self._buf = None
        self._key = None

    def params_changed(self, names):
        self._key = None

    def _size(self, h, w):
        if self.width and self.height:
            return self.width, self.height
        if self.width:
            return self.width, max(1, round(h * self.width / w))
        if self.height:
            return max(1, round(w * self.height / h)), self.height
        return max(1, round(w * self.scale)), max(1, round(h * self.scale))

    def output(self, image):
        key = (image.shape, image.dtype)
        if key != self._key:
            if not isinstance(image, np.ndarray) or image.ndim not in (2, 3):
                raise self.error(f"input 'image' must be an image array, got {describe(image)}")
            w, h = self._size(*image.shape[:2])
            self._dsize = (w, h)
            self._buf = reuse(self._buf, (h, w) + image.shape[2:], image.dtype)
            self._interp = INTERPOLATIONS[self.interpolation]
            self._key = key
        return cv2.resize(image, self._dsize, dst=self._buf, interpolation=self._interp)
