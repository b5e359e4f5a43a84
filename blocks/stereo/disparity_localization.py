import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.camera_model import load_for_block
from servolink.runtime.api.params import Param

_EMPTY2 = np.zeros((0, 2))
_EXACT_COMPONENT = 8  # larger groups of mutually compatible blobs are matched greedily
_SMALL = 100  # m n pairs at most: compared on Python floats (_compatible_lists); more on
#               numpy arrays, which are cheaper from about 10 x 10 blobs on one row


class DisparityLocalization(Block):
    """Match left and right blobs and triangulate each match into the rig frame.

    Geometry (docs/vision-conventions.md): a parallel pinhole rig, x forward, y left,
    z up, origin midway between the optical centres, left camera at y = +b/2. Focal length
    in pixels f = focal_px, or f = (W / 2) / tan(hfov / 2); principal point (cx, cy) = given,
    or ((W - 1) / 2, (H - 1) / 2). For a left blob (u_l, v_l) matched to a right blob
    (u_r, v_r):

        d = u_l - u_r                                (disparity, px)
        x = f b / d
        y = -((u_l + u_r) / 2 - cx) x / f
        z = -((v_l + v_r) / 2 - cy) x / f

    A pair with d <= 0 is reported invalid: NaN position, valid = false, never an infinite
    or negative depth; `count` counts only valid pairs.

    Matching. Left blob i and right blob j are compatible when |v_l - v_r| <= epipolar_tol_px
    (the epipolar constraint of a rectified rig) and, when both areas are connected,
    max(a_l, a_r) / min(a_l, a_r) <= area_ratio_max. Their cost is
    |v_l - v_r| / epipolar_tol_px + |ln(a_l / a_r)| / ln(area_ratio_max). The assignment is
    one-to-one: first the largest number of pairs with d > 0 (and d <= max_disparity_px when
    given), the smallest total cost among those (exact for groups of up to 8 mutually
    reachable blobs, greedy by cost beyond); then the ordering constraint: two pairs on the
    same rows whose order differs between the views are swapped when the swapped pairs are
    compatible too. Left blobs still unmatched are paired, invalid, with a remaining
    compatible right blob of disparity <= 0, so such an object is visible as an invalid row.
    The result is deterministic (ties go to the lower index).

    Sphere correction. The image of a sphere is not centred on the projection of its
    centre: its silhouette is an ellipse whose centre is the projected centre scaled away
    from the principal point by x^2 / (x^2 - R^2) (x: depth, R: radius). For a parallel rig
    both views and the disparity scale alike, so y and z above are exact while the depth
    comes out as x' = x - R^2 / x (relative error -R^2 / x^2: -1.8 % for a 2 cm ball at
    15 cm, 0.007 % at 2.33 m). With object_radius_m = R > 0 the depth is corrected,
    x = (x' + sqrt(x'^2 + 4 R^2)) / 2, y and z kept.

    The outputs have one row per left blob (K = M), in the left blob order.

    Calibrated cameras (CAM-5). With `calibration: stereo.yaml` (a StereoModel file:
    intrinsics, distortion, R, T; runtime/api/camera_model.py) baseline_m, focal_px,
    hfov_deg, resolution, cx and cy are not used. The rectification is cv2.stereoRectify
    with CALIB_ZERO_DISPARITY and `alpha`; each blob centroid is undistorted and
    rectified (cv2.undistortPoints with R1/P1 on the left, R2/P2 on the right, iterated
    to 1e-12), unless `rectified_input` says the blobs come from images StereoRectify
    already rectified with the same file and alpha. Matching above then works on the
    rectified pixels (v, the epipolar tolerance and the disparity are rectified ones), and
    a pair triangulates in the rectified left camera (f = P1[0][0], f_v = P1[1][1],
    (cx, cy) = (P1[0][2], P1[1][2]), b = -P2[0][3] / P2[0][0]):

        Z = f b / d,  X = ((u_l + u_r) / 2 - cx) Z / f + b / 2,  Y = ((v_l + v_r) / 2 - cy) Z / f_v

    turned back into the left camera by R1^T and reported in the rig frame (the left
    camera's axes, origin midway between the optical centres). The sphere correction:
    with rectified_input, Z as above (the rectified images are pinhole views of two
    parallel cameras, where it is exact); otherwise in the raw cameras, whose silhouettes
    are centred on the centre's ray scaled by c_z^2 / (c_z^2 - R^2) about their own
    principal points (mapped through the rectification that centre is not the
    rectified camera's scaling: 0.09 % of depth at 15 cm on a rig with a 1 degree yaw):
    each raw ray is scaled back with c_z from the estimate and the pair triangulated
    again, to a fixed point (exact for pinhole cameras; with distortion the silhouette's
    centroid is not the distorted ellipse centre, up to 0.4 px apart near a corner at
    k1 = -0.25, which is not corrected). For the ideal rig's file (StereoModel.from_rig)
    this is the parallel-rig formula.

        locate:
          type: DisparityLocalization
          params: {baseline_m: 0.0509, hfov_deg: 60, resolution: [320, 240],
                   epipolar_tol_px: 2, area_ratio_max: 2, object_radius_m: 0.02}
    """

    inputs = (
        In("left_centroids", "array",
           doc="left blob centroids (BlobAnalysis's), (M, 2) rows [u, v] px"),
        In("right_centroids", "array",
           doc="right blob centroids (BlobAnalysis's), (N, 2) rows [u, v] px"),
        In("left_areas", "vector", optional=True, doc="left blob areas (M,), px"),
        In("right_areas", "vector", optional=True, doc="right blob areas (N,), px"),
    )
    outputs = (
        Out("xyz", "array", initial=np.zeros((0, 3)), units="m",
            doc="(K, 3) [x, y, z] in the rig frame, m; NaN rows where invalid"),
        Out("disparity", "vector", initial=np.zeros(0), units="px",
            doc="(K,) u_l - u_r, px; NaN where no right blob is paired"),
        Out("count", "scalar", dtype="int", doc="number of valid rows"),
        Out("valid", "vector", initial=np.zeros(0, bool), doc="(K,) true where triangulated"),
        Out("right_index", "vector", initial=np.zeros(0, int),
            doc="(K,) index of the paired right blob, -1 if none"),
    )
    baseline_m = Param("float", 0.0509, min=0.0, strict_min=True, max=10.0, units="m",
                       tunable=True, doc="distance b between the optical centres (at most "
                                         "10 m, as SyntheticStereo's)")
    focal_px = Param("float", None, min=0.0, strict_min=True, max=1e6, units="px",
                     tunable=True, doc="focal length; default from hfov_deg and the width "
                                       "(at most 1e6 px: a 0.06 degree field at 1920 px)")
    hfov_deg = Param("float", 60.0, min=0.0, max=179.0, strict_min=True, units="deg",
                     tunable=True, doc="horizontal field of view, used when focal_px is not "
                                       "given")
    resolution = Param("vector", [320, 240], length=2, integer=True, min=1, units="px",
                       doc="image size [W, H], for f and the default principal point")
    cx = Param("float", None, units="px", tunable=True, doc="principal point column; default "
                                                          "(W - 1) / 2")
    cy = Param("float", None, units="px", tunable=True, doc="principal point row; default "
                                                          "(H - 1) / 2")
    epipolar_tol_px = Param("float", 2.0, min=0.0, units="px", tunable=True,
                            doc="largest |v_l - v_r| of a match")
    area_ratio_max = Param("float", 2.0, min=1.0, strict_min=True, tunable=True,
                           doc="largest max(a_l, a_r) / min(a_l, a_r) of a match (areas "
                               "connected)")
    max_disparity_px = Param("float", None, min=0.0, strict_min=True, units="px",
                             tunable=True, doc="largest disparity of a valid match (the "
                                               "nearest depth); default: none")
    object_radius_m = Param("float", 0.0, min=0.0, units="m", tunable=True,
                            doc="sphere radius for the silhouette-centroid depth correction; "
                                "0: none")

    calibration = Param("str", None, doc="stereo calibration file (OpenCV FileStorage "
                                         "YAML/XML); replaces baseline_m, focal_px, "
                                         "hfov_deg, resolution, cx, cy")
    alpha = Param("float", 0.0, min=0.0, max=1.0,
                  doc="with calibration: cv2.stereoRectify's free scaling")
    rectified_input = Param("bool", False, doc="with calibration: the centroids are already "
                                               "rectified (StereoRectify, same file, alpha)")

    def check(self):
        self._derive()

    def configure(self):
        self._calibrate()

    def start(self):
        self._calibrate()

    def _calibrate(self):
        """Read the calibration file once; with one, triangulation is the rectified one."""
        self._stereo = None
        if self.calibration is None:
            return
        stereo = load_for_block(self, "calibration", self.calibration, stereo=True)
        try:
            R1, R2, P1, P2 = stereo.rectification(self.alpha)[:4]
        except Exception as exc:  # GraphError (sizes, skew) or cv2.error
            raise self.error(f"cannot rectify {self.calibration!r}: {exc}",
                             param="calibration") from None
        self._stereo = stereo
        self._rect = tuple(np.asarray(a, float) for a in (R1, R2, P1, P2))
        self._triangulate = self._triangulate_rectified  # this instance's triangulation

    def _rectify_blobs(self, left, right):
        """The centroids as rectified pixels (calibration given, rectified_input false)."""
        if self.calibration is None or self.rectified_input:
            return left, right
        if getattr(self, "_stereo", None) is None:
            self._calibrate()
        R1, R2, P1, P2 = self._rect
        # the rays (undistorted normalized coordinates) of the raw centroids, kept for the
        # sphere correction in each raw camera (_sphere_refine)
        self._rays = (self._stereo.left.undistort_pixels(left),
                      self._stereo.right.undistort_pixels(right))
        return (_rectify_rays(self._rays[0], R1, P1), _rectify_rays(self._rays[1], R2, P2))

    def _rectified_point(self, ul, vl, ur, vr):
        """(X, Y, Z) (K, 3) in the rectified left camera of rectified pixel pairs."""
        _R1, _R2, P1, P2 = self._rect
        f, fv, cx, cy = P1[0, 0], P1[1, 1], P1[0, 2], P1[1, 2]
        b = -P2[0, 3] / P2[0, 0]
        d = ul - ur
        Z = f * b / d
        X = ((ul + ur) / 2.0 - cx) * Z / f + b / 2.0
        Y = ((vl + vr) / 2.0 - cy) * Z / fv
        return np.column_stack([X, Y, Z])

    def _triangulate_rectified(self, ul, vl, ur, vr, xyz=None, rows=None, right_rows=None):
        """Triangulate in the rectified left camera, report in the rig frame; returns the
        (K, 3) positions, and writes them into xyz[rows] when given. right_rows: the
        paired right blobs' indices (for the sphere correction in the raw cameras)."""
        R1 = self._rect[0]
        p = self._rectified_point(ul, vl, ur, vr)
        r = self.object_radius_m
        if r > 0:
            Z = p[:, 2]
            p[:, 2] = (Z + np.sqrt(Z * Z + 4.0 * r * r)) / 2.0
            if not self.rectified_input and right_rows is not None and \
                    getattr(self, "_rays", None) is not None:
                p = self._sphere_refine(p, self._rays[0][rows], self._rays[1][right_rows], r)
        out = self._stereo.left_to_rig(p @ R1)  # R1^T per row
        if xyz is not None:
            xyz[rows] = out
        return out

    def _sphere_refine(self, p, ray_l, ray_r, r, steps=8):
        """The sphere correction in the raw cameras: the silhouette of a sphere (centre
        depth c_z in a camera, radius r) is centred on the ray (x, y) c_z^2 / (c_z^2 - r^2)
        of its centre's ray (x, y) -- scaled about that camera's principal point, not the
        rectified camera's. So each raw ray is scaled back by (c_z^2 - r^2) / c_z^2 with
        c_z from the current estimate, rectified and triangulated again (no correction):
        a fixed point whose error shrinks by about 2 r^2 / c_z^2 a step (0.04 at 15 cm
        for a 2 cm ball); `steps` at most, until the position moves less than 1e-12 m."""
        R1, R2, P1, P2 = self._rect
        R, T = self._stereo.R, self._stereo.T
        for _ in range(steps):
            pl = p @ R1  # the raw left camera's frame
            pr = pl @ R.T + T
            zl, zr = pl[:, 2:3], pr[:, 2:3]
            if not (np.all(zl > r) and np.all(zr > r)):
                return p  # a sphere reaching a camera: keep the rectified correction
            ql = _rectify_rays(ray_l * ((zl * zl - r * r) / (zl * zl)), R1, P1)
            qr = _rectify_rays(ray_r * ((zr * zr - r * r) / (zr * zr)), R2, P2)
            new = self._rectified_point(ql[:, 0], ql[:, 1], qr[:, 0], qr[:, 1])
            done = np.abs(new - p).max() < 1e-12
            p = new
            if done:
                break
        return p

    def params_changed(self, names):
        self._derive()

    def _derive(self):
        w, h = float(self.resolution[0]), float(self.resolution[1])
        if self.focal_px is not None:
            self._f = self.focal_px
        else:
            half = math.tan(math.radians(self.hfov_deg) / 2.0)
            f = (w / 2.0) / half if half > 0 else math.inf
            if not math.isfinite(f):  # a field of view of a denormal fraction of a degree
                raise self.error(f"a field of view of {self.hfov_deg!r} deg gives no finite "
                                 "focal length", param="hfov_deg",
                                 hint="a camera's horizontal field of view in degrees, "
                                      "(0, 179]; or give focal_px")
            self._f = f
        self._cx = self.cx if self.cx is not None else (w - 1.0) / 2.0
        self._cy = self.cy if self.cy is not None else (h - 1.0) / 2.0

    # -- matching ---------------------------------------------------------------------
    # One rule, two representations: _compatible_arrays (numpy, for many pairs) and
    # _compatible_lists (Python floats pair by pair, for the usual few blobs -- 5 x 5 in
    # the thesis scene -- where numpy's per-call overhead on tiny arrays would be most of
    # the work). Both list the same compatible pairs with the same values bit for bit
    # (the same IEEE operations in the same order; the logarithm is numpy's in both), and
    # everything after them -- _assign, _uncross, the invalid rows, the triangulation
    # formula -- is one code for either.
    def _compatible(self, left, right, la, ra, left_rows, right_rows):
        """The compatible pairs (i, j), row-major; the valid candidates among them (d > 0,
        d <= max_disparity_px), row-major; their cost and their disparity d = u_l - u_r
        as dicts by (i, j). left/right: (M, 2)/(N, 2) arrays, left_rows/right_rows the
        same as lists."""
        if len(left_rows) * len(right_rows) <= _SMALL:
            return self._compatible_lists(left_rows, right_rows, la, ra)
        return self._compatible_arrays(left, right, la, ra)

    def _compatible_arrays(self, left, right, la, ra):
        """_compatible on numpy (M, N) arrays."""
        dv = np.abs(left[:, 1][:, None] - right[:, 1][None, :])
        disparity = left[:, 0][:, None] - right[:, 0][None, :]
        tol = self.epipolar_tol_px
        ok = dv <= tol
        cost = dv / max(tol, 1e-9)
        if la is not None and ra is not None:
            hi = np.maximum(la[:, None], ra[None, :])
            lo = np.minimum(la[:, None], ra[None, :])
            if 0.0 < lo.min() and hi.max() < math.inf:  # the usual case: no 0, inf, NaN
                ratio = hi / lo
            else:
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratio = hi / lo
                ratio = np.where(np.isfinite(ratio), ratio, np.inf)
            ok &= ratio <= self.area_ratio_max
            with np.errstate(divide="ignore"):
                cost = cost + np.log(ratio) / math.log(self.area_ratio_max)
        good = disparity > 0
        if self.max_disparity_px is not None:
            good &= disparity <= self.max_disparity_px
        rows, cols = ok.nonzero()
        pairs = list(zip(rows.tolist(), cols.tolist()))
        valid = [p for p, g in zip(pairs, good[rows, cols].tolist()) if g]
        return (pairs, valid, dict(zip(pairs, cost[rows, cols].tolist())),
                dict(zip(pairs, disparity[rows, cols].tolist())))

    def _compatible_lists(self, left, right, la, ra):
        """_compatible_arrays pair by pair on Python floats. Per element numpy computes
        dv = |v_l - v_r|, d = u_l - u_r, dv / max(tol, 1e-9); the area ratio
        np.maximum / np.minimum (NaN if either area is NaN), any non-finite ratio (an area
        0, inf or NaN) inf; cost + np.log(ratio) / ln(area_ratio_max). Python's float
        operations are the same IEEE ones; np.minimum/np.maximum's NaN propagation and
        x / 0 are spelled out (_area_ratio), and the logarithm is np.log's, called once
        on the compatible pairs' ratios: math.log can differ from it by an ulp, which
        could flip a near tie between two assignments' total costs, while np.log gives
        an element the same bits in a 1-D list as in the (M, N) array (one contiguous
        float64 loop either way, SIMD or not, each element on its own)."""
        tol = self.epipolar_tol_px
        scale = max(tol, 1e-9)
        dmax = self.max_disparity_px
        inf = math.inf
        areas = la is not None and ra is not None
        if areas:
            la, ra, rmax = la.tolist(), ra.tolist(), self.area_ratio_max
        rv = [v for _u, v in right]
        pairs, valid, costs, disparity, ratios = [], [], [], [], []
        for i, (ul, vl) in enumerate(left):
            for j, vr in enumerate(rv):
                dv = abs(vl - vr)
                if not dv <= tol:  # the usual case (NaN included)
                    continue
                if areas:
                    a, b = la[i], ra[j]
                    if 0.0 < a < inf and 0.0 < b < inf:  # the usual case
                        ratio = a / b if a >= b else b / a
                    else:
                        ratio = _area_ratio(a, b)
                    if not ratio <= rmax:
                        continue
                    ratios.append(ratio)
                d = ul - right[j][0]
                pairs.append((i, j))
                if d > 0 and (dmax is None or d <= dmax):
                    valid.append((i, j))
                costs.append(dv / scale)
                disparity.append(d)
        if ratios:
            if min(ratios) > 0.0:
                logs = np.log(ratios).tolist()
            else:  # a negative area: log(0) = -inf unwarned, as _compatible_arrays
                with np.errstate(divide="ignore"):
                    logs = np.log(ratios).tolist()
            scale = math.log(self.area_ratio_max)
            costs = [c + lg / scale for c, lg in zip(costs, logs)]
        return pairs, valid, dict(zip(pairs, costs)), dict(zip(pairs, disparity))

    def output(self, left_centroids, right_centroids, left_areas=None, right_areas=None):
        left, right = self._rectify_blobs(_blobs(left_centroids), _blobs(right_centroids))
        m, n = len(left), len(right)
        la = None if left_areas is None else np.asarray(left_areas, float).reshape(-1)
        ra = None if right_areas is None else np.asarray(right_areas, float).reshape(-1)
        if la is not None and len(la) != m:
            raise self.error(f"left_areas has {len(la)} entries for {m} left centroids")
        if ra is not None and len(ra) != n:
            raise self.error(f"right_areas has {len(ra)} entries for {n} right centroids")
        partner = [-1] * m
        disp_out = [math.nan] * m
        pairs = []
        if m and n:
            lrows, rrows = left.tolist(), right.tolist()
            compatible, good, cost, disparity = self._compatible(left, right, la, ra,
                                                                 lrows, rrows)
            pairs = _uncross(_assign(good, cost), good, lrows, rrows, self.epipolar_tol_px)
            for i, j in pairs:
                partner[i] = j
            if len(pairs) < m and len(compatible) > len(good):
                # Unmatched left blobs with a compatible right blob at d <= 0: invalid rows.
                taken, good = {j for _i, j in pairs}, set(good)
                rest = [(i, j) for i, j in compatible
                        if partner[i] < 0 and j not in taken and (i, j) not in good]
                for i, j in _assign(rest, cost):
                    partner[i] = j
            for i, j in enumerate(partner):
                if j >= 0:
                    disp_out[i] = disparity[i, j]
        valid = [False] * m
        for i, _j in pairs:
            valid[i] = True
        valid, partner = np.array(valid, dtype=bool), np.array(partner, dtype=int)
        if pairs and m * n <= _SMALL and getattr(self, "_stereo", None) is None:
            # a few pairs in the parallel rig: the formula on floats, pair by pair
            flat, rig = [math.nan] * (3 * m), self._rig()
            for i, j in pairs:
                (ul, vl), (ur, vr) = lrows[i], rrows[j]
                flat[3 * i:3 * i + 3] = _parallel_point(ul, vl, ur, vr, *rig, math.sqrt)
            xyz = np.array(flat, dtype=float).reshape(m, 3)
        else:
            xyz = np.full((m, 3), np.nan)
            if pairs:
                rows = valid.nonzero()[0]
                ul, vl = left[rows, 0], left[rows, 1]
                ur, vr = right[partner[rows], 0], right[partner[rows], 1]
                self._triangulate(ul, vl, ur, vr, xyz, rows, partner[rows])
        return xyz, np.array(disp_out, dtype=float), len(pairs), valid, partner

    def _rig(self):
        """The parallel rig's f, b, cx, cy and sphere radius (_parallel_point)."""
        return self._f, self.baseline_m, self._cx, self._cy, self.object_radius_m

    def _triangulate(self, ul, vl, ur, vr, xyz, rows, right_rows=None):
        """Write the positions of the pairs into xyz[rows]."""
        x, y, z = _parallel_point(ul, vl, ur, vr, *self._rig(), np.sqrt)
        xyz[rows, 0] = x
        xyz[rows, 1] = y
        xyz[rows, 2] = z


