import math

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from .reference_object import HUE_RANGE, SAT_RANGE, hs_histogram

METRICS = {"correlation": cv2.HISTCMP_CORREL, "bhattacharyya": cv2.HISTCMP_BHATTACHARYYA}


class ObjectMatcher(Block):
    """Find the stored reference object (ReferenceStore's histogram) in a frame by its
    colour, with a score and a threshold.

    The reference histogram is back-projected onto the frame (cv2.calcBackProject); the
    pixels of at least backproject_min are candidates, and each of the `candidates`
    largest outer contours of at least min_area px is filled and described by its own
    hue-saturation histogram (hs_histogram), compared with the reference by
    cv2.compareHist: `correlation` (1: the same colour distribution) or `bhattacharyya`
    (scored 1 - distance, 1: the same). The best candidate is the match; found when its
    score >= threshold. u, v: the centroid of its filled contour (pixel centres at
    integers, docs/vision-conventions.md), NaN unless found.
    Sample time: inherited. Feedthrough: image, reference.

        match: {type: ObjectMatcher, params: {threshold: 0.6, min_area: 6}}
    """

    inputs = (In("image", "image", doc="uint8 H x W x 3 BGR frame"),
              In("reference", "array", doc="ReferenceStore's histogram (zeros: none)"))
    outputs = (Out("found", "scalar", dtype="bool", doc="the best score is >= threshold"),
               Out("score", "scalar", doc="the best candidate's score (0: none)"),
               Out("u", "scalar", initial=math.nan, doc="match centroid column, px"),
               Out("v", "scalar", initial=math.nan, doc="match centroid row, px"),
               Out("bbox", "vector", initial=np.zeros(4), doc="match [x, y, w, h], px"))
    threshold = Param("float", 0.6, min=-1.0, max=1.0, tunable=True,
                      doc="least score of a match")
    metric = Param("choice", "correlation", choices=tuple(METRICS),
                   doc="histogram comparison")
    backproject_min = Param("int", 32, min=1, max=255, tunable=True,
                            doc="least back-projection of a candidate pixel")
    min_area = Param("float", 6.0, min=0.0, units="px^2", tunable=True,
                     doc="smallest candidate contour area")
    candidates = Param("int", 5, min=1, max=100, doc="largest contours scored per frame")

    def output(self, image, reference):
        none = False, 0.0, math.nan, math.nan, np.zeros(4)
        if reference is None or not np.any(reference):
            return none
        ref = np.asarray(reference, np.float32)
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        back = cv2.calcBackProject([hsv], [0, 1], ref, [*HUE_RANGE, *SAT_RANGE], 1)
        mask = (back >= self.backproject_min).astype(np.uint8)
        contours = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[-2]
        contours = sorted((c for c in contours if cv2.contourArea(c) >= self.min_area),
                          key=cv2.contourArea, reverse=True)[:self.candidates]
        best = None
        for contour in contours:
            region = np.zeros_like(mask)
            cv2.drawContours(region, [contour], -1, 1, thickness=cv2.FILLED)
            score = cv2.compareHist(ref, hs_histogram(hsv, region, ref.shape),
                                    METRICS[self.metric])
            score = 1.0 - score if self.metric == "bhattacharyya" else score
            if best is None or score > best[0]:
                best = score, region, contour
        if best is None:
            return none
        score, region, contour = best
        m = cv2.moments(region, binaryImage=True)
        bbox = np.array(cv2.boundingRect(contour), float)
        if score < self.threshold:
            return False, float(score), math.nan, math.nan, bbox
        return True, float(score), m["m10"] / m["m00"], m["m01"] / m["m00"], bbox
