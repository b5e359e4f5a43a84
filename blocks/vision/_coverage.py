"""A blob's sub-pixel coverage from its colour image: local linear unmixing (BlobAnalysis).

An edge pixel sees a blend p = a c + (1 - a) b of the object's colour c and the background
b behind it, a its covered fraction. With c taken from the blob's interior, b from the
nearest pixels that are surely background and d any direction with (c - b).d > 0, a =
(p - b).d / (c - b).d, clipped to [0, 1]. The coverage-weighted centroid of the blob is then
unbiased whatever the background is and wherever the edge falls between pixel centres; a
hue or chroma weight is not (a red edge over green leaves the red hue band before it is
half covered, by an amount that depends on the sub-pixel phase of the edge).
docs/vision-conventions.md, "Sub-pixel centroids", has the measurements.
"""
from __future__ import annotations

import cv2
import numpy as np

# Below this colour distance (DN) between the object and its surroundings (Euclidean over
# the channels), or between the object and an edge pixel's local background along the
# blob's direction, a blend says little about coverage (noise of a few DN would swing a
# by more than 0.3): such a blob or pixel counts as the binary mask says.
MIN_CONTRAST_DN = 12.0
FULL = 0.9  # a pixel this covered belongs to the object even where the mask left it out


def unmixed_moments(image: np.ndarray, mask: np.ndarray, blobs, ring: np.ndarray,
                    background_px: int, scratch: Scratch) -> list[tuple[float, float, float]]:
    """(m00, m10, m01) of each blob's coverage, in image pixel coordinates.

    image: H x W or H x W x C; mask: the H x W mask of all blobs; blobs: (x, y, w, h,
    pixels) per blob, pixels its h x w box with the blob's own pixels nonzero; ring: the
    (2 e + 1) square kernel of the edge band (e = edge_px). Pixels at least e inside a
    blob count 1; the pixels within e of it, and within e of any pixel found nearly covered
    (FULL) next to it (a cleaning of the mask, such as an opening, can leave covered
    pixels out of a small blob), are unmixed, other blobs' pixels excluded. The
    background of each is the mean of the surely-background pixels (no blob or covered
    pixel within e) within e + background_px of it.

    Each blob's colours are first projected on one direction, its colour minus its
    surroundings' mean: (p - b).d / (c - b).d is a exactly, for any background b, when
    p = a c + (1 - a) b, so the unmixing is scalar. The blobs' neighbourhoods are laid
    side by side in one atlas image, gaps between them, and the work is a fixed number of
    whole-array OpenCV operations however many blobs there are (per blob, or per pixel in
    numpy, Python's overhead costs several times more)."""
    e = ring.shape[0] // 2
    reach = e + background_px
    pad = 2 * e + reach + 1
    gap = reach + 1  # no window reaches across it into the next neighbourhood
    rows, cols = mask.shape
    boxes = [(max(x - pad, 0), max(y - pad, 0), min(x + w + pad, cols), min(y + h + pad, rows))
             for x, y, w, h, _pix in blobs]
    starts = np.cumsum([gap] + [x1 - x0 + gap for x0, _y0, x1, _y1 in boxes])[:-1]
    shape = (max(y1 - y0 for _x0, y0, _x1, y1 in boxes), int(starts[-1]) + boxes[-1][2]
             - boxes[-1][0] + gap)
    channels = 1 if image.ndim == 2 else image.shape[2]
    scratch.reset(shape, channels, image.dtype)
    pixels = scratch.take(shape + (channels,), image.dtype)
    taken, own, valid = (scratch.take(shape, np.uint8) for _ in range(3))
    flat = scratch.take(shape, np.uint8, zero=False)
    rois = []
    for (x0, y0, x1, y1), (x, y, w, h, pix), s in zip(boxes, blobs, starts):
        roi = np.s_[:y1 - y0, s:s + x1 - x0]
        pixels[roi] = image[y0:y1, x0:x1].reshape(y1 - y0, x1 - x0, channels)
        taken[roi] = mask[y0:y1, x0:x1]
        own[y - y0:y - y0 + h, s + x - x0:s + x - x0 + w] = pix
        valid[roi] = 1
        rois.append(roi)
    cv2.threshold(own, 0, 1, cv2.THRESH_BINARY, dst=own)
    cv2.threshold(taken, 0, 1, cv2.THRESH_BINARY, dst=taken)
    others = cv2.subtract(taken, own)
    inner = cv2.erode(own, ring, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    backdrop = cv2.bitwise_and(cv2.subtract(1, cv2.dilate(taken, ring)), valid)

    # Per blob: the direction, the projected image and the projected object colour.
    colours = scratch.take(shape + (channels,), np.float32, zero=False)
    np.copyto(colours, pixels)
    seen, target = scratch.take(shape, np.float32), scratch.take(shape, np.float32)
    flat[...] = 1  # where no unmixing (no contrast): the mask decides
    for roi in rois:
        if not cv2.countNonZero(inner[roi]):
            inner[roi] = own[roi]  # too small to have an interior: its pixels count 1
        patch = pixels[roi]
        colour = np.array(cv2.mean(patch, mask=inner[roi])[:channels])
        direction = colour - np.array(cv2.mean(patch, mask=backdrop[roi])[:channels])
        span = float(np.sqrt(direction @ direction))
        if span < MIN_CONTRAST_DN or not cv2.countNonZero(backdrop[roi]):
            continue
        direction /= span
        seen[roi] = cv2.transform(colours[roi], direction[None].astype(np.float32)) \
            .reshape(seen[roi].shape)
        target[roi] = float(colour @ direction)
        flat[roi] = 0

    band = cv2.subtract(cv2.subtract(cv2.dilate(own, ring), inner), others)
    covered = _unmixed(seen, target, backdrop, flat, own, reach)
    # Nearly covered pixels just outside the mask widen the band and leave the background
    # (above noise's reach: 2 DN gives an uncovered pixel a ~ 0.01).
    full = cv2.bitwise_and(cv2.compare(covered, FULL, cv2.CMP_GT), cv2.compare(own, 0, cv2.CMP_EQ))
    full = cv2.bitwise_and(full, band * 255)
    if cv2.countNonZero(full):
        grown = cv2.bitwise_or(own, cv2.threshold(full, 0, 1, cv2.THRESH_BINARY)[1])
        backdrop = cv2.bitwise_and(cv2.subtract(1, cv2.dilate(cv2.bitwise_or(taken, grown),
                                                               ring)), valid)
        band = cv2.subtract(cv2.subtract(cv2.dilate(grown, ring), inner), others)
        covered = _unmixed(seen, target, backdrop, flat, own, reach)
    # The sums below run on the scratch's aligned arrays: OpenCV's reductions of a slice
    # otherwise change in the last bits with where Python's allocator put the array.
    weight, du, dv = (scratch.take(shape, np.float32, zero=False) for _ in range(3))
    cv2.max(cv2.multiply(covered, band.astype(np.float32)), inner.astype(np.float32), weight)

    # A covered part's centre is (1 - a) / 2 inside its pixel's, up the coverage gradient
    # (a straight edge's strip); the pixel's centre would leave a bias that swings with
    # the edge's phase (up to 0.009 px on a disc of 2.4 px radius, 0.002 with this).
    gu = cv2.Sobel(weight, cv2.CV_32F, 1, 0, ksize=1)
    gv = cv2.Sobel(weight, cv2.CV_32F, 0, 1, ksize=1)
    # in numpy: OpenCV's vectorised magnitude and scaled divide round differently from
    # their scalar remainders, which would make the result depend on alignment again
    k = weight * (1.0 - weight) * 0.5 / np.maximum(np.sqrt(gu * gu + gv * gv), 1e-12)
    cv2.multiply(k, gu, du)
    cv2.multiply(k, gv, dv)
    out = []
    for roi, (x0, y0, _x1, _y1) in zip(rois, boxes):
        mo = cv2.moments(weight[roi])
        m00 = mo["m00"]
        out.append((m00, mo["m10"] + cv2.sumElems(du[roi])[0] + x0 * m00,
                    mo["m01"] + cv2.sumElems(dv[roi])[0] + y0 * m00))
    return out


class Scratch:
    """One block's working arrays, carved from a buffer it keeps: each starts on a 64-byte
    boundary, as OpenCV's own allocations do. Its vectorised loops split an array into
    aligned blocks and a remainder whose float results can differ in the last bit, so the
    same pixels must always sit at the same alignment for the result to be reproducible
    (threads or not, run to run); and allocating a dozen arrays a call costs more than
    the work on a small blob."""

    ARRAYS = 11  # what unmixed_moments takes, for the size below

    def __init__(self):
        self._buffer = np.zeros(0, np.uint8)
        self._base = self._next = 0

    def reset(self, shape, channels: int, dtype) -> None:
        area = int(shape[0]) * int(shape[1])
        # the image's and its float copy's channels, four masks, five float planes
        need = area * (channels * (np.dtype(dtype).itemsize + 4) + 4 + 4 * 5) \
            + 64 * (self.ARRAYS + 1)
        if self._buffer.size < need:
            self._buffer = np.zeros(2 * need, np.uint8)
            self._base = -self._buffer.__array_interface__["data"][0] % 64
        self._next = self._base

    def take(self, shape, dtype, zero: bool = True) -> np.ndarray:
        """An array of this shape, aligned; zeroed unless the caller writes all of it."""
        dtype = np.dtype(dtype)
        size = dtype.itemsize
        for n in shape:
            size *= n
        start = self._next
        self._next = start + (size + 63) // 64 * 64
        out = self._buffer[start:start + size].view(dtype).reshape(shape)
        if zero:
            out[...] = 0
        return out


def _unmixed(seen, target, backdrop, flat, own, reach):
    """Coverage in [0, 1] of every pixel: its projected colour between the mean of the
    backdrop pixels within `reach` and the object's; the mask's value where there is no
    backdrop pixel near, too little contrast, or no unmixing (flat)."""
    side = (2 * reach + 1, 2 * reach + 1)
    near = backdrop.astype(np.float32)
    count = cv2.boxFilter(near, -1, side, normalize=False, borderType=cv2.BORDER_CONSTANT)
    total = cv2.boxFilter(cv2.multiply(seen, near), -1, side, normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    behind = cv2.divide(total, cv2.max(count, 1.0))
    contrast = cv2.subtract(target, behind)
    covered = cv2.divide(cv2.subtract(seen, behind), cv2.max(contrast, 1e-6))
    covered = cv2.min(cv2.max(covered, 0.0), 1.0)
    unsure = cv2.bitwise_or(cv2.bitwise_or(cv2.compare(count, 0.5, cv2.CMP_LT),
                                           cv2.compare(contrast, MIN_CONTRAST_DN, cv2.CMP_LT)),
                            flat * 255)
    fallback = own.astype(np.float32)
    cv2.copyTo(fallback, unsure, covered)
    return covered
