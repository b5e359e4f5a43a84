import math

import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.camera_model import CameraModel, load_for_block
from servolink.runtime.api.params import Param

from ._intrinsics import PINHOLE, given, pinhole

METHODS = {"iterative": cv2.SOLVEPNP_ITERATIVE, "sqpnp": cv2.SOLVEPNP_SQPNP,
           "ippe": cv2.SOLVEPNP_IPPE, "epnp": cv2.SOLVEPNP_EPNP, "ap3p": cv2.SOLVEPNP_AP3P}
# the review's four dots, ViSP's order (servoSimuFourPoints2DCamVelocity's point[0..3])
REVIEW_DOTS = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]
# below this fraction of the target's extent a direction of the points is flat: points
# that far off one plane are coplanar, that far off one line collinear
FLAT = 1e-6
_REFINE_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
_TU_FIRST = [3, 4, 5, 0, 1, 2]  # cv2's Jacobian columns are [rvec, tvec]: to [t, theta-u]


def shape_of(points) -> tuple[bool, bool]:
    """(coplanar, spans a plane at least) of points (m, 3), from the singular values of
    the points about their mean."""
    if len(points) < 3:
        return True, False
    s = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return bool(s[2] <= FLAT * s[0]), bool(s[1] > FLAT * s[0])


def points_needed(method: str, coplanar: bool) -> int:
    """The fewest points that give `method` one pose: 4 (the review's "at least 4 key
    points"; with 3, P3P has up to four poses), 6 for iterative on points off one plane
    (its first pose is a DLT); ap3p takes exactly 4."""
    return 6 if method == "iterative" and not coplanar else 4


def pose_matrix(rvec, tvec) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.asarray(rvec, float).reshape(3))[0]
    pose[:3, 3] = np.asarray(tvec, float).reshape(3)
    return pose


def _nan(*shape):
    value = np.full(shape, np.nan)
    value.setflags(write=False)
    return value


NO_POSE, NO_COVARIANCE = _nan(4, 4), _nan(6, 6)


