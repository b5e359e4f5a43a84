import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out

from ._buffers_and_checks import describe


class FlickerFilter(Block):
    """Take mains flicker out of a frame: every row scaled so its median brightness is the
    frame's.

    Fluorescent light pulses at twice the mains frequency; a rolling shutter reads each
    row at its own time, so the pulse shows as horizontal bands of gain g(v) (the whole
    frame brighter or darker without a rolling shutter). A row's median is of the
    background (an object covers less than half of a row), so dividing each row by its
    median brightness (the grey level, cv2.COLOR_BGR2GRAY) and multiplying by the median
    of those medians undoes g(v) for every pixel of the row, the object's included.
    Hue and saturation do not change under a gain; the value channel, and so an HSV
    threshold's val band, would. Rows of median 0 are left as they are.

        deflicker: {type: FlickerFilter}
    """

    inputs = (In("image", kind="image", doc="BGR image, uint8 H x W x 3"),)
    outputs = (Out("image", kind="image", initial=None,
                   doc="BGR image, uint8 H x W x 3, each row's gain equalised"),)

    def output(self, image):
        if not isinstance(image, np.ndarray) or image.ndim != 3 or image.dtype != np.uint8:
            raise self.error(f"input 'image' must be a uint8 BGR image, got {describe(image)}")
        rows = np.median(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), axis=1)
        gain = np.ones_like(rows)
        lit = rows > 0
        gain[lit] = np.median(rows) / rows[lit]
        return np.clip(image * gain[:, None, None].astype(np.float32) + 0.5, 0,
                       255).astype(np.uint8)
