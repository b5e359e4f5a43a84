"""Rendering for SyntheticStereo: exact, anti-aliased sphere silhouettes and clutter.

Pure functions of their arguments (no block state), so they can be tested and profiled
alone. A sphere's image in a pinhole camera is an ellipse; only the pixels inside its
bounding box are touched, and only its edge pixels are supersampled.
"""
import math

import cv2
import numpy as np


def ellipse(c, radius, color, f, cx, cy, W, H, fy=None, skew=0.0):
    """The silhouette of a sphere (centre c in camera coordinates: right, down, forward):
    the ellipse (p - p0)^T A (p - p0) <= 1 in pixels, as a tuple (a00, a01, a11, p0x, p0y,
    hx, u0, u1, v0, v1, color, c, radius, f, cx, cy[, fy, skew]) with its pixel box clipped
    to the image; None when it is not in front of the camera or outside the image.

    f is fx; with fy (!= f) or skew the pixel is u = fx x + skew y + cx, v = fy y + cy and
    A = K^-T A_n K^-1 (A_n the ellipse in normalized coordinates, K = [[fx, skew],
    [0, fy]]); fy None (or = f) with skew 0 is the square-pixel camera, computed as
    before."""
    cz = float(c[2])
    r2 = radius * radius
    if cz <= 0 or cz * cz <= r2 * 1.000001:
        return None  # the sphere reaches the camera plane: no ellipse
    ax, ay = float(c[0]), float(c[1])
    k = ax * ax + ay * ay + cz * cz - r2
    s = cz / (cz * cz - r2)
    m0x, m0y = ax * s, ay * s  # the ellipse centre, normalized coordinates
    g = cz * (ax * m0x + ay * m0y) + cz * cz - k
    if g <= 0:
        return None
    general = (fy is not None and fy != f) or skew != 0.0
    if not general:
        scale = 1.0 / (g * f * f)  # A = (k I - a a^T) / (g f^2)
        a00, a01, a11 = (k - ax * ax) * scale, -ax * ay * scale, (k - ay * ay) * scale
        p0x, p0y = cx + f * m0x, cy + f * m0y
    else:
        An = np.array([[k - ax * ax, -ax * ay], [-ax * ay, k - ay * ay]]) / g
        Kinv = np.linalg.inv(np.array([[f, skew], [0.0, fy]]))
        A = Kinv.T @ An @ Kinv
        a00, a01, a11 = float(A[0, 0]), float(A[0, 1]), float(A[1, 1])
        p0x, p0y = cx + f * m0x + skew * m0y, cy + fy * m0y
    box = ellipse_box(a00, a01, a11, p0x, p0y, W, H)
    if box is None:
        return None
    hx, u0, u1, v0, v1 = box
    if general:
        return (a00, a01, a11, p0x, p0y, hx, u0, u1, v0, v1, color, c, radius, f, cx, cy,
                fy, skew)
    return (a00, a01, a11, p0x, p0y, hx, u0, u1, v0, v1, color, c, radius, f, cx, cy)


def ellipse_box(a00, a01, a11, p0x, p0y, W, H):
    """(hx, u0, u1, v0, v1): the ellipse (p - p0)^T A (p - p0) <= 1's half width and the
    pixels of a W x H image its bounding box covers, half a pixel of margin each side;
    None where it misses the image."""
    det = a00 * a11 - a01 * a01
    hx, hy = math.sqrt(a11 / det), math.sqrt(a00 / det)
    u0 = max(0, int(math.floor(p0x - hx - 0.5)))
    u1 = min(W - 1, int(math.ceil(p0x + hx + 0.5)))
    v0 = max(0, int(math.floor(p0y - hy - 0.5)))
    v1 = min(H - 1, int(math.ceil(p0y + hy + 0.5)))
    if u0 > u1 or v0 > v1:
        return None
    return hx, u0, u1, v0, v1


