import math

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from .reference_object import HUE_RANGE, SAT_RANGE, hs_histogram

METRICS = {"correlation": cv2.HISTCMP_CORREL, "bhattacharyya": cv2.HISTCMP_BHATTACHARYYA}


class ObjectMatcher(Block):
    """Find the stored reference object (ReferenceStore's histogram and outline) in a
    frame by its colour and shape, with a score and a threshold.

    The reference histogram is back-projected onto the frame (cv2.calcBackProject); the
    pixels of at least backproject_min are candidates, and each of the `candidates`
    largest outer contours of at least min_area px is filled and described by its own
    hue-saturation histogram (hs_histogram), compared with the reference by
    cv2.compareHist: `correlation` (1: the same colour distribution) or `bhattacharyya`
    (scored 1 - distance, 1: the same). With `outline` connected and not empty, the
    shape of a candidate of at least shape_min_area px is compared too: shape_distance
    is cv2.matchShapes' I1 distance between the Hu moments of the two contours (0: the
    same shape at any size and rotation; drawn, a disc against a square is 0.03, against
    a 2:1 ellipse 0.17), and a candidate farther than shape_max is not the object.
    Smaller candidates are too few pixels for their moments to tell (the simulated ball
    at 4 px radius in noise: median 0.03, 1 % above 0.25); their shape is not judged.
    The best-scoring candidate of the right shape is the match; found when its score >=
    threshold. u, v: the centroid
    of its filled contour (pixel centres at integers, docs/vision-conventions.md), NaN
    unless found.
    Sample time: inherited. Feedthrough: image, reference, outline.

        match: {type: ObjectMatcher, params: {threshold: 0.6, min_area: 6}}
    """

    inputs = (In("image", "image", doc="uint8 H x W x 3 BGR frame"),
              In("reference", "array", doc="ReferenceStore's histogram (zeros: none)"),
              In("outline", "array", optional=True, default=None,
                 doc="ReferenceStore's outline (none or empty: colour alone)"))
    outputs = (Out("found", "scalar", dtype="bool", doc="the best score is >= threshold"),
               Out("score", "scalar", doc="the best candidate's score (0: none)"),
               Out("u", "scalar", initial=math.nan, doc="match centroid column, px"),
               Out("v", "scalar", initial=math.nan, doc="match centroid row, px"),
               Out("bbox", "vector", initial=np.zeros(4), doc="match [x, y, w, h], px"),
               Out("shape_distance", "scalar", doc="the match's Hu-moment distance to "
                                                   "the outline (0 without one)"))
    threshold = Param("float", 0.6, min=-1.0, max=1.0, tunable=True,
                      doc="least score of a match")
    metric = Param("choice", "correlation", choices=tuple(METRICS),
                   doc="histogram comparison")
    backproject_min = Param("int", 32, min=1, max=255, tunable=True,
                            doc="least back-projection of a candidate pixel")
    min_area = Param("float", 6.0, min=0.0, units="px^2", tunable=True,
                     doc="smallest candidate contour area")
    candidates = Param("int", 5, min=1, max=100, doc="largest contours scored per frame")
    shape_max = Param("float", 0.05, min=0.0, tunable=True,
                      doc="largest shape_distance of the object")
    shape_min_area = Param("float", 150.0, min=0.0, units="px^2", tunable=True,
                           doc="smallest candidate whose shape is judged")

    def output(self, image, reference, outline=None):
        none = False, 0.0, math.nan, math.nan, np.zeros(4), 0.0
        if reference is None or not np.any(reference):
            return none
        ref = np.asarray(reference, np.float32)
        shape = None if outline is None or len(outline) < 3 else \
            np.asarray(outline, np.int32).reshape(-1, 1, 2)
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        back = cv2.calcBackProject([hsv], [0, 1], ref, [*HUE_RANGE, *SAT_RANGE], 1)
        mask = (back >= self.backproject_min).astype(np.uint8)
        contours = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)[-2]
        contours = sorted((c for c in contours if cv2.contourArea(c) >= self.min_area),
                          key=cv2.contourArea, reverse=True)[:self.candidates]
        best = None
        for contour in contours:
            region = np.zeros_like(mask)
            cv2.drawContours(region, [contour], -1, 1, thickness=cv2.FILLED)
            score = cv2.compareHist(ref, hs_histogram(hsv, region, ref.shape),
                                    METRICS[self.metric])
            score = 1.0 - score if self.metric == "bhattacharyya" else score
            distance = 0.0 if shape is None else \
                cv2.matchShapes(contour, shape, cv2.CONTOURS_MATCH_I1, 0.0)
            judged = cv2.contourArea(contour) >= self.shape_min_area
            key = (not judged or distance <= self.shape_max, score)
            if best is None or key > best[0]:
                best = key, score, distance, region, contour
        if best is None:
            return none
        (shaped, _), score, distance, region, contour = best
        bbox = np.array(cv2.boundingRect(contour), float)
        if not shaped or score < self.threshold:
            return False, float(score), math.nan, math.nan, bbox, float(distance)
        m = cv2.moments(region, binaryImage=True)
        return (True, float(score), m["m10"] / m["m00"], m["m01"] / m["m00"], bbox,
                float(distance))
