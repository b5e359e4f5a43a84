import cv2
import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.camera_model import load_for_block
from servolink.runtime.api.params import Param

from .undistort import INTERPOLATION


class StereoRectify(Block):
    """Undistort and rectify a stereo pair from its calibration file: afterwards a point's
    two images lie on the same row.

    The file is a StereoModel's (runtime/api/camera_model.py: M1, D1, M2, D2, R, T as
    OpenCV's stereo_calib sample writes them, T in metres). The rectification is
    cv2.stereoRectify with CALIB_ZERO_DISPARITY and the free scaling `alpha` (0: every
    output pixel valid; 1: every input pixel kept); the maps (cv2.initUndistortRectifyMap
    with R1/P1 and R2/P2, fixed point) are computed once at start and applied per frame
    with cv2.remap. Output pixels from outside an input image are black. The rectified
    cameras' projection matrices P1, P2 are outputs: rectified pixel u = P[0][0] X / Z +
    P[0][2]; the disparity of a point at depth Z is d = u_l - u_r = -P2[0][3] / Z.
    Blobs found in the rectified images go to DisparityLocalization with the same file,
    alpha and `rectified_input: true`.

    Sample time: inherited. Feedthrough: left, right.

        rectify: {type: StereoRectify, params: {calibration: stereo.yaml}}
    """

    releases_gil = True  # whole-image OpenCV calls
    inputs = (In("left", "image", doc="left image, the calibration's size"),
              In("right", "image", doc="right image, the calibration's size"))
    outputs = (Out("left", "image", initial=None, doc="rectified left image"),
               Out("right", "image", initial=None, doc="rectified right image"),
               Out("P1", "array", initial=np.zeros((3, 4)),
                   doc="3 x 4 projection matrix of the rectified left camera"),
               Out("P2", "array", initial=np.zeros((3, 4)),
                   doc="3 x 4 projection matrix of the rectified right camera"))
    calibration = Param("str", doc="stereo calibration file (OpenCV FileStorage YAML/XML)")
    alpha = Param("float", 0.0, min=0.0, max=1.0, doc="free scaling of cv2.stereoRectify")
    interpolation = Param("choice", "linear", choices=tuple(INTERPOLATION),
                          doc="cv2.remap interpolation")

    def configure(self):
        self._stereo = load_for_block(self, "calibration", self.calibration, stereo=True)
        try:
            self._stereo.rectification(self.alpha)
        except Exception as exc:  # GraphError (sizes, skew) or cv2.error
            raise self.error(f"cannot rectify {self.calibration!r}: {exc}",
                             param="calibration") from None

    def start(self):
        if not hasattr(self, "_stereo"):
            self.configure()
        s = self._stereo
        R1, R2, P1, P2 = s.rectification(self.alpha)[:4]
        self._P = tuple(np.array(p, dtype=float) for p in (P1, P2))
        for p in self._P:
            p.setflags(write=False)
        self._maps = s.rectify_maps(self.alpha, m1type=cv2.CV_16SC2)
        self._interp = INTERPOLATION[self.interpolation]
        self._bufs = [None, None]

    def _remap(self, k, name, image):
        if not isinstance(image, np.ndarray) or image.ndim not in (2, 3):
            raise self.error(f"input {name!r} must be an H x W (x C) image, got "
                             f"{type(image).__name__}")
        h, w = image.shape[:2]
        if (w, h) != self._stereo.size:
            raise self.error(f"the {name} image is {w} x {h} px and the calibration "
                             f"{self._stereo.size[0]} x {self._stereo.size[1]}",
                             param="calibration", hint="a calibration at the images' size")
        buf = self._bufs[k]
        if buf is None or buf.shape != image.shape or buf.dtype != image.dtype:
            buf = self._bufs[k] = np.empty_like(image)
        m1, m2 = self._maps[k]
        cv2.remap(image, m1, m2, self._interp, dst=buf, borderMode=cv2.BORDER_CONSTANT)
        return buf

    def output(self, left, right):
        return (self._remap(0, "left", left), self._remap(1, "right", right),
                self._P[0], self._P[1])
