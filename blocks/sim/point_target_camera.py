import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.blocks.camera._intrinsics import PINHOLE, pinhole
from servolink.runtime.api.camera_model import CameraModel
from servolink.runtime.api.params import Param

from .free_camera import checked_pose_input
from . import render
from .render import paint as _paint

# ViSP's four-point example (servoSimuFourPoints2DCamVelocity), in its order
_REVIEW_POINTS = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]
# a disc whose nearest rim point is closer to the camera plane than this (relative to its
# centre's depth) is not drawn: its image is no longer a bounded ellipse
_RIM_MARGIN = 1e-6


def disc_ellipse(K, centre, axis_a, axis_b, radius, color, W, H):
    """The image of a disc (centre, orthonormal in-plane axes a and b, camera frame, m)
    through the camera matrix K, in render.paint's ellipse form (a00, a01, a11, p0x, p0y,
    hx, u0, u1, v0, v1, color, centre, radius, fx, cx, cy), or None when the disc reaches
    the camera plane or misses the image.

    The rim is the image of the unit circle q1^2 + q2^2 = q3^2 under G = K [r a, r b, c]
    (homogeneous plane coordinates to pixels), so the disc's image is the conic
    p^T G^-T diag(1, 1, -1) G^-1 p <= 0: an ellipse with centre p0 and matrix A,
    (p - p0)^T A (p - p0) <= 1."""
    nearest = centre[2] - radius * math.hypot(axis_a[2], axis_b[2])
    if centre[2] <= 0 or nearest <= _RIM_MARGIN * centre[2]:
        return None
    G = K @ np.column_stack([radius * axis_a, radius * axis_b, centre])
    Gi = np.linalg.inv(G)
    Q = Gi.T @ np.diag([1.0, 1.0, -1.0]) @ Gi
    M, d = Q[:2, :2], Q[:2, 2]
    p0 = -np.linalg.solve(M, d)
    s = float(p0 @ M @ p0 - Q[2, 2])
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[0, 1]
    if not (s > 0 and det > 0 and M[0, 0] > 0):
        return None
    a00, a01, a11 = M[0, 0] / s, M[0, 1] / s, M[1, 1] / s
    p0x, p0y = float(p0[0]), float(p0[1])
    box = render.ellipse_box(a00, a01, a11, p0x, p0y, W, H)
    if box is None:
        return None
    hx, u0, u1, v0, v1 = box
    return (a00, a01, a11, p0x, p0y, hx, u0, u1, v0, v1, color, centre, radius,
            K[0, 0], K[0, 2], K[1, 2])


