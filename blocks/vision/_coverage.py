"""A blob's sub-pixel coverage from its colour image: local linear unmixing (BlobAnalysis).

An edge pixel sees a blend p = a c + (1 - a) b of the object's colour c and the background
b behind it, a its covered fraction. With c taken from the blob's interior and b from the
nearest pixels that are surely background, a = (p - b).(c - b) / |c - b|^2, clipped to
[0, 1]. The coverage-weighted centroid of the blob is then unbiased whatever the
background is and wherever the edge falls between pixel centres; a hue or chroma weight
is not (a red edge over green leaves the red hue band before it is half covered, by an
amount that depends on the sub-pixel phase of the edge). docs/vision-conventions.md,
"Sub-pixel centroids", has the measurements.
"""
from __future__ import annotations

import cv2
import numpy as np

# Below this colour distance (DN, Euclidean over the channels) between the object and the
# local background an edge pixel's blend says little about its coverage (noise of a few
# DN would swing a by more than 0.3): such a pixel counts as the binary mask says.
MIN_CONTRAST_DN = 12.0
FULL = 0.9  # a pixel this covered belongs to the object even where the mask left it out


def unmixed_moments(image: np.ndarray, mask: np.ndarray, box: tuple[int, int, int, int],
                    own: np.ndarray, ring: np.ndarray, background_px: int):
    """(m00, m10, m01) of the blob's coverage, in image pixel coordinates.

    image: H x W or H x W x C; mask: the H x W mask of all blobs; box: the blob's
    [x, y, w, h]; own: its h x w pixels (nonzero = the blob's); ring: the (2 e + 1) square
    kernel of the edge band (e = edge_px). Pixels at least e inside the blob count 1; the
    pixels within e of it, and within e of any pixel found nearly covered (FULL) next to
    it (a cleaning of the mask, such as an opening, can leave covered pixels out of a small
    blob), are unmixed, other blobs' pixels excluded. The background of each is the mean
    of the surely-background pixels (no blob or covered pixel within e) within
    e + background_px of it."""
    x, y, w, h = box
    e = ring.shape[0] // 2
    reach = e + background_px
    pad = 2 * e + reach + 1
    rows, cols = mask.shape
    x0, y0 = max(x - pad, 0), max(y - pad, 0)
    x1, y1 = min(x + w + pad, cols), min(y + h + pad, rows)
    blob = (cv2.copyMakeBorder(own, y - y0, y1 - y - h, x - x0, x1 - x - w,
                               cv2.BORDER_CONSTANT, value=0) != 0).view(np.uint8)
    others = (mask[y0:y1, x0:x1] != 0) & (blob == 0)
    inner = cv2.erode(blob, ring, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    if not inner.any():
        inner = blob
    pixels = image[y0:y1, x0:x1].astype(np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    colour = pixels[inner != 0].mean(axis=0)

    near = cv2.dilate(blob, ring)
    covered = _unmixed(pixels, colour, blob | others.view(np.uint8), ring, reach, blob)
    # Nearly covered pixels just outside the mask widen the band and leave the background
    # (above noise's reach: 2 DN gives an uncovered pixel a ~ 0.01).
    grown = blob | ((covered > FULL) & (near != 0) & ~others).view(np.uint8)
    if (grown != blob).any():
        covered = _unmixed(pixels, colour, grown | others.view(np.uint8), ring, reach, blob)
    band = cv2.dilate(grown, ring)
    band[others] = 0
    covered[inner != 0] = 1.0
    covered[band == 0] = 0.0
    mo = cv2.moments(covered)
    a = mo["m00"]
    du, dv = _inside_shift(covered)
    return a, mo["m10"] + du + x0 * a, mo["m01"] + dv + y0 * a


def _inside_shift(covered):
    """sum(a d) over the partly covered pixels, d the offset of the covered part's centre
    from the pixel's: (1 - a) / 2 toward the inside (up the coverage gradient), the
    centre of a strip of width a cut by a straight edge. Weighing pixel centres instead
    leaves a bias that swings with the edge's sub-pixel phase (up to 0.009 px on a disc of
    2.4 px radius, 0.002 px with the shift)."""
    gu = cv2.Sobel(covered, cv2.CV_32F, 1, 0)
    gv = cv2.Sobel(covered, cv2.CV_32F, 0, 1)
    norm = np.hypot(gu, gv)
    part = (covered > 0.0) & (covered < 1.0) & (norm > 0.0)
    a = covered[part]
    k = a * (1.0 - a) / (2.0 * norm[part])
    return float((k * gu[part]).sum()), float((k * gv[part]).sum())


def _unmixed(pixels, colour, taken, ring, reach, blob):
    """Each pixel's coverage a in [0, 1] against the mean of the pixels within `reach`
    that are more than e from every `taken` pixel; the mask's value where that says
    nothing (no such pixel, or too little contrast)."""
    backdrop = (1 - cv2.dilate(taken, ring)).astype(np.float32)
    side = (2 * reach + 1, 2 * reach + 1)
    count = cv2.boxFilter(backdrop, -1, side, normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    total = cv2.boxFilter(pixels * backdrop[..., None], -1, side, normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    if total.ndim == 2:
        total = total[..., None]
    behind = total / np.maximum(count, 1.0)[..., None]
    towards = colour - behind
    contrast = np.einsum("ijk,ijk->ij", towards, towards)
    covered = np.einsum("ijk,ijk->ij", pixels - behind, towards) / np.maximum(contrast, 1e-9)
    np.clip(covered, 0.0, 1.0, out=covered)
    unsure = (count < 0.5) | (contrast < MIN_CONTRAST_DN ** 2)
    covered[unsure] = blob[unsure]
    return covered.astype(np.float32)
