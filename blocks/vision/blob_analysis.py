import math

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from ._buffers_and_checks import describe, reuse
from ._coverage import Scratch, unmixed_moments

_CENTROIDS = ("auto", "binary", "weighted", "unmixed", "extent")
_EMPTY2 = np.zeros((0, 2))
_EMPTY4 = np.zeros((0, 4), np.int32)
_EMPTY = np.zeros(0)
for _a in (_EMPTY2, _EMPTY4, _EMPTY):
    _a.setflags(write=False)


def _alone(boxes: list[tuple[int, int, int, int]]) -> list[bool]:
    """For each box [x, y, w, h], whether it meets no other box of the list."""
    k = len(boxes)
    if k < 2:
        return [True] * k
    if k > 64:  # the pairwise test grows as k^2: let connectedComponents decide
        return [False] * k
    alone = [True] * k
    for i in range(k):  # plain loops: a few boxes cost less than numpy's calls
        x0, y0, w, h = boxes[i]
        x1, y1 = x0 + w, y0 + h
        for j in range(i + 1, k):
            u0, v0, uw, vh = boxes[j]
            if u0 < x1 and x0 < u0 + uw and v0 < y1 and y0 < v0 + vh:
                alone[i] = alone[j] = False
    return alone


def _nearest_contour_angle(pix: np.ndarray, cu: float, cv: float) -> float:
    """The seed paper's orientation of one blob, in deg: the argument of the offset from
    (cu, cv) (in pix's coordinates) to the nearest centre of a pixel of the blob's outer
    contour, the first in OpenCV's order on ties, counter-clockwise as seen (x = u,
    y = -v), folded into (-90, 90]."""
    contours, _ = cv2.findContours(pix, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    points = np.concatenate(contours).reshape(-1, 2)
    du = points[:, 0] - cu
    dv = points[:, 1] - cv
    k = int(np.argmin(du * du + dv * dv))
    angle = math.degrees(math.atan2(-dv[k], du[k]))
    if angle > 90.0:  # a gripper closing along a line cannot tell theta from theta + 180
        return angle - 180.0
    if angle <= -90.0:
        return angle + 180.0
    return angle


class BlobAnalysis(Block):
    """Connected blobs of a mask and their statistics (Simulink Blob Analysis, 0-based).

    Blobs are the connected components of the nonzero pixels (`connectivity` 4 or 8).
    Blobs with area outside [min_area, max_area], and with exclude_border those whose
    bounding box touches the image edge, are dropped (they do not count). The rest are
    sorted by `order` (docs/semantics.md BA-5) and the first `max_blobs` are reported:
      column_major: by first pixel met scanning down columns, left to right (MATLAB
                    bwlabel / Simulink order): smallest u, then smallest v in that column;
      row_major:    by first pixel met scanning along rows (OpenCV order): smallest v,
                    then smallest u in that row;
      area_desc:    largest area first, ties in column-major order.
    Per blob, with its pixels p = (u, v) (u column, v row, 0-based, pixel centres at
    integers; docs/vision-conventions.md):
      area A = pixel count;  centroid = mean of (u, v);  bbox = [x, y, w, h], (x, y) the
      upper-left pixel;  diameters_sq = 4 A / pi;  from the normalised second central
      moments with the +1/12 pixel term, uu = mu20/A + 1/12, vv = mu02/A + 1/12,
      uv = mu11/A, D = sqrt((uu - vv)^2 + 4 uv^2):  major_axes = 2 sqrt(2) sqrt(uu + vv + D),
      minor_axes = 2 sqrt(2) sqrt(uu + vv - D) (regionprops), orientations =
      -atan2(2 uv, uu - vv) / 2 in [-pi/2, pi/2], the major axis' angle from +u toward -v
      (counter-clockwise on screen).
    Weighted (input `weight` connected and not None, e.g. HSVThreshold's soft weight):
    the centroid and the area use the weight image over the blob's pixels dilated by
    `edge_px` (a (2 edge_px + 1) square; pixels of other blobs excluded), so partly
    covered edge pixels outside the binary mask count by their weight:
      centroid = sum(w p) / sum(w),  areas = sum(w)  (and diameters_sq = 4 areas / pi).
    This removes the binary mask's quantisation bias (~0.2 px rms on a 2.5 px radius
    disc) down to ~0.01 px. bbox and the ellipse statistics stay binary. A blob whose
    weights sum to 0 keeps its binary centroid and area.
    Unmixed (input `image`: the colour image the mask came from, H x W x C or H x W):
    the weights are each edge pixel's coverage by
    local linear unmixing (blocks/vision/_coverage.py): pixels at least `edge_px` inside
    the blob count 1, pixels within `edge_px` of it a = (p - b).d / (c - b).d in [0, 1],
    c the blob's interior mean colour, b the mean of the surely-background pixels within
    edge_px + background_px, d the blob's colour minus its surroundings' (edge_px 0: the
    binary centroid); nearly
    covered pixels next to the mask join the blob, and a partly covered pixel counts at
    the centre of its covered part. Unlike a hue or chroma weight this does not depend on
    the background's colour or on where the edge falls between pixel centres
    (docs/vision-conventions.md, "Sub-pixel centroids": 0.003-0.012 px rms per view over
    the accuracy study's clutter, against 0.015-0.033 px for the chroma weight), at about
    5 x the binary path's cost (0.5 ms a view for the thesis's five balls at 320x240,
    3.4 ms at 1920x1080).
    Extent (the seed paper's "extreme positions of all elements"): the centre of the
    blob's pixel extent, ((u_min + u_max) / 2, (v_min + v_max) / 2) over its pixels, i.e.
    the bounding box's centre (x + (w - 1) / 2, y + (h - 1) / 2); it does not depend on
    the blob's shape or orientation, only on its extreme pixels. Areas stay binary.
    `centroids` chooses: binary, weighted (needs `weight`), unmixed (needs `image`),
    extent, or auto: unmixed when `image` is connected, else weighted when a weight
    arrives, else binary. A weighted or unmixed choice whose input is None at run time is
    binary.
    contour_angles (deg; computed only with the `contour_angles` parameter true, else NaN
    per blob, so the other outputs cost nothing more): the seed paper's orientation, the
    argument of the offset from the blob's reported centroid (whichever `centroids` gives)
    to the nearest point of its outer contour (cv2.findContours, CHAIN_APPROX_NONE: the
    centres of the blob's boundary pixels; the first in OpenCV's order on ties), with
    x = u and y = -v (counter-clockwise as seen, as orientations), folded into (-90, 90]:
    a parallel gripper is the same after a half turn. For an elongated blob the nearest
    contour point lies across the long side, so the angle is the SHORT axis' direction:
    for a rectangle, contour_angle = orientation (in deg) +- 90 up to pixel noise. The
    noise is large on small blobs: the nearest boundary pixel may sit about sqrt(2 n) px
    along the edge from the perpendicular's foot (n the centroid's distance to the edge),
    measured up to 25 deg off (10 deg rms) on a 30 x 12 px rectangle, 13 deg (5.5 deg
    rms) on 80 x 30, where orientations is within 1 deg.

    Implementation: 8-connectivity finds blobs by their outer contours
    (cv2.findContours, RETR_CCOMP) and takes exact pixel statistics on each blob's
    bounding box only; 4-connectivity (or very many blobs, or method: labels) labels the
    image with cv2.connectedComponentsWithStats. Both give identical results.

        blobs: {type: BlobAnalysis, params: {min_area: 4, max_blobs: 10, order: column_major}}
    """

    inputs = (In("mask", kind="image", doc="uint8 H x W mask, nonzero = object"),
              In("weight", kind="image", optional=True, default=None,
                 doc="float32 H x W soft weight in [0, 1] for sub-pixel centroids"),
              In("image", kind="image", optional=True, default=None,
                 doc="the colour image the mask came from, for unmixed sub-pixel centroids"))
    outputs = (Out("count", kind="scalar", dtype="int", doc="number of blobs reported (int)"),
               Out("centroids", kind="array", initial=_EMPTY2, doc="M x 2 float64 [u, v] px"),
               Out("areas", kind="vector", initial=_EMPTY,
                   doc="M float64 pixel counts (or sum of weight), px^2"),
               Out("bboxes", kind="array", initial=_EMPTY4, doc="M x 4 int32 [x, y, w, h]"),
               Out("diameters_sq", kind="vector", initial=_EMPTY,
                   doc="M float64 values 4 A / pi, px^2"),
               Out("major_axes", kind="vector", initial=_EMPTY,
                   doc="M float64 ellipse major axes, px"),
               Out("minor_axes", kind="vector", initial=_EMPTY,
                   doc="M float64 ellipse minor axes, px"),
               Out("orientations", kind="vector", initial=_EMPTY,
                   doc="M float64 major-axis angles, rad, counter-clockwise from +u"),
               Out("contour_angles", kind="vector", initial=_EMPTY,
                   doc="M float64 angles of the nearest contour point, deg in (-90, 90] "
                       "(NaN unless the contour_angles parameter is true)"))
    min_area = Param("float", 0.0, min=0.0, units="px^2", tunable=True,
                     doc="smallest area kept (pixel count)")
    max_area = Param("float", math.inf, min=0.0, units="px^2", tunable=True,
                     doc="largest area kept (pixel count)")
    max_blobs = Param("int", 50, min=1, tunable=True, doc="most blobs reported (after order)")
    order = Param("choice", "column_major", choices=("column_major", "row_major", "area_desc"),
                  tunable=True, doc="order of the rows (docs/semantics.md BA-5)")
    exclude_border = Param("bool", False, tunable=True,
                           doc="drop blobs whose bounding box touches the image border")
    connectivity = Param("int", 8, tunable=True, doc="4 or 8")
    edge_px = Param("int", 1, min=0, max=16, units="px", tunable=True,
                    doc="how far outside the mask weighted edge pixels count")
    background_px = Param("int", 1, min=1, max=16, units="px", tunable=True,
                          doc="unmixed: how far beyond the edge band the background is read")
    centroids = Param("choice", "auto", choices=_CENTROIDS, tunable=True,
                      doc="binary, weighted (input weight), unmixed (input image), or auto: "
                          "unmixed if image is connected, else weighted if given")
    method = Param("choice", "auto", choices=("auto", "contours", "labels"),
                   doc="auto: contours for 8-connectivity, labels for 4 or very many blobs")
    contour_angles = Param("bool", False, tunable=True,
                           doc="compute the contour_angles output (else NaN per blob)")

    def configure(self):
        self._check_centroid_inputs()

    def _check_centroid_inputs(self):
        for choice, port in (("weighted", "weight"), ("unmixed", "image")):
            if self.centroids == choice and port not in self.connected:
                raise self.error(f"centroids: {choice} needs input '{port}', which is not "
                                 f"connected", param="centroids",
                                 hint=f"connect {port}, or choose "
                                      f"{' or '.join(c for c in _CENTROIDS if c != choice)}")

    def check(self):
        if self.connected:  # a running block's tuning; at construction configure() checks
            self._check_centroid_inputs()
        if self.connectivity not in (4, 8):
            raise self.error(f"{self.connectivity} is not a connectivity", param="connectivity",
                             hint="give 4 or 8")
        if self.min_area > self.max_area:
            raise self.error(f"min_area ({self.min_area:g}) is greater than max_area "
                             f"({self.max_area:g})", param="min_area",
                             hint="give min_area <= max_area")
        if self.method == "contours" and self.connectivity == 4:
            raise self.error("contours find 8-connected blobs only", param="method",
                             hint="use method auto or labels with connectivity 4")

    def _derive(self):
        e = self.edge_px
        self._ring = np.ones((2 * e + 1, 2 * e + 1), np.uint8)

    def params_changed(self, names):
        self._derive()

    def start(self):
        self._derive()
        self._scratch = Scratch()
        self._labels = None
        self._shape = None

    # -- finding blobs ------------------------------------------------------------------
    def output(self, mask, weight, image=None):
        if mask.shape != self._shape:
            self._new_shape(mask, weight)
        for name, value in (("weight", weight), ("image", image)):
            if value is not None and (not isinstance(value, np.ndarray)
                                      or value.shape[:2] != mask.shape):
                raise self.error(f"input '{name}' is {describe(value)}, the mask is "
                                 f"{mask.shape}: they must be the same size")
        found = None
        if self.connectivity == 8 and self.method != "labels":
            found = self._by_contours(mask)
        if found is None:
            found = self._by_labels(mask)
        if not found:
            return 0, _EMPTY2, _EMPTY, _EMPTY4, _EMPTY, _EMPTY, _EMPTY, _EMPTY, _EMPTY
        if len(found) > 1:
            self._sort(found)
        del found[self.max_blobs:]
        return self._statistics(found, mask, weight, image)

    def _new_shape(self, mask, weight):
        if not isinstance(mask, np.ndarray) or mask.ndim != 2 or mask.dtype != np.uint8:
            raise self.error(f"input 'mask' must be a uint8 H x W mask, got {describe(mask)}")
        self._shape = mask.shape
        h, w = mask.shape
        self._contour_limit = 200 + h * w // 1000  # beyond this many, labelling is faster

    def _primary(self, blob):
        x, y, _w, _h, area, _pix = blob
        if self.order == "column_major":
            return x
        if self.order == "row_major":
            return y
        return (-area, x)

    def _first_pixel(self, blob):
        """The tie-break of the order: the first pixel's row in the blob's first column
        (column_major, area_desc) or its column in the first row (row_major)."""
        x, y, _w, _h, _area, pix = blob
        if self.order == "row_major":
            return x + int(pix[0].argmax())
        return y + int(pix[:, 0].argmax())

    def _sort(self, found):
        """Sort in place by the order; the first pixels are looked at only for ties."""
        keys = [self._primary(b) for b in found]
        if len(set(keys)) < len(keys):
            keys = [(k, self._first_pixel(b)) for k, b in zip(keys, found)]
        order = sorted(range(len(found)), key=keys.__getitem__)
        found[:] = [found[i] for i in order]

    def _keep(self, x, y, w, h, area):
        if area < self.min_area or area > self.max_area:
            return False
        if self.exclude_border:
            rows, cols = self._shape
            if x == 0 or y == 0 or x + w == cols or y + h == rows:
                return False
        return True

    def _by_contours(self, mask):
        contours, hierarchy = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            return []
        outer = np.flatnonzero(hierarchy[0, :, 3] < 0)  # outer borders; the rest are holes
        if self.method == "auto" and len(outer) > self._contour_limit:
            return None
        found = []
        keep = self._keep
        boxes = [cv2.boundingRect(contours[i]) for i in outer]
        alone = _alone(boxes)
        for i, (x, y, w, h), single in zip(outer, boxes, alone):
            sub = mask[y:y + h, x:x + w]
            if single:
                pix = sub  # no other blob's box meets this one: it holds this blob only
            else:
                n, lab = cv2.connectedComponents(sub, connectivity=8, ltype=cv2.CV_32S)
                if n == 2:
                    pix = sub  # the box holds this blob only
                else:  # other blobs reach into the box: take the one through a border pixel
                    sx, sy = contours[i][0, 0]
                    pix = (lab == lab[sy - y, sx - x]).view(np.uint8)
            area = cv2.countNonZero(pix)
            if not keep(x, y, w, h, area):
                continue
            found.append([x, y, w, h, area, pix])
        return found

    def _by_labels(self, mask):
        if self._labels is None or self._labels.shape != mask.shape:
            self._labels = reuse(None, mask.shape, np.int32)
        n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
            mask, self.connectivity, cv2.CV_32S, cv2.CCL_DEFAULT, labels=self._labels)
        if n <= 1:
            return []
        st = stats[1:]
        x, y, w, h, area = st[:, 0], st[:, 1], st[:, 2], st[:, 3], st[:, 4]
        ok = (area >= self.min_area) & (area <= self.max_area)
        if self.exclude_border:
            rows, cols = mask.shape
            ok &= (x > 0) & (y > 0) & (x + w < cols) & (y + h < rows)
        idx = np.flatnonzero(ok)
        # Only the rows that can be reported need their pixels: sort on the bounding box
        # first (exact in its primary key), then resolve ties on the exact first pixel.
        if len(idx) > self.max_blobs:
            if self.order == "column_major":
                primary = x[idx]
            elif self.order == "row_major":
                primary = y[idx]
            else:
                primary = -area[idx]
            rank = np.argsort(primary, kind="stable")
            cut = primary[rank[self.max_blobs - 1]]
            idx = idx[primary <= cut]
        found = []
        for i in idx:
            bx, by, bw, bh, ba = (int(v) for v in st[i])
            pix = (labels[by:by + bh, bx:bx + bw] == i + 1).view(np.uint8)
            found.append([bx, by, bw, bh, ba, pix])
        return found

    # -- statistics ---------------------------------------------------------------------
    def _statistics(self, found, mask, weight, image):
        # Python lists, made arrays once at the end: cheaper than an item set per value
        cent, areas, major, minor, orient = [], [], [], [], []
        e = self.edge_px
        rows, cols = mask.shape
        sqrt = math.sqrt
        way = self.centroids
        extent = way == "extent"
        angles = [] if self.contour_angles else None
        if way == "auto":
            way = "unmixed" if "image" in self.connected else "weighted"
        if way != "weighted":
            weight = None
        unmixed = unmixed_moments(image, mask, [(x, y, w, h, pix) for x, y, w, h, _a, pix
                                                in found], self._ring, self.background_px,
                                  self._scratch) \
            if way == "unmixed" and image is not None and e else None
        for n, (x, y, w, h, _area, pix) in enumerate(found):
            mo = cv2.moments(pix, True)
            a = mo["m00"]
            cu, cv = x + mo["m10"] / a, y + mo["m01"] / a
            uu = mo["mu20"] / a + 1 / 12
            vv = mo["mu02"] / a + 1 / 12
            uv = mo["mu11"] / a
            d = sqrt((uu - vv) ** 2 + 4 * uv * uv)
            major.append(2 * sqrt(2 * (uu + vv + d)))
            minor.append(2 * sqrt(max(2 * (uu + vv - d), 0.0)))
            orient.append(-0.5 * math.atan2(2 * uv, uu - vv))
            if unmixed is not None:
                mu = unmixed[n]
                if mu[0] > 0:
                    a = mu[0]
                    cu, cv = mu[1] / a, mu[2] / a
            elif weight is not None:
                x0, y0 = max(x - e, 0), max(y - e, 0)
                x1, y1 = min(x + w + e, cols), min(y + h + e, rows)
                if e:
                    around = mask[y0:y1, x0:x1]
                    if cv2.countNonZero(around) == a:  # only this blob's pixels: its own
                        region = cv2.dilate(around, self._ring)
                    else:
                        own = cv2.copyMakeBorder(pix, y - y0, y1 - y - h, x - x0,
                                                 x1 - x - w, cv2.BORDER_CONSTANT, value=0)
                        region = cv2.dilate(own, self._ring)
                        # drop pixels of other blobs (set in the mask, not this blob's own)
                        region[(around != 0) & (own == 0)] = 0
                else:
                    region = pix
                # the weights on the region, 0 elsewhere (copyTo zeroes a new array)
                mw = cv2.moments(cv2.copyTo(weight[y0:y1, x0:x1], region))
                if mw["m00"] > 0:
                    a = mw["m00"]
                    cu, cv = x0 + mw["m10"] / a, y0 + mw["m01"] / a
            elif extent:
                cu, cv = x + (w - 1) / 2, y + (h - 1) / 2
            cent.append((cu, cv))
            areas.append(a)
            if angles is not None:
                angles.append(_nearest_contour_angle(pix, cu - x, cv - y))
        m = len(found)
        areas_a = np.array(areas, dtype=float)
        return (m, np.array(cent, dtype=float).reshape(m, 2), areas_a,
                np.array([b[:4] for b in found], dtype=np.int32).reshape(m, 4),
                areas_a * (4 / math.pi), np.array(major, dtype=float),
                np.array(minor, dtype=float), np.array(orient, dtype=float),
                np.array(angles, dtype=float) if angles is not None else np.full(m, math.nan))
