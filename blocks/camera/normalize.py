import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.camera_model import CameraModel, load_for_block
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.params import Param

from . import _select
from ._intrinsics import PINHOLE, given, optional, pinhole

ROUTES = ("camera_file", "calibration", "hfov_deg")  # each replaces the intrinsics


class Normalize(Block):
    """Pixels to normalized image coordinates: (x, y) = K^-1 [u, v, 1] after undistortion,
    the point features of visual servoing (x = X / Z, y = Y / Z in the camera's axes).

    The camera, one of:
    - the pinhole camera of ViSP's intrinsics (vpCameraParameters; the default):
      resolution, px, py (default px), u0, v0 (default W / 2, H / 2), with kud or kdu
      (ViSP's radial distortion; CameraModel.from_visp converts them). These are
      PointTargetCamera's and PoseFromPoints' parameters (blocks/camera/_intrinsics.py),
      default the review's camera, 840 x 840 px at 640 x 480, principal point (320, 240),
      so the three blocks of a servoing loop agree when none is given;
    - `camera_file` (one camera), or the `side` camera of a stereo `calibration` file;
    - the ideal camera of resolution and `hfov_deg` (CameraModel.from_fov: f = (W / 2) /
      tan(hfov / 2), principal point ((W - 1) / 2, (H - 1) / 2)), the camera of
      BallCamera, Project and BackProject.

    A file or hfov_deg replaces the intrinsics: px, py, u0, v0, kud or kdu (and, with a
    file, resolution) set to other than its default alongside one of them is refused, as
    are two of them together.

    A pixel is undistorted to the ray (x, y, 1) of the camera's OpenCV axes (x right, y
    down, z forward) by CameraModel.undistort_pixels (K^-1, then cv2.undistortPoints
    iterated to 1e-12, CAM-2); without distortion x = (u - u0 - skew y) / px, y = (v -
    v0) / py. A row with a NaN (PointTracker's dot not yet found) gives a NaN row.

    Sample time: inherited. Feedthrough: uv.

        features: {type: Normalize}    # the review's camera: 840 px, 640 x 480
        ball: {type: Normalize, params: {resolution: [320, 240], hfov_deg: 60}}
    """

    inputs = (In("uv", "array", doc="n x 2 [u, v] px"),)
    outputs = (Out("xy", "array", initial=np.zeros((0, 2)),
                   doc="n x 2 [x, y] normalized image coordinates (undistorted)"),)
    resolution = PINHOLE["resolution"]
    px = PINHOLE["px"]
    py = PINHOLE["py"]
    u0 = PINHOLE["u0"]
    v0 = PINHOLE["v0"]
    kud = Param("float", 0.0, doc="pinhole camera: ViSP's radial distortion, undistorted "
                                  "to distorted (OpenCV's k1)")
    kdu = Param("float", 0.0, doc="pinhole camera: ViSP's radial distortion, distorted to "
                                  "undistorted (fitted to OpenCV's k1, k2, k3)")
    calibration = _select.PARAMS["calibration"]
    camera_file = _select.PARAMS["camera_file"]
    side = _select.PARAMS["side"]
    hfov_deg = optional(_select.PARAMS["hfov_deg"],
                        "ideal camera (CameraModel.from_fov, at resolution): horizontal "
                        "field of view; replaces px, py, u0, v0")

    def check(self):
        routes = [name for name in ROUTES if getattr(self, name) is not None]
        if len(routes) > 1:
            raise self.error(f"{' and '.join(routes)} both choose the camera",
                             param=routes[1], hint="one of camera_file, calibration (with "
                                                   "side), hfov_deg (with resolution), or "
                                                   "the intrinsics px, py, u0, v0")
        if routes:
            route = routes[0]
            kept = ("resolution",) if route == "hfov_deg" else ()
            stray = given(self, [n for n in PINHOLE if n not in kept])
            stray += [name for name in ("kud", "kdu") if getattr(self, name) != 0.0]
            if stray:
                raise self.error(f"{stray[0]} is one of the pinhole camera's intrinsics, "
                                 f"which {route} replaces", param=stray[0],
                                 hint=f"{route} alone, or the intrinsics resolution, px, "
                                      "py, u0, v0 (kud or kdu) without it")
        elif self.kud != 0.0 and self.kdu != 0.0:
            raise self.error("kud and kdu both given: one model of the lens",
                             param="kdu", hint="kud (OpenCV's k1, exact) or kdu "
                                               "(fitted), not both")

    def camera(self) -> CameraModel:
        if self.camera_file is not None:
            return load_for_block(self, "camera_file", self.camera_file)
        if self.calibration is not None:
            stereo = load_for_block(self, "calibration", self.calibration, stereo=True)
            return stereo.camera(self.side)
        if self.hfov_deg is not None:
            w, h = (int(v) for v in self.resolution)
            try:
                return CameraModel.from_fov(w, h, self.hfov_deg, name=self.path)
            except GraphError as exc:
                raise self.error(exc.message, param="hfov_deg", hint=exc.hint) from None
        return pinhole(self, kud=self.kud, kdu=self.kdu)

    def configure(self):
        self._cam = self.camera()

    def start(self):
        self._cam = self.camera()

    def output(self, uv):
        px = np.asarray(uv, dtype=float)
        if px.size == 0:
            return np.zeros((0, 2))
        if px.ndim > 2 or px.shape[-1] != 2:
            raise self.error(f"input 'uv' must be n x 2 [u, v] px, got shape {px.shape}",
                             hint="PointTracker's points or BlobAnalysis's centroids")
        px = px.reshape(-1, 2)
        known = np.isfinite(px).all(axis=1)
        if known.all():
            return self._cam.undistort_pixels(px)
        xy = np.full(px.shape, np.nan)
        if known.any():
            xy[known] = self._cam.undistort_pixels(px[known])
        return xy