class PointTargetCamera(Block):
    """A camera looking at a planar target of round dots: the image, and the true point
    features, of ViSP's four-point visual servoing example.

    The camera is ViSP's (vpCameraParameters resolution, px, py, u0, v0; no distortion)
    as a CameraModel (runtime/api/camera_model.py: from_visp), pixel centres at integers,
    x right, y down, z forward: Normalize's and PoseFromPoints' parameters
    (blocks/camera/_intrinsics.py). The defaults are the review's: 640 x 480, px = py =
    840 px (py defaults to px), and ViSP's example's principal point (u0, v0) = (W / 2,
    H / 2) = (320, 240), which is half a pixel right of and below the image's geometric
    centre ((W - 1) / 2, (H - 1) / 2) = (319.5, 239.5) in this pixel convention; give u0,
    v0 for another camera.

    The target: `points` in the object frame (m; default ViSP's four at (+-0.1, +-0.1,
    0)), each the centre of a disc of dot_radius_m lying parallel to the object's x-y
    plane (a printed dot), dot_color on background_color (the target, filling the view).
    Input cMo: the object's pose in the camera (p_c = cMo p_o). Each dot's image is the
    exact perspective image of its disc, an ellipse (disc_ellipse), drawn anti-aliased by
    render.paint (exact coverage along `supersample` sub-rows of each edge pixel), so a
    blob's intensity-weighted centroid is the ellipse's centre to within 0.01 px. Dots
    are drawn whichever face of the target the camera sees, and not drawn once the disc
    reaches the camera plane (z <= 0 anywhere on its rim).

    The centre of a disc's image is not the image of its centre. It is exactly the image
    of the plane point C - (r^2 / Z) (e_z - n_z n) (C the disc's centre at depth Z, r its
    radius, n the target's normal, e_z the optical axis: the pole of the image's line at
    infinity), so perspective moves it by about f (r / Z)^2 sin(beta) sqrt(1 + x^2 + y^2)
    px at most (beta the angle between n and the optical axis, (x, y) the centre's
    normalized coordinates). On the optical axis it is exactly f r^2 sin(beta) cos(beta) /
    (Z^2 - r^2 sin^2(beta)), toward the near side: about f r^2 / (2 Z^2) at most (beta =
    45 deg), 0.042 px at 1 m for the default dot of 1 cm radius and 840 px (0.075 px at
    0.75 m); a fronto-parallel disc has none.

    Outputs: image (uint8 H x W x 3 BGR, with seeded Gaussian noise of noise_std DN, a
    frame's noise depending only on seed and the tick), points (n x 2, the normalized
    coordinates x = X / Z, y = Y / Z of the dot centres; NaN where Z <= 0), depths (n,
    Z of the dot centres, m), pixels (n x 2, their projections u, v; NaN where Z <= 0)
    and visible (n, bool: Z > 0 and the centre's projection inside the image, -0.5 <= u <
    W - 0.5, -0.5 <= v < H - 0.5).
    Ports: cMo in; image, points, depths, pixels, visible out. Sample time: inherited.
    Feedthrough: cMo.

        target: {type: PointTargetCamera, params: {dot_radius_m: 0.01, noise_std: 2}}
    """

    inputs = (In("cMo", "array", doc="4 x 4 pose of the object in the camera, m"),)
    outputs = (
        Out("image", "image", initial=None, doc="uint8 H x W x 3 BGR (a fresh array)"),
        Out("points", "array", initial=np.zeros((0, 2)),
            doc="n x 2 normalized [x, y] = [X / Z, Y / Z] of the dot centres"),
        Out("depths", "vector", initial=np.zeros(0), units="m",
            doc="n depths Z of the dot centres in the camera frame, m"),
        Out("pixels", "array", initial=np.zeros((0, 2)), units="px",
            doc="n x 2 pixels [u, v] of the dot centres"),
        Out("visible", "vector", initial=np.zeros(0, bool),
            doc="n: the centre is in front of the camera and inside the image"),
    )
    resolution = PINHOLE["resolution"]
    px = PINHOLE["px"]
    py = PINHOLE["py"]
    u0 = PINHOLE["u0"]
    v0 = PINHOLE["v0"]
    points = Param("matrix", _REVIEW_POINTS, min=-1e3, max=1e3, units="m",
                   doc="dot centres in the object frame, one row [X, Y, Z] each")
    dot_radius_m = Param("float", 0.01, min=0.0, strict_min=True, max=10.0, units="m",
                         doc="radius of each dot on the target")
    dot_color = Param("vector", [235, 235, 235], length=3, min=0, max=255, units="DN",
                      doc="[b, g, r] of the dots (white below 255: noise is not clipped)")
    background_color = Param("vector", [20, 20, 20], length=3, min=0, max=255, units="DN",
                             doc="[b, g, r] of the target around the dots (black above 0: "
                                 "noise is not clipped)")
    noise_std = Param("float", 0.0, min=0.0, max=255.0, units="DN", tunable=True,
                      doc="standard deviation of the additive Gaussian sensor noise")
    seed = Param("int", 0, min=0, doc="seed of the noise")
    supersample = Param("int", 16, min=1, max=64, doc="sub-rows per edge pixel of a dot")

    def check(self):
        if self.points.shape[1] != 3:
            raise self.error(f"points has {self.points.shape[1]} columns",
                             param="points",
                             hint="one row [X, Y, Z] (m) per dot, in the object frame, "
                                  "e.g. [[-0.1, -0.1, 0], [0.1, -0.1, 0]]")
        self._camera = pinhole(self)

    @property
    def camera(self) -> CameraModel:
        """The camera as a CameraModel (for tests and tools)."""
        return self._camera

    def start(self):
        W, H = self._camera.size
        self._background = np.empty((H, W, 3), np.float32)
        self._background[:] = np.asarray(self.background_color, np.float32)

    def output(self, cMo):
        T = checked_pose_input(self, "cMo", cMo)
        cam = self._camera
        W, H = cam.size
        centres = self.points @ T[:3, :3].T + T[:3, 3]
        depths = centres[:, 2].copy()
        with np.errstate(divide="ignore", invalid="ignore"):
            points = np.where(depths[:, None] > 0, centres[:, :2] / depths[:, None], np.nan)
        pixels = cam.project(centres)
        with np.errstate(invalid="ignore"):
            visible = (depths > 0) & (pixels[:, 0] >= -0.5) & (pixels[:, 0] < W - 0.5) & \
                (pixels[:, 1] >= -0.5) & (pixels[:, 1] < H - 0.5)
        return self.render(T), points, depths, pixels, visible

    def render(self, cMo):
        """The uint8 image at pose cMo (noise included, at this tick's seed)."""
        cam = self._camera
        W, H = cam.size
        K, R = cam.K(), cMo[:3, :3]
        color = np.asarray(self.dot_color, np.float32)
        work = self._background.copy()
        for centre in self.points @ R.T + cMo[:3, 3]:
            ell = disc_ellipse(K, centre, R[:, 0], R[:, 1], self.dot_radius_m, color, W, H)
            if ell is not None:
                _paint(work, 0, 0, ell, self.supersample, False)
        if self.noise_std > 0:
            k = int(round(self.time / self.Ts)) if self.Ts > 0 else 0
            rng = np.random.default_rng([self.seed, k])
            work += rng.standard_normal(work.shape, dtype=np.float32) * \
                np.float32(self.noise_std)
        return np.clip(np.rint(work), 0, 255).astype(np.uint8)
