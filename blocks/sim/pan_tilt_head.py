import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.camera_model import RIG_TO_CAMERA
from servolink.runtime.api.params import Param

from .free_camera import pose_matrix

_OFFSET_HINT = "[tx, ty, tz, tux, tuy, tuz] (m, rad: theta-u)"


class PanTiltHead(Block):
    """A pan-tilt head carrying one camera, driven by rate commands: the thesis rig's
    head as an eye-in-hand plant with two degrees of freedom.

    Frames. The head's base frame is the thesis rig's (docs/vision-conventions.md: x
    forward, y left, z up, m); base_pose places it in the world. Pan turns about the
    base's z axis, positive toward +y (left, as SyntheticStereo's pan); tilt then turns
    about the panned y axis, positive raising the optical axis. At zero angles and zero
    camera_offset the camera's optical centre is where the axes cross and it looks along
    +x with OpenCV's axes (x right, y down, z forward). camera_offset is the camera's pose
    relative to that nominal mounting, in the nominal camera axes (a camera 5 cm ahead of
    the tilt axis and 3 cm above it: [0, -0.03, 0.05, 0, 0, 0]):

        wMc = base_pose Rz(pan) Ry(-tilt) M0 camera_offset,   M0 = [camera_to_rig, 0]

    Rates, not angles, are the interface: a reduced IBVS law's output is a camera angular
    velocity, and at zero tilt and offset [pan rate, tilt rate] = [-wy, wx] (the camera's
    wy turns it toward its +x, right; its wx raises the optical axis). Each tick the
    outputs are the angles now (w is not feedthrough); then each rate is clipped to
    +-max_rate_deg_s and held over the period, and the angle moves by rate Ts and is
    clipped to its limits: exact at the ticks for a command held over the period, a head
    at a limit stays there until commanded back.
    Ports: w in (2, rad/s); angles (2, [pan, tilt], rad), wMc (4 x 4) out. Sample time:
    inherited (the block needs a period). Feedthrough: none.

        head: {type: PanTiltHead, params: {pan_limits_deg: [-90, 90],
               tilt_limits_deg: [-30, 30], max_rate_deg_s: [120, 120]}}
    """

    inputs = (In("w", "vector", feedthrough=False,
                 doc="[pan rate, tilt rate] commands, rad/s"),)
    outputs = (Out("angles", "vector", initial=np.zeros(2), units="rad",
                   doc="[pan, tilt] now, rad"),
               Out("wMc", "array", initial=np.eye(4),
                   doc="4 x 4 pose of the camera in the world (p_w = wMc p_c), m"))
    states = ("pan", "tilt")
    pan_limits_deg = Param("pair", [-170.0, 170.0], min=-180.0, max=180.0, units="deg",
                           doc="[lowest, highest] pan angle")
    tilt_limits_deg = Param("pair", [-45.0, 45.0], min=-90.0, max=90.0, units="deg",
                            doc="[lowest, highest] tilt angle")
    max_rate_deg_s = Param("vector", [180.0, 180.0], length=2, min=0.0, strict_min=True,
                           allow_inf=True, units="deg/s", tunable=True,
                           doc="[pan, tilt] speed limits")
    initial_deg = Param("vector", [0.0, 0.0], length=2, min=-180.0, max=180.0, units="deg",
                        doc="[pan, tilt] at start (within the limits)")
    camera_offset = Param("vector", [0.0] * 6, length=6,
                          doc="the camera's pose relative to its nominal mounting, in the "
                              "nominal camera axes: " + _OFFSET_HINT)
    base_pose = Param("vector", [0.0] * 6, length=6,
                      doc="the head's base frame in the world: " + _OFFSET_HINT)

    def check(self):
        for i, (axis, limits) in enumerate((("pan", self.pan_limits_deg),
                                            ("tilt", self.tilt_limits_deg))):
            if not limits[0] <= self.initial_deg[i] <= limits[1]:
                raise self.error(f"the initial {axis} {self.initial_deg[i]:g} deg is "
                                 f"outside {axis}_limits_deg [{limits[0]:g}, "
                                 f"{limits[1]:g}]", param="initial_deg",
                                 hint=f"an initial {axis} within [{limits[0]:g}, "
                                      f"{limits[1]:g}] deg")

    def configure(self):
        if not self.Ts > 0.0:
            raise self.error("the head integrates its rates over the period: it needs a "
                             "discrete sample time",
                             hint="give the block (or the graph) a rate, e.g. rate: 0.04")

    def start(self):
        self.pan, self.tilt = (math.radians(a) for a in self.initial_deg)
        self._mount = np.eye(4)
        self._mount[:3, :3] = RIG_TO_CAMERA.T
        self._mount = self._mount @ pose_matrix(self.camera_offset)
        self._base = pose_matrix(self.base_pose)

    def camera_pose(self, pan, tilt):
        """wMc at these angles (rad)."""
        cp, sp, ct, st = math.cos(pan), math.sin(pan), math.cos(tilt), math.sin(tilt)
        head = np.eye(4)
        # Rz(pan) Ry(-tilt)
        head[:3, :3] = np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]]) @ \
            np.array([[ct, 0.0, -st], [0.0, 1.0, 0.0], [st, 0.0, ct]])
        return self._base @ head @ self._mount

    def output(self, w):
        return np.array([self.pan, self.tilt]), self.camera_pose(self.pan, self.tilt)

    def update(self, w):
        rates = np.asarray(w, dtype=float).reshape(-1) if w is not None else np.zeros(0)
        if rates.shape != (2,) or not np.isfinite(rates).all():
            raise self.error(f"input 'w' is {w!r} at t = {self.time:g} s",
                             hint="2 finite numbers [pan rate, tilt rate] (rad/s)")
        moved = []
        for angle, rate, top, limits in zip((self.pan, self.tilt), rates,
                                            self.max_rate_deg_s,
                                            (self.pan_limits_deg, self.tilt_limits_deg)):
            top = math.radians(top)
            step = min(max(float(rate), -top), top) * self.Ts
            moved.append(min(max(angle + step, math.radians(limits[0])),
                             math.radians(limits[1])))
        self.pan, self.tilt = moved
