import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from ._buffers_and_checks import describe


class BackgroundSuppression(Block):
    """Black out the background: every pixel whose colour lies within `tolerance` (in each
    channel) of the background colour, which is the frame's per-channel median.

    The median is taken afresh each frame, so it follows a panning camera (a background
    model learned per pixel would not: the scene moves under it) and the light level; it
    is the background's colour as long as the background fills more than half the frame.
    What is left is the object and whatever differs from the background; blacked-out
    pixels have value 0, below any HSV threshold's val band.

        suppress: {type: BackgroundSuppression, params: {tolerance: 30}}
    """

    inputs = (In("image", kind="image", doc="BGR image, uint8 H x W x 3"),)
    outputs = (Out("image", kind="image", initial=None,
                   doc="BGR image, uint8 H x W x 3, the background black"),)
    tolerance = Param("float", 30.0, min=0.0, max=255.0, units="DN", tunable=True,
                      doc="largest channel difference from the background colour that "
                          "is still background")

    def output(self, image):
        if not isinstance(image, np.ndarray) or image.ndim != 3 or image.dtype != np.uint8:
            raise self.error(f"input 'image' must be a uint8 BGR image, got {describe(image)}")
        background = np.median(image.reshape(-1, image.shape[2]), axis=0)
        near = (np.abs(image - background.astype(np.float32)) <= self.tolerance).all(axis=2)
        out = image.copy()
        out[near] = 0
        return out
