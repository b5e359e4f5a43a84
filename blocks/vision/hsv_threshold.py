import math

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import By, Param

from ._buffers_and_checks import describe, reuse

_FULL = {"opencv8": (180.0, 255.0), "unit": (1.0, 1.0)}  # hue span, S/V span per scale


def _as_int(value: float, up: bool) -> int:
    """Round a converted bound inward: lower bounds up, upper bounds down (inclusive)."""
    return math.ceil(value - 1e-6) if up else math.floor(value + 1e-6)


class HSVThreshold(Block):
    """Threshold an HSV image into a binary mask, and optionally a soft weight image.

    mask = 255 where (H in any hue range) and s_lo <= S <= s_hi and v_lo <= V <= v_hi,
    all bounds inclusive (docs/semantics.md CS-5), else 0. Input in OpenCV's 8-bit HSV
    (H 0..179, S and V 0..255, as ColorConvert BGR2HSV gives). Thresholds are given in
    `scale` opencv8 (H in 0..180, S and V in 0..255) or unit (all in [0, 1], as MATLAB's
    rgb2hsv: H_cv = 180 H, S_cv = 255 S, V_cv = 255 V, bounds rounded inward). A hue range
    [170, 180] covers 170..179 (180 is 0 again, so it adds nothing); a range whose lo is
    greater than hi wraps through 0: [170, 10] = [170, 179] or [0, 10]. Any number of
    ranges, OR'ed.

    weight (when `soft_weight` is true, else None): float32 in [0, 1],
        weight = min(1, C / chroma_full) where H is in a hue range, else 0,
    with C = S V / 255 = max(B, G, R) - min(B, G, R), the chroma (0..255). The saturation
    and value thresholds are not applied to it: an anti-aliased edge pixel, a blend
    a * ball + (1 - a) * background, has the ball's hue and, on a neutral (grey, white,
    black) background, a chroma exactly a * C_ball. With chroma_full = 255 (default) the
    weight is linear in the pixel's coverage a, so BlobAnalysis's weighted centroid over
    the blob and its edge ring is unbiased to ~0.01 px (measured on radius-2.5 px discs).
    A coloured background makes edge chroma affine, not linear, in a (bias up to ~0.1 px).
    A lower chroma_full flattens a shaded ball's interior to 1 (weights saturate) at the
    cost of some of that linearity at the edge.

    Implementation: the image is split into planes once and each test is a 1-channel
    cv2.inRange (faster than one 3-channel inRange per hue band, or a LUT, as measured);
    the hue gate is shared by mask and weight.

    Outputs are buffers reused from tick to tick.

        red: {type: HSVThreshold, params: {hue: [[0, 10], [170, 180]], val: [70, 255]}}
    """

    releases_gil = True  # whole-image OpenCV calls
    inputs = (In("image", kind="image", doc="HSV image, uint8 H x W x 3, OpenCV 8-bit scale"),)
    outputs = (Out("mask", kind="image", initial=None, doc="uint8 H x W 0/255 mask"),
               Out("weight", kind="image", initial=None,
                   doc="float32 H x W soft membership in [0, 1] (None unless soft_weight)"))
    scale = Param("choice", "opencv8", choices=tuple(_FULL),
                  doc="scale of hue/sat/val: opencv8 (H 0..180, S, V 0..255) or unit ([0, 1])")
    hue = Param("pairs", [[0, 10], [170, 180]], wrap=True, tunable=True, min=0, display="hue",
                max=By("scale", **{s: h for s, (h, _) in _FULL.items()}),
                doc="hue ranges, inclusive, OR'ed; lo > hi wraps through 0")
    sat = Param("pair", [100, 255], tunable=True, min=0, display="saturation",
                max=By("scale", **{s: v for s, (_, v) in _FULL.items()}),
                doc="saturation range, inclusive")
    val = Param("pair", [70, 255], tunable=True, min=0, display="value",
                max=By("scale", **{s: v for s, (_, v) in _FULL.items()}),
                doc="value range, inclusive")
    soft_weight = Param("bool", False, doc="also output the soft weight image (else None)")
    chroma_full = Param("float", 255.0, min=0.0, max=255.0, strict_min=True, tunable=True,
                        units="8-bit chroma", doc="chroma S*V/255 at which the weight reaches 1")

    def _compute(self):
        """The inclusive 8-bit bands and limits of the declared ranges (the declaration has
        checked their shape, order and bounds for the scale)."""
        hspan, sspan = _FULL[self.scale]
        bands = []
        for lo, hi in np.asarray(self.hue, dtype=float).reshape(-1, 2):
            k = 180.0 / hspan
            lo_i, hi_i = _as_int(lo * k, True), min(_as_int(hi * k, False), 179)
            if lo > hi:  # wraps through 0
                bands += [(lo_i, 179), (0, hi_i)] if lo_i <= 179 else [(0, hi_i)]
            elif lo_i <= hi_i:
                bands.append((lo_i, hi_i))
        limits = {}
        for name in ("sat", "val"):
            lo, hi = (float(v) for v in getattr(self, name))
            k = 255.0 / sspan
            limits[name] = (_as_int(lo * k, True), min(_as_int(hi * k, False), 255))
        return bands, limits

    def _derive(self, bands, limits):
        bands = sorted(set(bands))
        merged = []  # merge overlapping or touching hue bands: one inRange each
        for lo, hi in bands:
            if merged and lo <= merged[-1][1] + 1:
                merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
            else:
                merged.append((lo, hi))
        self._hue_bands = merged
        self._sat, self._val = limits["sat"], limits["val"]
        self._gain = 1.0 / (255.0 * self.chroma_full)

    def params_changed(self, names):
        self._derive(*self._compute())

    def start(self):
        self._derive(*self._compute())
        self._mask = self._tmp = self._gate = self._weight = None
        self._planes = None

    def output(self, image):
        # On the split planes: a 1-channel inRange is several times cheaper than a
        # 3-channel one, and the hue gate is shared by the mask and the weight.
        if self._mask is None or self._mask.shape != image.shape[:2]:
            self._allocate(image)
        h, s, v = cv2.split(image, self._planes)
        gate, tmp, mask = self._gate, self._tmp, self._mask
        bands = self._hue_bands
        if not bands:
            gate[...] = 0
        else:
            cv2.inRange(h, bands[0][0], bands[0][1], dst=gate)
            for lo, hi in bands[1:]:
                cv2.inRange(h, lo, hi, dst=tmp)
                cv2.bitwise_or(gate, tmp, dst=gate)
        cv2.inRange(s, self._sat[0], self._sat[1], dst=tmp)
        cv2.bitwise_and(gate, tmp, dst=mask)
        cv2.inRange(v, self._val[0], self._val[1], dst=tmp)
        cv2.bitwise_and(mask, tmp, dst=mask)
        if not self.soft_weight:
            return mask, None
        weight = self._weight
        cv2.min(s, gate, dst=tmp)  # S where the hue is in a band, else 0
        cv2.multiply(tmp, v, dst=weight, scale=self._gain, dtype=cv2.CV_32F)
        if self.chroma_full < 255.0:
            cv2.min(weight, 1.0, dst=weight)
        return mask, weight

    def _allocate(self, image):
        if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3 \
                or image.dtype != np.uint8:
            raise self.error(f"input 'image' must be a uint8 H x W x 3 HSV image, got "
                             f"{describe(image)}")
        size = image.shape[:2]
        self._planes = [reuse(None, size, np.uint8) for _ in range(3)]
        self._mask, self._tmp, self._gate = (reuse(None, size, np.uint8) for _ in range(3))
        self._weight = reuse(None, size, np.float32) if self.soft_weight else None