def _parallel_point(ul, vl, ur, vr, f, b, cx, cy, r, sqrt):
    """(x, y, z) of pairs in the parallel rig (focal length f, baseline b, principal point
    (cx, cy), sphere radius r), of Python floats (sqrt = math.sqrt) or numpy arrays
    (np.sqrt) alike: the same IEEE operations in the same order, so the same bits."""
    d = ul - ur
    x = f * b / d
    y = -((ul + ur) / 2.0 - cx) * x / f
    z = -((vl + vr) / 2.0 - cy) * x / f
    if r > 0:
        x = (x + sqrt(x * x + 4.0 * r * r)) / 2.0
    return x, y, z


def _rectify_rays(xy, R, P):
    """Undistorted normalized coordinates (N, 2) of a camera -> pixels of its rectified
    camera (rotation R, projection P): undistort_rectify_points after the undistortion."""
    if not len(xy):
        return np.zeros((0, 2))
    rays = np.column_stack([xy, np.ones(len(xy))]) @ np.asarray(R, float).T
    x, y = rays[:, 0] / rays[:, 2], rays[:, 1] / rays[:, 2]
    return np.column_stack([P[0, 0] * x + P[0, 1] * y + P[0, 2], P[1, 1] * y + P[1, 2]])


def _blobs(value):
    if value is None:
        return _EMPTY2
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        return _EMPTY2
    return arr.reshape(-1, 2)


