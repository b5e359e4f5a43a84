import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.camera_model import CameraModel, load_for_block
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.params import Param

from .free_camera import checked_pose_input, inverse_pose
from .render import distorted_patch as _distorted_patch
from .render import distortion_samples as _distortion_samples
from .render import ellipse as _ellipse
from .render import paint as _paint
from .render import paint_patch as _paint_patch
from .synthetic_stereo import COLORS

_COLOR = Param("union", "red", options=(Param("choice", choices=tuple(COLORS)),
                                        Param("vector", length=3, min=0, max=255)))
_BALL = Param("record", fields={
    "color": _COLOR, "radius_m": Param("float", min=0.0, strict_min=True, units="m"),
    "position_m": Param("vector", length=3, units="m")})
_CAMERA = Param("record", fields={
    "fx": Param("float", min=0.0, strict_min=True, units="px"),
    "fy": Param("float", None, min=0.0, strict_min=True, units="px"),
    "cx": Param("float", None, units="px"), "cy": Param("float", None, units="px"),
    "skew": Param("float", 0.0, units="px"), "dist": Param("vector", None)})


class BallCamera(Block):
    """One camera at a pose given as a signal, looking at coloured balls: SyntheticStereo's
    rendering for a camera that moves (on a PanTiltHead, a FreeCamera or a robot).

    Input wMc: the camera's pose in the world (p_w = wMc p_c; the camera's axes are
    OpenCV's, x right, y down, z forward). Balls are fixed in the world (position_m,
    radius_m, color: a SyntheticStereo colour name or [b, g, r]). The camera: `camera`
    (a camera file, CameraModel.read, scaled to `resolution` if its size differs, or
    inline {fx, fy, cx, cy, skew, dist}: fy default fx, (cx, cy) default ((W - 1) / 2,
    (H - 1) / 2), OpenCV's distortion order) or, without it, CameraModel.from_fov of
    resolution and hfov_deg. Each ball is drawn as SyntheticStereo draws it, by
    render.py: the exact perspective silhouette (an ellipse), anti-aliased with
    `supersample` sub-rows per edge pixel, nearer balls over farther ones; through a
    distorted camera the pinhole silhouette on a 4 times finer canvas read through the
    distortion (render.distorted_patch). Then additive Gaussian noise of noise_std DN
    (seeded: a frame's noise depends only on seed and the tick) and rounding to uint8.

    pixels is the truth: each centre's projection (CameraModel.project, distortion
    included; NaN behind the camera). A silhouette's centroid is not there: the ellipse's
    centre is the projected centre scaled by Z^2 / (Z^2 - R^2) about the principal point
    (pinhole): R^2 / (Z^2 - R^2) of its distance from there, 0.03 px at 100 px off axis
    for a 2 cm ball at Z = 1.2 m, 0.11 px at 0.6 m.
    visible: the ball is in front of the camera and covers at least part of a pixel.
    Ports: wMc in; image, pixels (n x 2 [u, v]), visible (n, bool) out. Sample time:
    inherited. Feedthrough: wMc.

        camera: {type: BallCamera, params: {hfov_deg: 60, balls: [{color: red,
                 radius_m: 0.02, position_m: [1.0, 0.1, 0.0]}]}}
    """

    inputs = (In("wMc", "array", doc="4 x 4 pose of the camera in the world, m"),)
    outputs = (
        Out("image", "image", initial=None, doc="uint8 H x W x 3 BGR (a fresh array)"),
        Out("pixels", "array", initial=np.zeros((0, 2)), units="px",
            doc="n x 2 projections [u, v] of the ball centres (NaN behind the camera)"),
        Out("visible", "vector", initial=np.zeros(0, bool),
            doc="n bool: the ball is in front of the camera and at least partly in the "
                "image"),
    )
    resolution = Param("vector", [320, 240], length=2, integer=True, min=8, max=16384,
                       units="px", doc="image size [W, H]")
    hfov_deg = Param("float", 60.0, min=1.0, max=170.0, units="deg",
                     doc="horizontal field of view (without `camera`)")
    camera = Param("union", None, options=(Param("str"), _CAMERA),
                   doc="camera file or {fx, fy, cx, cy, skew, dist}; default from "
                       "hfov_deg")
    balls = Param("union", [{"color": "red", "radius_m": 0.02, "position_m": [1.0, 0.0, 0.0]}],
                  options=(Param("list", items=_BALL), _BALL),
                  doc="list of balls {color, radius_m, position_m} (world frame, m)")
    background_color = Param("vector", [96, 96, 96], length=3, min=0, max=255, units="DN",
                             doc="[b, g, r] of the plain background")
    noise_std = Param("float", 2.0, min=0.0, max=255.0, units="DN", tunable=True,
                      doc="standard deviation of the additive Gaussian sensor noise")
    shading = Param("bool", False, doc="Lambert shading of the balls (biases centroids)")
    supersample = Param("int", 16, min=1, max=64, doc="sub-rows per edge pixel of a ball")
    seed = Param("int", 0, min=0, doc="seed of the noise")

    def check(self):
        W, H = (int(n) for n in self.resolution)
        self._camera = self._parse_camera(W, H)
        balls = [self.balls] if isinstance(self.balls, dict) else self.balls
        self._positions = np.zeros((len(balls), 3))
        self._radii, self._colors = [], []
        for i, ball in enumerate(balls):
            for key in ("radius_m", "position_m"):
                if ball.get(key) is None:
                    raise self.error(f"ball {i}: {key} is missing", param="balls",
                                     hint="each ball: {color: red, radius_m: 0.02, "
                                          "position_m: [x, y, z]}")
            color = ball.get("color", "red")
            self._colors.append(np.array(COLORS[color] if isinstance(color, str) else color,
                                         np.float32))
            self._radii.append(float(ball["radius_m"]))
            self._positions[i] = ball["position_m"]
        self._samples = None

    def _parse_camera(self, W, H):
        spec = self.camera
        try:
            if spec is None:
                return CameraModel.from_fov(W, H, self.hfov_deg)
            if isinstance(spec, str):
                cam = load_for_block(self, "camera", spec)
                return cam if cam.size == (W, H) else cam.scaled(W, H)
            fx = float(spec["fx"])
            return CameraModel(
                W, H, fx, fx if spec.get("fy") is None else spec["fy"],
                (W - 1) / 2.0 if spec.get("cx") is None else spec["cx"],
                (H - 1) / 2.0 if spec.get("cy") is None else spec["cy"],
                spec.get("skew") or 0.0,
                (0.0,) * 5 if spec.get("dist") is None else tuple(spec["dist"]))
        except GraphError as exc:
            if exc.param:
                raise
            raise self.error(exc.message, param="camera", hint=exc.hint) from None

    @property
    def camera_model(self) -> CameraModel:
        """The camera as a CameraModel (for tests and tools)."""
        return self._camera

    def start(self):
        W, H = self._camera.size
        self._background = np.empty((H, W, 3), np.float32)
        self._background[:] = np.asarray(self.background_color, np.float32)

    def output(self, wMc):
        cMw = inverse_pose(checked_pose_input(self, "wMc", wMc))
        centres = self._positions @ cMw[:3, :3].T + cMw[:3, 3]
        image, visible = self._render(centres)
        return image, self._camera.project(centres), visible

    def _silhouette(self, n, centre):
        """Ball n's ellipse (render.ellipse) or distorted patch, or None."""
        cam = self._camera
        W, H = cam.size
        if cam.distorted:
            if self._samples is None:
                self._samples = _distortion_samples(cam)
            return _distorted_patch(cam, self._samples, centre, self._radii[n],
                                    self._colors[n], self.shading)
        if cam.fy != cam.fx or cam.skew:
            return _ellipse(centre, self._radii[n], self._colors[n], cam.fx, cam.cx, cam.cy,
                            W, H, fy=cam.fy, skew=cam.skew)
        return _ellipse(centre, self._radii[n], self._colors[n], cam.fx, cam.cx, cam.cy, W, H)

    def _render(self, centres):
        work = self._background.copy()
        visible = np.zeros(len(centres), dtype=bool)
        for n in np.argsort(-np.linalg.norm(centres, axis=1), kind="stable"):
            item = self._silhouette(n, centres[n])
            if item is None:
                continue
            if len(item) == 6:  # a distorted camera's patch
                visible[n] = _paint_patch(work, 0, 0, item)
            else:
                visible[n] = _paint(work, 0, 0, item, self.supersample, self.shading)
        if self.noise_std > 0:
            k = int(round(self.time / self.Ts)) if self.Ts > 0 else 0
            rng = np.random.default_rng([self.seed, k])
            work += rng.standard_normal(work.shape, dtype=np.float32) * \
                np.float32(self.noise_std)
        return np.clip(np.rint(work), 0, 255).astype(np.uint8), visible