def paint(work, ox, oy, ell, ss, shading):
    """Composite the anti-aliased silhouette into work (float32, its pixel (0, 0) being
    image pixel (ox, oy)) in place; return whether it covers any pixel.

    Per pixel row, the ellipse's chords at the row's top and bottom edges give, by
    convexity, the pixels wholly inside (inside both chords) and, with the ellipse's
    leftmost and rightmost points, the pixels it may touch; only those in between are
    sampled, in ss sub-rows.
    """
    a00, a01, a11, p0x, p0y, hx, u0, u1, v0, v1, color, c, radius, f, cx, cy = ell[:16]
    det = a00 * a11 - a01 * a01
    du = np.arange(u0, u1 + 1, dtype=np.float64) - p0x
    dv = np.arange(v0, v1 + 1, dtype=np.float64) - p0y
    top, bot = dv - 0.5, dv + 0.5
    with np.errstate(invalid="ignore"):
        ht = np.sqrt(a00 - det * top * top) / a00  # NaN: no chord at that edge
        hb = np.sqrt(a00 - det * bot * bot) / a00
    ct, cb = -a01 * top / a00, -a01 * bot / a00
    lt, rt, lb, rb = ct - ht, ct + ht, cb - hb, cb + hb
    lo_in, hi_in = np.maximum(lt, lb), np.minimum(rt, rb)  # NaN if either is missing
    lo_out, hi_out = np.fmin(lt, lb), np.fmax(rt, rb)
    y_left, y_right = a01 * hx / a11, -a01 * hx / a11  # rows of the extreme points
    lo_out = np.where((top <= y_left) & (y_left <= bot), -hx, lo_out)
    hi_out = np.where((top <= y_right) & (y_right <= bot), hx, hi_out)
    U = du[None, :]
    with np.errstate(invalid="ignore"):
        full = (U - 0.5 >= lo_in[:, None]) & (U + 0.5 <= hi_in[:, None])
        edge = (U + 0.5 > lo_out[:, None]) & (U - 0.5 < hi_out[:, None])
    edge &= ~full
    cov = full.astype(np.float32)
    ys, xs = np.nonzero(edge)
    if len(ys):
        # Edge pixels: ss sub-rows each, the chord's overlap with the pixel exact along
        # every sub-row (midpoint rule across the sub-rows).
        sub = dv[:, None] + ((np.arange(ss) + 0.5) / ss - 0.5)[None, :]  # (h, ss)
        disc = a00 - det * sub * sub
        half = np.sqrt(np.maximum(disc, 0.0)) / a00
        mid = -a01 * sub / a00
        lo = np.where(disc > 0, mid - half, np.inf)[ys]
        hi = np.where(disc > 0, mid + half, -np.inf)[ys]
        x = du[xs][:, None]
        span = np.minimum(hi, x + 0.5) - np.maximum(lo, x - 0.5)
        cov[ys, xs] = np.clip(span, 0.0, 1.0).mean(axis=1)
    elif not full.any():
        return False
    region = work[v0 - oy:v1 - oy + 1, u0 - ox:u1 - ox + 1]
    if shading:
        col = color[None, None, :] * shade(du, dv, p0x, p0y, c, radius, f, cx, cy,
                                           *ell[16:])[..., None]
    else:
        col = color
    region += (col - region) * cov[..., None]
    return True


def shade(du, dv, p0x, p0y, c, radius, f, cx, cy, fy=None, skew=0.0):
    """Lambert factor at each pixel of the box: light from the camera, upper left."""
    if fy is None:
        qx = (du[None, :] + p0x - cx) / f
        qy = (dv[:, None] + p0y - cy) / f
    else:
        qy = (dv[:, None] + p0y - cy) / fy
        qx = (du[None, :] + p0x - cx - skew * qy) / f
    norm = np.sqrt(qx * qx + qy * qy + 1.0)
    dx, dy, dz = qx / norm, qy / norm, 1.0 / norm
    b = dx * c[0] + dy * c[1] + dz * c[2]
    disc = np.maximum(b * b - (float(c @ c) - radius * radius), 0.0)
    t = b - np.sqrt(disc)
    nx, ny, nz = (t * dx - c[0]) / radius, (t * dy - c[1]) / radius, (t * dz - c[2]) / radius
    light = np.array([-0.3, -0.5, -1.0]) / math.sqrt(0.09 + 0.25 + 1.0)
    lam = np.maximum(nx * light[0] + ny * light[1] + nz * light[2], 0.0)
    return (0.35 + 0.65 * lam).astype(np.float32)