def _area_ratio(a, b):
    """max(a, b) / min(a, b) of two areas as np.maximum, np.minimum and numpy's division
    give it, a non-finite ratio (an area 0, inf or NaN) as inf (_compatible_arrays)."""
    if a != a or b != b:  # np.maximum / np.minimum propagate NaN: the ratio is NaN
        return math.inf
    hi, lo = (a, b) if a >= b else (b, a)
    if lo == 0.0:  # numpy: +-inf or NaN
        return math.inf
    ratio = hi / lo
    return ratio if math.isfinite(ratio) else math.inf


def _candidates(ok):
    """The matching's interface: the candidate pairs (i, j), row-major, of a boolean
    (M, N) numpy matrix, or such a list as it is; cost[i, j] is a numpy matrix's or a
    dict's by (i, j)."""
    if isinstance(ok, np.ndarray):
        rows, cols = ok.nonzero()
        return list(zip(rows.tolist(), cols.tolist()))
    return ok


def _assign(ok, cost):
    """One-to-one pairs (i, j) among the candidates ok (_candidates): the most pairs, then
    the least total cost."""
    edges = _candidates(ok)
    by_left, by_right = {}, {}
    for i, j in edges:
        by_left.setdefault(i, []).append(j)
        by_right.setdefault(j, []).append(i)
    if len(by_left) == len(edges) == len(by_right):
        # The usual case: no blob has a second candidate, so every candidate pair is a
        # group of its own and is taken (edges are listed sorted by row).
        return list(edges)
    # Connected components of the bipartite compatibility graph: usually tiny. A pair
    # whose blobs have no other candidate is a group of its own, taken as it is.
    ok, pairs, done = set(edges), [], set()
    for start, js in by_left.items():
        if start in done:
            continue
        if len(js) == 1 and len(by_right[js[0]]) == 1:
            pairs.append((start, js[0]))
            continue
        li, rj, todo = {start}, set(), [start]
        while todo:
            for j in by_left[todo.pop()]:
                if j not in rj:
                    rj.add(j)
                    for i in by_right[j]:
                        if i not in li:
                            li.add(i)
                            todo.append(i)
        done |= li
        li, rj = sorted(li), sorted(rj)
        if len(li) <= _EXACT_COMPONENT and len(rj) <= _EXACT_COMPONENT:
            pairs += _assign_exact(li, rj, ok, cost)
        else:
            pairs += _assign_greedy(li, rj, ok, cost)
    return sorted(pairs)


