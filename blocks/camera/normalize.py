import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.camera_model import CameraModel, load_for_block
from servolink.runtime.api.params import Param

from . import _select


class Normalize(Block):
    """Pixels to normalized image coordinates: (x, y) = K^-1 [u, v, 1] after undistortion,
    the point features of visual servoing (x = X / Z, y = Y / Z in the camera's axes).

    The camera, as Project's and BackProject's: `camera_file` (one camera), the `side`
    camera of a stereo `calibration` file, ViSP's intrinsics px, py, u0, v0 (with kud or
    kdu, vpCameraParameters; CameraModel.from_visp converts them), or today's ideal
    camera from resolution and hfov_deg (CameraModel.from_fov). A pixel is undistorted to
    the ray (x, y, 1) of the camera's OpenCV axes (x right, y down, z forward) by
    CameraModel.undistort_pixels (K^-1, then cv2.undistortPoints iterated to 1e-12,
    CAM-2); without distortion x = (u - u0 - skew y) / px, y = (v - v0) / py. A row with
    a NaN (PointTracker's dot not yet found) gives a NaN row.

    Sample time: inherited. Feedthrough: uv.

        features: {type: Normalize, params: {px: 840, py: 840, u0: 320, v0: 240}}
    """

    inputs = (In("uv", "array", doc="n x 2 [u, v] px"),)
    outputs = (Out("xy", "array", initial=np.zeros((0, 2)),
                   doc="n x 2 [x, y] normalized image coordinates (undistorted)"),)
    calibration = _select.PARAMS["calibration"]
    camera_file = _select.PARAMS["camera_file"]
    side = _select.PARAMS["side"]
    px = Param("float", None, min=0.0, strict_min=True, units="px",
               doc="ViSP camera: focal length along u (pixels per unit of x)")
    py = Param("float", None, min=0.0, strict_min=True, units="px",
               doc="ViSP camera: focal length along v (default px)")
    u0 = Param("float", None, units="px", doc="ViSP camera: principal point column")
    v0 = Param("float", None, units="px", doc="ViSP camera: principal point row")
    kud = Param("float", 0.0, doc="ViSP camera: radial distortion, undistorted to "
                                  "distorted (OpenCV's k1)")
    kdu = Param("float", 0.0, doc="ViSP camera: radial distortion, distorted to "
                                  "undistorted (fitted to OpenCV's k1, k2, k3)")
    resolution = Param("vector", [320, 240], length=2, integer=True, min=1, units="px",
                       doc="ViSP or ideal camera: image size [W, H]")
    hfov_deg = _select.PARAMS["hfov_deg"]

    def check(self):
        given = [name for name in ("camera_file", "calibration", "px")
                 if getattr(self, name) is not None]
        if len(given) > 1:
            raise self.error(f"{' and '.join(given)} both choose the camera", param=given[1],
                             hint="one of camera_file, calibration (with side), or ViSP's "
                                  "px, py, u0, v0")
        if self.px is None:
            stray = [name for name in ("py", "u0", "v0") if getattr(self, name) is not None]
            stray += [name for name in ("kud", "kdu") if getattr(self, name) != 0.0]
            if stray:
                raise self.error(f"{stray[0]} is one of ViSP's intrinsics, given without px",
                                 param=stray[0], hint="px, py, u0, v0 together (py "
                                                      "defaults to px)")
        else:
            for name in ("u0", "v0"):
                if getattr(self, name) is None:
                    raise self.error(f"a ViSP camera needs {name} (the principal point)",
                                     param=name, hint="u0 and v0 in px; ViSP's example "
                                                      "at 640 x 480: u0 = 320, v0 = 240 "
                                                      "(W / 2, H / 2)")
            if self.kud != 0.0 and self.kdu != 0.0:
                raise self.error("kud and kdu both given: one model of the lens",
                                 param="kdu", hint="kud (OpenCV's k1, exact) or kdu "
                                                   "(fitted), not both")

    def camera(self) -> CameraModel:
        if self.camera_file is not None:
            return load_for_block(self, "camera_file", self.camera_file)
        if self.calibration is not None:
            stereo = load_for_block(self, "calibration", self.calibration, stereo=True)
            return stereo.camera(self.side)
        w, h = (int(v) for v in self.resolution)
        if self.px is not None:
            return CameraModel.from_visp(w, h, self.px,
                                         self.py if self.py is not None else self.px,
                                         self.u0, self.v0, kud=self.kud, kdu=self.kdu)
        return CameraModel.from_fov(w, h, self.hfov_deg)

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