class PoseFromPoints(Block):
    """The pose cMo of a known target from its image points (cv2.solvePnP), with the
    reprojection error and the pose's covariance: the review's pose from four dots.

    The target's points (target_points, n x 3, m, in its own frame o) and the image
    points uv (n x 2, px) correspond row by row: the tracker gives them in the target's
    order. The default target is the review's four dots at (+-0.1, +-0.1, 0) m in ViSP's
    order (servoSimuFourPoints2DCamVelocity): (-0.1, -0.1), (0.1, -0.1), (0.1, 0.1),
    (-0.1, 0.1). cMo is the 4 x 4 transform with p_c = cMo p_o, the camera frame OpenCV's
    and ViSP's (x right, y down, z forward, m): cv2's rvec (theta-u) and tvec.

    The camera: `camera_file` (OpenCV FileStorage YAML/XML or ROS camera_info, with its
    distortion), or the pinhole camera of ViSP's intrinsics resolution, px, py (default
    px), u0, v0 (default W / 2, H / 2): Normalize's and PointTargetCamera's parameters
    (blocks/camera/_intrinsics.py), default the review's vpCameraParameters(840, 840,
    W / 2, H / 2) at 640 x 480, principal point (320, 240) (not (W - 1) / 2 = 319.5, the
    centre of the pixel grid, which from_fov cameras use). px != py is fine. Intrinsics
    set to other than their defaults alongside camera_file are refused (the file replaces
    them), and so is a camera file with skew (cv2.solvePnP does not model it).

    Points left out: rows with a NaN or infinite coordinate, and rows whose `valid` flag
    is false (when connected). With fewer than the method needs left (points_needed: 4;
    iterative on points off one plane 6; ap3p exactly 4), or the points left on one line,
    or no pose found, or a pose that puts a used point at or behind the camera: valid is
    false, cMo holds the last pose found (NaN before the first), rms_px and covariance
    are NaN.

    method (cv2.SOLVEPNP_*): iterative (Levenberg-Marquardt from a homography, or a DLT
    off one plane), sqpnp (globally optimal), ippe (coplanar targets only), epnp, ap3p
    (exactly 4 points). A target with fewer points than the method needs, off one plane
    for ippe, or of other than 4 points for ap3p, is refused. Planar ambiguity: IPPE finds
    the two poses of a plane that fit the points; the one with the smaller reprojection
    error is returned (cv2.solvePnP's choice); near a fronto-parallel view both fit
    almost equally and noise may pick either, which use_previous avoids. refine: none,
    lm (cv2.solvePnPRefineLM) or vvs (cv2.solvePnPRefineVVS, virtual visual servoing,
    ViSP's VIRTUAL_VS the review uses), from the method's pose, to 1e-12 or 100 steps.

    use_previous: once a pose is held, start from it instead of solving anew, as the
    review's tracking loop does (ViSP's VIRTUAL_VS from the last cMo): iterative through
    useExtrinsicGuess; the other methods ignore a guess, so there the last pose is
    refined by `refine` (use_previous with refine none is then refused). From a held pose
    4 points suffice for every method (no DLT to start). The refinement finds the local
    minimum on the last pose's side of a planar target's ambiguity, so a pose that jumps
    to the other side is tracked wrongly (rms_px shows it); after a loss the held pose is
    still the start.

    rms_px = sqrt(sum_i |uv_i - p_i|^2 / m) over the m points used, p_i their
    cv2.projectPoints with the pose found (the RMS distance, px; OpenCV's solvePnPGeneric
    reports sqrt(sum / 2m), per coordinate). covariance: the 6 x 6 covariance of
    [tx, ty, tz, tux, tuy, tuz] (m, rad; theta-u is cv2's rvec) to first order,
    sigma^2 (J^T J)^-1, J the 2m x 6 Jacobian of the projected pixels (cv2.projectPoints)
    at the pose, sigma^2 = sum_i |uv_i - p_i|^2 / (2m - 6) the residual variance per
    pixel coordinate (independent noise of equal variance on u and v assumed). It is the
    covariance of a least-squares pose (refine lm or vvs, or iterative); with m = 4 only
    2 residual degrees of freedom estimate sigma^2, so it fluctuates by 100 % from frame
    to frame.

    Sample time: inherited. Feedthrough: uv, valid.

        pose: {type: PoseFromPoints, params: {method: ippe, refine: vvs}}
    """

    inputs = (In("uv", "array", units="px",
                 doc="(n, 2) [u, v] image points in the target's point order, px"),
              In("valid", "vector", optional=True, default=None,
                 doc="(n,) true where the point was found (PointTracker's lost through "
                     "Logical NOT; default: every finite row)"))
    outputs = (Out("cMo", "array", initial=NO_POSE,
                   doc="4 x 4 pose of the target in the camera, p_c = cMo p_o (held when "
                       "not valid; NaN before the first)"),
               Out("rms_px", "scalar", initial=math.nan, units="px",
                   doc="RMS reprojection distance of the points used (NaN when not valid)"),
               Out("covariance", "array", initial=NO_COVARIANCE,
                   doc="6 x 6 covariance of [t, theta-u] (m, rad), sigma^2 (J^T J)^-1"),
               Out("valid", "scalar", dtype="bool",
                   doc="a pose was found from enough points at this tick"))
    states = ("_pose", "_have_pose")

    target_points = Param("matrix", REVIEW_DOTS, units="m",
                          doc="the target's points in its own frame, one row [x, y, z] "
                              "per point (default: the review's four dots)")
    camera_file = Param("str", None, doc="the camera's file (OpenCV FileStorage YAML/XML "
                                         "or ROS camera_info); replaces resolution, px, "
                                         "py, u0, v0")
    resolution = PINHOLE["resolution"]
    px = PINHOLE["px"]
    py = PINHOLE["py"]
    u0 = PINHOLE["u0"]
    v0 = PINHOLE["v0"]
    method = Param("choice", "ippe", choices=tuple(METHODS),
                   doc="cv2.solvePnP's method (SOLVEPNP_ITERATIVE, _SQPNP, _IPPE, _EPNP, "
                       "_AP3P)")
    refine = Param("choice", "vvs", choices=("none", "lm", "vvs"),
                   doc="refinement of the method's pose: cv2.solvePnPRefineLM or "
                       "solvePnPRefineVVS")
    use_previous = Param("bool", False, doc="start from the last pose found "
                                            "(useExtrinsicGuess, or refine from it)")

    def check(self):
        stray = given(self) if self.camera_file is not None else []
        if stray:
            raise self.error(f"{stray[0]} is one of the pinhole camera's intrinsics, which "
                             "camera_file replaces", param=stray[0],
                             hint="camera_file alone, or the intrinsics resolution, px, py, "
                                  "u0, v0 without it")
        points = np.asarray(self.target_points, float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise self.error(f"target_points has rows of {points.shape[-1]} numbers",
                             param="target_points",
                             hint="one row [x, y, z] (m) per point of the target")
        coplanar, spans_plane = shape_of(points)
        n, method = len(points), self.method
        need = points_needed(method, coplanar)
        if n < need:
            off = " off one plane" if method == "iterative" and not coplanar else ""
            raise self.error(f"method {method} needs at least {need} points{off}; the "
                             f"target has {n}", param="method",
                             hint=f"give the target {need} points or more, or another "
                                  "method (sqpnp, epnp: 4 points anywhere)")
        if method == "ap3p" and n != 4:
            raise self.error(f"method ap3p takes exactly 4 points; the target has {n}",
                             param="method", hint="iterative, sqpnp or epnp for more points")
        if method == "ippe" and not coplanar:
            raise self.error("method ippe needs a coplanar target; target_points are off "
                             "one plane", param="method",
                             hint="sqpnp, epnp or iterative for a 3D target")
        if not spans_plane:
            raise self.error("target_points lie on one line: their pose is not defined "
                             "(a turn about that line moves no point)",
                             param="target_points", hint="points spanning a plane or more")
        if self.use_previous and method != "iterative" and self.refine == "none":
            raise self.error(f"use_previous with method {method} and refine none would "
                             "never use the last pose (only iterative takes a guess)",
                             param="use_previous",
                             hint="method iterative, or refine lm or vvs")

    def configure(self):
        self._camera = self._find_camera()

    def start(self):
        self._camera = self._find_camera()
        self._target = np.asarray(self.target_points, float)
        self._K, self._dist = self._camera.K(), self._camera.dist_coeffs()
        self._pose, self._have_pose = NO_POSE, False
        self._found = None

    def _find_camera(self) -> CameraModel:
        if self.camera_file is not None:
            cam = load_for_block(self, "camera_file", self.camera_file)
            if cam.skew != 0.0:
                raise self.error(f"camera file {self.camera_file!r} has skew {cam.skew!r}, "
                                 "which cv2.solvePnP does not model", param="camera_file",
                                 hint="a camera with skew 0")
            return cam
        return pinhole(self)

    def _usable(self, uv, valid):
        """The rows of the target to use: finite uv, and valid where flags come in."""
        n = len(self._target)
        px = np.asarray(uv, dtype=float)
        if px.size == 0:
            return np.zeros(n, bool), np.full((n, 2), np.nan)
        if px.ndim != 2 or px.shape != (n, 2):
            raise self.error(f"input 'uv' has shape {px.shape}; the target has {n} points",
                             param="target_points",
                             hint=f"uv as ({n}, 2) rows [u, v] px in the target's order "
                                  "(NaN rows for points not found)")
        use = np.isfinite(px).all(axis=1)
        if valid is not None:
            flags = np.asarray(valid).reshape(-1)
            if len(flags) != n:
                raise self.error(f"input 'valid' has {len(flags)} flags for {n} points",
                                 param="target_points",
                                 hint=f"({n},) flags, one per point of the target")
            use &= flags.astype(bool)
        return use, px

    def _solve(self, obj, img):
        """(rvec, tvec) of the pose, or None."""
        K, dist = self._K, self._dist
        start = None
        if self.use_previous and self._have_pose:
            start = (cv2.Rodrigues(self._pose[:3, :3])[0].reshape(3, 1),
                     self._pose[:3, 3].reshape(3, 1).copy())
        try:
            if start is not None and self.method != "iterative":
                rvec, tvec = start  # refined below: the method has no use for a guess
            else:
                guess = start is not None
                rvec0, tvec0 = start if guess else (None, None)
                ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, rvec0, tvec0,
                                              useExtrinsicGuess=guess,
                                              flags=METHODS[self.method])
                if not ok or rvec is None:
                    return None
            if self.refine == "lm":
                rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec,
                                                  _REFINE_CRITERIA)
            elif self.refine == "vvs":
                rvec, tvec = cv2.solvePnPRefineVVS(obj, img, K, dist, rvec, tvec,
                                                   _REFINE_CRITERIA)
        except cv2.error:  # a degenerate view (points nearly on one line in the image)
            return None
        rvec, tvec = np.asarray(rvec, float).reshape(3), np.asarray(tvec, float).reshape(3)
        if not (np.isfinite(rvec).all() and np.isfinite(tvec).all()):
            return None
        return rvec, tvec

    def output(self, uv, valid=None):
        self._found = None
        use, px = self._usable(uv, valid)
        obj = self._target[use]
        coplanar, spans_plane = shape_of(obj)
        m = len(obj)
        tracking = self.use_previous and self._have_pose
        # from a held pose no method starts from scratch: 4 points settle it
        need = 4 if tracking else points_needed(self.method, coplanar)
        if m < need or not spans_plane or (self.method == "ap3p" and m != 4):
            return self._pose, math.nan, NO_COVARIANCE, False
        img = np.ascontiguousarray(px[use])
        solution = self._solve(obj, img)
        if solution is None:
            return self._pose, math.nan, NO_COVARIANCE, False
        rvec, tvec = solution
        pose = pose_matrix(rvec, tvec)
        if not ((obj @ pose[:3, :3].T + pose[:3, 3])[:, 2] > 0).all():
            return self._pose, math.nan, NO_COVARIANCE, False
        projected, jacobian = cv2.projectPoints(obj.reshape(-1, 1, 3), rvec, tvec,
                                                self._K, self._dist)
        residual = (projected.reshape(-1, 2) - img).reshape(-1)
        squares = float(residual @ residual)
        rms = math.sqrt(squares / m)
        J = jacobian[:, _TU_FIRST]
        try:
            covariance = squares / (2 * m - 6) * np.linalg.inv(J.T @ J)
        except np.linalg.LinAlgError:
            covariance = NO_COVARIANCE
        self._found = pose
        return pose, rms, covariance, True

    def update(self, uv, valid=None):
        if self._found is not None:
            self._pose, self._have_pose = self._found, True
