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


def unmixed_moments(image: np.ndarray, mask: np.ndarray, box: tuple[int, int, int, int],
                    own: np.ndarray, ring: np.ndarray, background_px: int):
    """(m00, m10, m01) of the blob's coverage, in image pixel coordinates.

    image: H x W or H x W x C; mask: the H x W mask of all blobs; box: the blob's
    [x, y, w, h]; own: its h x w pixels (nonzero = the blob's); ring: the (2 e + 1) square kernel of the edge
    band (e = edge_px). Pixels within e of the blob are unmixed (other blobs' pixels and
    edges excluded), pixels at least e inside it count 1; the background of each is the
    mean of the surely-background pixels (no blob within e) within e + background_px of
    it."""
    x, y, w, h = box
    e = ring.shape[0] // 2
    reach = e + background_px
    pad = e + reach
    rows, cols = mask.shape
    x0, y0 = max(x - pad, 0), max(y - pad, 0)
    x1, y1 = min(x + w + pad, cols), min(y + h + pad, rows)
    blob = (cv2.copyMakeBorder(own, y - y0, y1 - y - h, x - x0, x1 - x - w,
                               cv2.BORDER_CONSTANT, value=0) != 0).view(np.uint8)
    any_blob = (mask[y0:y1, x0:x1] != 0).view(np.uint8)
    band = cv2.dilate(blob, ring)
    band[(any_blob != 0) & (blob == 0)] = 0  # another blob's own pixels
    inner = cv2.erode(blob, ring, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    if not inner.any():
        inner = blob
    backdrop = (1 - cv2.dilate(any_blob, ring)).astype(np.float32)

    pixels = image[y0:y1, x0:x1].astype(np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    side = (2 * reach + 1, 2 * reach + 1)
    count = cv2.boxFilter(backdrop, -1, side, normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    colour = pixels[inner != 0].mean(axis=0)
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
    covered[inner != 0] = 1.0
    covered[band == 0] = 0.0
    mo = cv2.moments(covered.astype(np.float32))
    a = mo["m00"]
    return a, mo["m10"] + x0 * a, mo["m01"] + y0 * a
