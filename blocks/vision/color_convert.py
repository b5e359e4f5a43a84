import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from ._buffers_and_checks import describe, reuse

# conversion -> (OpenCV code, input channels, output channels)
CONVERSIONS = {
    "BGR2RGB": (cv2.COLOR_BGR2RGB, 3, 3),
    "RGB2BGR": (cv2.COLOR_RGB2BGR, 3, 3),
    "BGR2HSV": (cv2.COLOR_BGR2HSV, 3, 3),
    "RGB2HSV": (cv2.COLOR_RGB2HSV, 3, 3),
    "HSV2BGR": (cv2.COLOR_HSV2BGR, 3, 3),
    "BGR2GRAY": (cv2.COLOR_BGR2GRAY, 3, 1),
    "RGB2GRAY": (cv2.COLOR_RGB2GRAY, 3, 1),
    "BGR2YCrCb": (cv2.COLOR_BGR2YCrCb, 3, 3),
    "BGR2Lab": (cv2.COLOR_BGR2Lab, 3, 3),
    "GRAY2BGR": (cv2.COLOR_GRAY2BGR, 1, 3),
}


class ColorConvert(Block):
    """Colour space conversion of an image: image_out = cvtColor(image, conversion).

    OpenCV's `cv2.cvtColor` with OpenCV's 8-bit scales (docs/semantics.md CS-3): for uint8
    input, HSV has H = hue_deg / 2 in 0..179, S and V in 0..255; a computed hue of 180
    wraps to 0. Gray is 0.299 R + 0.587 G + 0.114 B. Lab and YCrCb are OpenCV's 8-bit
    encodings. Float32 input is converted too (HSV then has H in degrees 0..360, S and V in
    0..1). Channel order matters: BGR is the engine's colour order; RGB2* serve
    images that come in RGB (MATLAB order), where a swapped order turns red into blue.

    The output is a buffer reused from tick to tick. `conversion` cannot be tuned: it can
    change the output shape.

        hsv: {type: ColorConvert, params: {conversion: BGR2HSV}}
    """

    releases_gil = True  # whole-image OpenCV calls
    inputs = (In("image", kind="image", doc="colour image (BGR unless the conversion says), "
                                            "H x W x 3 (H x W for GRAY2BGR)"),)
    outputs = (Out("image", kind="image", initial=None,
                   doc="converted image, same dtype, H x W x 3 (H x W for *2GRAY)"),)
    conversion = Param("choice", "BGR2HSV", choices=tuple(CONVERSIONS),
                       doc="source2destination colour space, OpenCV naming")

    def start(self):
        self._buf = None
        self._code, self._cin, self._cout = CONVERSIONS[self.conversion]

    def output(self, image):
        shape = image.shape
        if self._buf is None or self._buf.shape[:2] != shape[:2] or \
                self._buf.dtype != image.dtype:
            self._buf = self._allocate(image)
        return cv2.cvtColor(image, self._code, dst=self._buf)

    def _allocate(self, image):
        if not isinstance(image, np.ndarray) or image.ndim not in (2, 3):
            raise self.error(f"input 'image' must be an image array, got {describe(image)}")
        channels = 1 if image.ndim == 2 else image.shape[2]
        if channels != self._cin:
            raise self.error(f"{self.conversion} needs a {self._cin}-channel image, got "
                             f"{describe(image)}", param="conversion")
        h, w = image.shape[:2]
        shape = (h, w) if self._cout == 1 else (h, w, self._cout)
        return reuse(None, shape, image.dtype)