def _assign_exact(li, rj, ok, cost):
    """ok: the set of candidate pairs (i, j)."""
    options = [[(1 << b, (i, j), float(cost[i, j])) for b, j in enumerate(rj) if (i, j) in ok]
               for i in li]
    last, memo = len(li), {}

    def best(k, used):
        """(-pairs, cost, chosen) for left blobs li[k:], right blobs in `used` taken."""
        if k == last:
            return (0, 0.0, ())
        key = (used << 4) | k  # k <= _EXACT_COMPONENT < 16
        if key in memo:
            return memo[key]
        result = best(k + 1, used)  # leave li[k] unmatched
        for bit, pair, c in options[k]:
            if not used & bit:
                sub = best(k + 1, used | bit)
                cand = (sub[0] - 1, sub[1] + c, (pair,) + sub[2])
                if cand[:2] < result[:2]:
                    result = cand
        memo[key] = result
        return result

    return list(best(0, 0)[2])


def _assign_greedy(li, rj, ok, cost):
    cand = sorted((float(cost[i, j]), i, j) for i in li for j in rj if (i, j) in ok)
    taken_l, taken_r, pairs = set(), set(), []
    for _c, i, j in cand:
        if i not in taken_l and j not in taken_r:
            taken_l.add(i)
            taken_r.add(j)
            pairs.append((i, j))
    return pairs


def _uncross(pairs, good, left, right, tol):
    """Swap partners of two pairs on the same rows whose left and right orders differ.
    good: the valid candidate pairs (i, j); left, right: rows [u, v]."""
    if len(pairs) < 2 or len(good) == len(pairs):
        return pairs  # a swap needs a second candidate of some blob (sorted already)
    pairs, good = list(pairs), set(good)
    for _round in range(len(pairs) ** 2 + 1):
        swapped = False
        for a in range(len(pairs)):
            for c in range(a + 1, len(pairs)):
                (i, j), (k, m) = pairs[a], pairs[c]
                if abs(left[i][1] - left[k][1]) > tol:
                    continue
                crossed = (left[i][0] - left[k][0]) * (right[j][0] - right[m][0]) < 0
                if crossed and (i, m) in good and (k, j) in good:
                    pairs[a], pairs[c] = (i, m), (k, j)
                    swapped = True
        if not swapped:
            break
    return sorted(pairs)
