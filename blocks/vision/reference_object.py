import os

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

HUE_RANGE, SAT_RANGE = (0, 180), (0, 256)  # OpenCV's 8-bit HSV


def hs_histogram(hsv: np.ndarray, mask: np.ndarray, bins) -> np.ndarray:
    """The hue-saturation histogram of the masked pixels of an 8-bit HSV image, scaled
    to a largest bin of 255 (what cv2.calcBackProject reads as certainty); all zeros
    when the mask is empty. ObjectMatcher describes its candidates with the same."""
    hist = cv2.calcHist([hsv], [0, 1], mask, [int(bins[0]), int(bins[1])],
                        [*HUE_RANGE, *SAT_RANGE])
    return cv2.normalize(hist, None, 0, 255, cv2.NORM_MINMAX)


def outline_at(hsv: np.ndarray, histogram: np.ndarray, point) -> np.ndarray:
    """The outer contour, (N, 2) int32 [u, v], of the pixels of the histogram's colours
    (back-projection > 0) around `point`; (0, 2) when none encloses it."""
    back = cv2.calcBackProject([hsv], [0, 1], histogram, [*HUE_RANGE, *SAT_RANGE], 1)
    contours = cv2.findContours((back > 0).astype(np.uint8), cv2.RETR_EXTERNAL,
                                cv2.CHAIN_APPROX_NONE)[-2]
    for contour in contours:
        if cv2.pointPolygonTest(contour, tuple(float(c) for c in point), False) >= 0:
            return contour.reshape(-1, 2).astype(np.int32)
    return NO_OUTLINE


NO_OUTLINE = np.zeros((0, 2), np.int32)
NO_OUTLINE.setflags(write=False)


class ReferenceStore(Block):
    """The reference object's colour description, the stepper ranging paper's
    "database": stored from a preview frame, recognised later by ObjectMatcher.

    When `capture` turns true, the pixels of `image` inside roi = [x, y, w, h] that are
    coloured (saturation >= sat_min and value >= val_min; grey background and shadows are
    left out, as in OpenCV's CamShift sample) make the hue-saturation histogram
    (hs_histogram, bins [hue, saturation]); the object's shape is the outline of the
    pixels of those colours around the roi's centre (outline_at), which ObjectMatcher
    compares by Hu moments. With `file` (.npz) the stored histogram and outline are read
    at start when the file exists, and written at every capture, so an object stored
    once is known to later runs.
    Sample time: inherited. Feedthrough: image, capture.

        reference: {type: ReferenceStore, params: {roi: [150, 110, 20, 20]}}
    """

    inputs = (In("image", "image", doc="uint8 H x W x 3 BGR frame"),
              In("capture", "scalar", optional=True, default=False,
                 doc="store the object in roi when this turns true"))
    outputs = (Out("histogram", "array", initial=None,
                   doc="float32 hue x saturation histogram, largest bin 255 (zeros: none)"),
               Out("outline", "array", initial=NO_OUTLINE,
                   doc="(N, 2) int32 [u, v] outline of the object ((0, 2): none)"),
               Out("stored", "scalar", dtype="bool", doc="a reference is stored"))
    states = ("_histogram", "_outline", "_armed")
    roi = Param("vector", [150, 110, 20, 20], length=4, integer=True, min=0, units="px",
                doc="[x, y, w, h] of the object in the preview frame")
    bins = Param("vector", [30, 32], length=2, integer=True, min=1, max=256,
                 doc="[hue, saturation] bins")
    sat_min = Param("int", 60, min=0, max=255, doc="least saturation of an object pixel")
    val_min = Param("int", 32, min=0, max=255, doc="least value of an object pixel")
    file = Param("str", None, doc="optional .npz: read at start if it exists, written "
                                  "at each capture")

    def check(self):
        if self.roi[2] < 1 or self.roi[3] < 1:
            raise self.error(f"roi {list(self.roi)} is empty", param="roi",
                             hint="give a width and height of at least 1 px")

    def start(self):
        self._histogram = np.zeros((int(self.bins[0]), int(self.bins[1])), np.float32)
        self._outline = NO_OUTLINE
        self._armed = True
        if self.file and os.path.exists(self.file):
            with np.load(self.file) as data:
                stored = data["histogram"].astype(np.float32)
                outline = data["outline"].astype(np.int32).reshape(-1, 2)
            if stored.shape != self._histogram.shape:
                raise self.error(f"{self.file} holds a {stored.shape} histogram, not "
                                 f"{self._histogram.shape}", param="file",
                                 hint="give the bins it was stored with, or capture again")
            self._histogram, self._outline = stored, outline

    def _captured(self, image):
        x, y, w, h = (int(v) for v in self.roi)
        if y + h > image.shape[0] or x + w > image.shape[1]:
            raise self.error(f"roi {[x, y, w, h]} is outside the {image.shape[1]} x "
                             f"{image.shape[0]} image", param="roi")
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        mask = np.zeros(image.shape[:2], np.uint8)
        mask[y:y + h, x:x + w] = cv2.inRange(hsv[y:y + h, x:x + w],
                                             (0, self.sat_min, self.val_min),
                                             (180, 255, 255))
        if not mask.any():
            raise self.error(f"no coloured pixel in roi {[x, y, w, h]} at t = "
                             f"{self.time:g} s", param="roi",
                             hint="put the object in the roi, or lower sat_min / val_min")
        histogram = hs_histogram(hsv, mask, self.bins)
        return histogram, outline_at(hsv, histogram, (x + (w - 1) / 2, y + (h - 1) / 2))

    def output(self, image, capture=False):
        if capture and self._armed and image is not None:
            self._new = self._captured(image)
            return (*self._new, True)
        self._new = None
        return self._histogram, self._outline, bool(self._histogram.any())

    def update(self, image, capture=False):
        self._armed = not capture
        if self._new is not None:
            self._histogram, self._outline = self._new
            if self.file:
                np.savez(self.file, histogram=self._histogram, outline=self._outline)
