import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.camera_model import CameraModel, load_for_block
from servolink.runtime.api.params import Param

INTERPOLATION = {"nearest": cv2.INTER_NEAREST, "linear": cv2.INTER_LINEAR,
                 "cubic": cv2.INTER_CUBIC, "lanczos4": cv2.INTER_LANCZOS4}


class Undistort(Block):
    """Remove a camera's lens distortion from its images (cv2.remap with maps computed once).

    The camera comes from `camera_file` (OpenCV FileStorage YAML/XML or ROS camera_info,
    runtime/api/camera_model.py), or from the parameters resolution, fx, fy, cx, cy, skew
    and dist (OpenCV's order k1, k2, p1, p2[, k3[, k4, k5, k6]]). The output is the image
    the same camera would take without distortion: with `alpha` not given, through the
    same camera matrix K (pixels near the centre keep their place); with alpha in [0, 1],
    through cv2.getOptimalNewCameraMatrix's matrix (0: every output pixel valid, some of
    the input cropped; 1: every input pixel kept, black borders). The map from each
    output pixel to the input is computed at start (cv2.initUndistortRectifyMap, as
    fixed-point maps for a fast remap) and applied per frame with the chosen
    interpolation; output pixels that map outside the input are black. The input must
    have the camera's size. The new camera matrix is an output, for what follows.

    direction: distort does the reverse: it takes the image of the distortion-free camera
    (the new matrix) and gives the image the real camera would take, each output pixel
    read where its ray (CameraModel.undistort_pixels, iterated to 1e-12) lands in the
    distortion-free image; a synthetic scene rendered ideally then looks as through the
    real lens.

    Sample time: inherited. Feedthrough: image.

        undistort: {type: Undistort, params: {camera_file: cameras/c920.yaml}}
    """

    releases_gil = True  # whole-image OpenCV calls
    inputs = (In("image", "image", doc="uint8 H x W (x 3) image of the camera"),)
    outputs = (Out("image", "image", initial=None, doc="the undistorted image, same size"),
               Out("camera_matrix", "array", initial=np.eye(3),
                   doc="3 x 3 camera matrix of the undistorted image"))
    camera_file = Param("str", None, doc="the camera's file (OpenCV FileStorage YAML/XML "
                                         "or ROS camera_info); or give the parameters")
    resolution = Param("vector", None, length=2, integer=True, min=1, units="px",
                       doc="image size [W, H] (without camera_file)")
    fx = Param("float", None, min=0.0, strict_min=True, units="px",
               doc="focal length along u (without camera_file)")
    fy = Param("float", None, min=0.0, strict_min=True, units="px",
               doc="focal length along v (without camera_file; default fx)")
    cx = Param("float", None, units="px", doc="principal point column; default (W - 1) / 2")
    cy = Param("float", None, units="px", doc="principal point row; default (H - 1) / 2")
    skew = Param("float", 0.0, units="px", doc="skew (K[0][1])")
    dist = Param("vector", [0.0, 0.0, 0.0, 0.0, 0.0],
                 doc="distortion k1, k2, p1, p2[, k3[, k4, k5, k6]] (4, 5 or 8 numbers)")
    alpha = Param("float", None, min=0.0, max=1.0,
                  doc="free scaling of cv2.getOptimalNewCameraMatrix; default: keep K")
    interpolation = Param("choice", "linear", choices=tuple(INTERPOLATION),
                          doc="cv2.remap interpolation")
    direction = Param("choice", "undistort", choices=("undistort", "distort"),
                      doc="undistort the camera's images, or distort ideal ones")

    def check(self):
        if self.camera_file is None:
            if self.resolution is None or self.fx is None:
                raise self.error("give camera_file, or resolution and fx (with fy, cx, cy, "
                                 "dist as needed)", param="camera_file",
                                 hint="camera_file: path/to/camera.yaml")
            if len(self.dist) not in (4, 5, 8):
                raise self.error(f"{len(self.dist)} coefficients", param="dist",
                                 hint="4, 5 or 8: k1, k2, p1, p2[, k3[, k4, k5, k6]]")

    def camera(self) -> CameraModel:
        if self.camera_file is not None:
            return load_for_block(self, "camera_file", self.camera_file)
        w, h = (int(v) for v in self.resolution)
        return CameraModel(w, h, self.fx, self.fy if self.fy is not None else self.fx,
                           self.cx if self.cx is not None else (w - 1) / 2.0,
                           self.cy if self.cy is not None else (h - 1) / 2.0,
                           skew=self.skew, dist=tuple(self.dist))

    def configure(self):
        self._cam = self.camera()

    def start(self):
        cam = self._cam = self.camera()
        if self.alpha is None:
            new_K = cam.K()
        else:
            if cam.skew:
                raise self.error("alpha needs a camera without skew "
                                 "(cv2.getOptimalNewCameraMatrix ignores it)", param="alpha",
                                 hint="leave alpha out")
            new_K, _ = cv2.getOptimalNewCameraMatrix(cam.K(), cam.dist_coeffs(), cam.size,
                                                     self.alpha, cam.size)
        self._K = np.array(new_K, dtype=float)
        self._K.setflags(write=False)
        if self.direction == "undistort":
            self._maps = cam.rectify_maps(self._K, m1type=cv2.CV_16SC2)
        else:
            ideal = CameraModel(cam.width, cam.height, self._K[0, 0], self._K[1, 1],
                                self._K[0, 2], self._K[1, 2], skew=self._K[0, 1])
            xy = cam.undistort_to_pixels(cam.grid(cam.width, cam.height), ideal)
            mx = xy[:, 0].reshape(cam.height, cam.width).astype(np.float32)
            my = xy[:, 1].reshape(cam.height, cam.width).astype(np.float32)
            self._maps = cv2.convertMaps(mx, my, cv2.CV_16SC2)
        self._interp = INTERPOLATION[self.interpolation]
        self._buf = None

    def output(self, image):
        if not isinstance(image, np.ndarray) or image.ndim not in (2, 3):
            raise self.error(f"input 'image' must be an H x W (x C) image, got "
                             f"{type(image).__name__}")
        h, w = image.shape[:2]
        if (w, h) != self._cam.size:
            raise self.error(f"the image is {w} x {h} px and the camera "
                             f"{self._cam.width} x {self._cam.height}",
                             param="camera_file" if self.camera_file else "resolution",
                             hint="the camera's calibration at the image's resolution "
                                  "(CameraModel.scaled gives it at another)")
        if self._buf is None or self._buf.shape != image.shape or \
                self._buf.dtype != image.dtype:
            self._buf = np.empty_like(image)
        cv2.remap(image, self._maps[0], self._maps[1], self._interp, dst=self._buf,
                  borderMode=cv2.BORDER_CONSTANT)
        return self._buf, self._K