DISTORTION_SS = 4  # sub-samples per output pixel side, and the pinhole canvas's scale


def distortion_samples(cam, ss=DISTORTION_SS):
    """The undistorted normalized coordinates (H ss, W ss, 2) float64 of ss x ss sub-samples
    per pixel of the distorted camera `cam` (sub-sample centres at u + (i + 0.5) / ss -
    0.5), by CameraModel.undistort_pixels (iterated to 1e-12). Computed once per camera."""
    W, H = cam.width, cam.height
    off = (np.arange(ss) + 0.5) / ss - 0.5
    us = (np.arange(W)[:, None] + off[None, :]).ravel()
    vs = (np.arange(H)[:, None] + off[None, :]).ravel()
    uu, vv = np.meshgrid(us, vs)
    xy = cam.undistort_pixels(np.column_stack([uu.ravel(), vv.ravel()]))
    return xy.reshape(H * ss, W * ss, 2)


def distorted_patch(cam, samples, c, radius, color, shading, ss=DISTORTION_SS):
    """The sphere's silhouette through a camera with distortion, as (u0, u1, v0, v1,
    premultiplied colour (h, w, 3) float32, coverage (h, w) float32) over its pixel box, or
    None when it is not in front of the camera or misses the image.

    The exact pinhole silhouette (ellipse(), anti-aliased) is rendered on a canvas ss times
    finer than the camera (the same camera matrix scaled by ss, its origin moved to the
    patch); each of the ss x ss sub-samples of an output pixel reads it (cv2.remap,
    bilinear) where its undistorted ray lands (`samples`, distortion_samples), and the
    sub-samples are averaged (cv2.resize INTER_AREA by 1/ss): a box filter over the output
    pixel of the distorted image. The box is the distorted outline's (72 points of the
    cone of tangent rays, cam.distort_normalized) plus a pixel."""
    n = _cone(c, radius)
    if n is None:
        return None
    a00, a01, a11, m0x, m0y = n
    A = np.array([[a00, a01], [a01, a11]])
    w, V = np.linalg.eigh(A)
    t = np.linspace(0.0, 2.0 * math.pi, 72, endpoint=False)
    ring = (V @ (np.vstack([np.cos(t), np.sin(t)]) / np.sqrt(w)[:, None])).T + [m0x, m0y]
    px = cam.normalized_to_pixels(cam.distort_normalized(ring))
    W, H = cam.width, cam.height
    u0 = max(0, int(math.floor(px[:, 0].min())) - 1)
    u1 = min(W - 1, int(math.ceil(px[:, 0].max())) + 1)
    v0 = max(0, int(math.floor(px[:, 1].min())) - 1)
    v1 = min(H - 1, int(math.ceil(px[:, 1].max())) + 1)
    if u0 > u1 or v0 > v1:
        return None
    xy = samples[v0 * ss:(v1 + 1) * ss, u0 * ss:(u1 + 1) * ss]
    fx, fy, sk = cam.fx * ss, cam.fy * ss, cam.skew * ss
    qu = fx * xy[..., 0] + sk * xy[..., 1]
    qv = fy * xy[..., 1]
    # the canvas: the pinhole camera at ss times the resolution, over the samples' span
    # and the ellipse's box
    eu = fx * (ring[:, 0]) + sk * ring[:, 1]
    ev = fy * ring[:, 1]
    lo_u = math.floor(min(qu.min(), eu.min())) - 3
    lo_v = math.floor(min(qv.min(), ev.min())) - 3
    hi_u = math.ceil(min(qu.max(), eu.max() + 3)) + 3
    hi_v = math.ceil(min(qv.max(), ev.max() + 3)) + 3
    cw, ch = int(hi_u - lo_u) + 1, int(hi_v - lo_v) + 1
    if cw <= 0 or ch <= 0 or cw * ch > 64e6:
        return None
    ell = ellipse(c, radius, np.ones(3, np.float32), fx, -lo_u, -lo_v, cw, ch, fy=fy,
                  skew=sk) if (fy != fx or sk) else \
        ellipse(c, radius, np.ones(3, np.float32), fx, -lo_u, -lo_v, cw, ch)
    if ell is None:
        return None
    canvas = np.zeros((ch, cw, 4), np.float32)
    cov = np.zeros((ch, cw, 3), np.float32)
    paint(cov, 0, 0, ell, 16, False)
    canvas[..., 3] = cov[..., 0]
    col = np.zeros((ch, cw, 3), np.float32)
    ell_c = ell[:10] + (np.asarray(color, np.float32),) + ell[11:]
    paint(col, 0, 0, ell_c, 16, shading)  # colour x coverage over a black canvas
    canvas[..., :3] = col
    mx = (qu - lo_u).astype(np.float32)
    my = (qv - lo_v).astype(np.float32)
    warped = cv2.remap(canvas, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                       borderValue=0)
    h, w = v1 - v0 + 1, u1 - u0 + 1
    small = cv2.resize(warped, (w, h), interpolation=cv2.INTER_AREA)
    cover = small[..., 3]
    if not (cover > 0).any():
        return None
    return (u0, u1, v0, v1, np.ascontiguousarray(small[..., :3]), cover)


