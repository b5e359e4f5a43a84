import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from ._buffers_and_checks import describe, reuse


class Blur(Block):
    """Smooth an image: Gaussian, box (mean) or median filter of ksize x ksize.

    gaussian: cv2.GaussianBlur with standard deviation sigma (px; 0 derives it from ksize
      as OpenCV does: 0.3 ((ksize - 1) / 2 - 1) + 0.8);
    box: the mean over the ksize x ksize window (cv2.blur, weights 1 / ksize^2);
    median: the median over the window (cv2.medianBlur; ksize odd; on float32 images only
      3 or 5).
    Borders: mirrored without repeating the edge pixel (OpenCV BORDER_REFLECT_101) for
    gaussian and box, replicated for median. uint8 results are rounded.

    The output is a buffer reused from tick to tick.

        smooth: {type: Blur, params: {kind: gaussian, ksize: 5, sigma: 1.2}}
    """

    releases_gil = True  # whole-image OpenCV calls
    inputs = (In("image", kind="image", doc="image, H x W or H x W x C"),)
    outputs = (Out("image", kind="image", initial=None,
                   doc="smoothed image, same shape and dtype"),)
    kind = Param("choice", "gaussian", choices=("gaussian", "box", "median"), tunable=True,
                 doc="filter")
    ksize = Param("int", 3, min=1, max=255, units="px", tunable=True,
                 doc="window side (odd for gaussian and median)")
    sigma = Param("float", 0.0, min=0.0, max=255.0, units="px", tunable=True,
                  doc="Gaussian standard deviation (0: from ksize; at most 255 px, the "
                      "largest window: the window, not sigma, sets the cost)")

    def check(self):
        if self.kind in ("gaussian", "median") and self.ksize % 2 == 0:
            raise self.error(f"{self.ksize} is even, {self.kind} needs an odd window",
                             param="ksize", hint="give an odd ksize: 1, 3, 5, ...")

    def start(self):
        self._buf = None

    def output(self, image):
        buf = self._buf
        if buf is None or buf.shape != image.shape or buf.dtype != image.dtype:
            if not isinstance(image, np.ndarray) or image.ndim not in (2, 3):
                raise self.error(f"input 'image' must be an image array, got {describe(image)}")
            if self.kind == "median" and image.dtype != np.uint8 and self.ksize > 5:
                raise self.error(f"median of ksize {self.ksize} needs a uint8 image, got "
                                 f"{describe(image)}", param="ksize", hint="use 3 or 5")
            buf = self._buf = reuse(None, image.shape, image.dtype)
        k = self.ksize
        if self.kind == "gaussian":
            return cv2.GaussianBlur(image, (k, k), self.sigma, dst=buf)
        if self.kind == "box":
            return cv2.blur(image, (k, k), dst=buf)
        return cv2.medianBlur(image, k, dst=buf)