def _cone(c, radius):
    """The silhouette ellipse in normalized coordinates (a00, a01, a11, m0x, m0y), or None
    (the formulas of ellipse() with f = 1, no box)."""
    cz = float(c[2])
    r2 = radius * radius
    if cz <= 0 or cz * cz <= r2 * 1.000001:
        return None
    ax, ay = float(c[0]), float(c[1])
    k = ax * ax + ay * ay + cz * cz - r2
    s = cz / (cz * cz - r2)
    m0x, m0y = ax * s, ay * s
    g = cz * (ax * m0x + ay * m0y) + cz * cz - k
    if g <= 0:
        return None
    return ((k - ax * ax) / g, -ax * ay / g, (k - ay * ay) / g, m0x, m0y)


def paint_patch(work, ox, oy, patch):
    """Composite a distorted_patch into work (its pixel (0, 0) being image pixel (ox,
    oy)): work = work (1 - coverage) + premultiplied colour. Returns True."""
    u0, u1, v0, v1, premult, cover = patch
    region = work[v0 - oy:v1 - oy + 1, u0 - ox:u1 - ox + 1]
    region *= (1.0 - cover)[..., None]
    region += premult
    return True


def clutter(width, height, ppr, seed):
    """A seeded procedural scene, uint8 BGR, every hue within OpenCV 40-110."""
    rng = np.random.default_rng([seed, 0x636C7574])

    def colour():
        hsv = np.array([[[rng.uniform(40, 110), rng.uniform(0, 170), rng.uniform(70, 190)]]],
                       np.float32)
        return cv2.cvtColor(hsv * np.array([2.0, 1 / 255, 1 / 255], np.float32),
                            cv2.COLOR_HSV2BGR)[0, 0] * 255.0

    top, bottom = colour(), colour()
    ramp = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None, None]
    img = np.empty((height, width, 3), np.float32)
    img[:] = top * (1 - ramp) + bottom * ramp
    count = int(40 * width * height / (2 * math.pi * ppr * ppr))
    for _ in range(max(count, 8)):
        w = int(rng.uniform(0.03, 0.4) * ppr) + 1
        h = int(rng.uniform(0.03, 0.4) * ppr) + 1
        x0 = int(rng.integers(0, max(1, width - w)))
        y0 = int(rng.integers(0, max(1, height - h)))
        kind = rng.integers(3)
        if kind == 0:  # flat rectangle
            img[y0:y0 + h, x0:x0 + w] = colour()
        elif kind == 1:  # panel with a horizontal gradient
            c1, c2 = colour(), colour()
            s = np.linspace(0.0, 1.0, w, dtype=np.float32)[None, :, None]
            img[y0:y0 + h, x0:x0 + w] = c1 * (1 - s) + c2 * s
        else:  # a disc (a non-red distractor)
            rad = max(2, min(w, h) // 2)
            cv2.circle(img, (x0 + rad, y0 + rad), rad, [float(v) for v in colour()], -1,
                       cv2.LINE_AA)
    texture = rng.standard_normal((height, width), dtype=np.float32) * 14.0
    texture = cv2.GaussianBlur(texture, (0, 0), 1.2)
    img += texture[..., None]  # grey: changes value and saturation, never hue
    return np.clip(img, 0, 255).astype(np.uint8)
