import math

import numpy as np
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

ROTATIONS = ("theta_u", "rxyz")
_POSE_HINT = ("[tx, ty, tz, tux, tuy, tuz] (m, rad: theta-u, ViSP's vpHomogeneousMatrix) "
              "or, with rotation: rxyz, [tx, ty, tz, r, p, y] (R = Rx(r) Ry(p) Rz(y))")
# Below this angle the series of (theta - sin theta) / theta^3 replaces the formula, whose
# difference cancels: the series' first omitted term, theta^6 / 362880, is below 1e-17.
_SERIES_ANGLE = 1e-2


def _sinc(theta):
    return 1.0 if theta == 0.0 else math.sin(theta) / theta


def _mcosc(theta):
    """(1 - cos theta) / theta^2, as 2 sin^2(theta / 2) / theta^2: no cancellation near 0."""
    half = _sinc(0.5 * theta)
    return 0.5 * half * half


def _msinc(theta):
    """(theta - sin theta) / theta^3."""
    if theta < _SERIES_ANGLE:
        t2 = theta * theta
        return 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    return (theta - math.sin(theta)) / (theta * theta * theta)


def rotation_from_theta_u(tu):
    """The rotation of angle |tu| about tu (ViSP's vpThetaUVector): Rodrigues' formula
    R = I + sinc [tu]x + mcosc [tu]x^2."""
    ux, uy, uz = (float(c) for c in tu)
    theta = math.sqrt(ux * ux + uy * uy + uz * uz)
    s, c = _sinc(theta), _mcosc(theta)
    skew = np.array([[0.0, -uz, uy], [uz, 0.0, -ux], [-uy, ux, 0.0]])
    return np.eye(3) + s * skew + c * (skew @ skew)


def rotation_from_rxyz(rxyz):
    """R = Rx(r) Ry(p) Rz(y) (ViSP's vpRxyzVector)."""
    r, p, y = (float(a) for a in rxyz)
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rx @ ry @ rz


def pose_matrix(pose, rotation="theta_u"):
    """The 4 x 4 homogeneous transform of a pose vector [t, theta-u] or [t, rxyz]."""
    pose = [float(c) for c in pose]
    T = np.eye(4)
    T[:3, :3] = (rotation_from_theta_u if rotation == "theta_u" else
                 rotation_from_rxyz)(pose[3:6])
    T[:3, 3] = pose[:3]
    return T


def inverse_pose(T):
    """aTb -> bTa: [R^T, -R^T t]."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -(T[:3, :3].T @ T[:3, 3])
    return out


def twist_exponential(v, dt):
    """The displacement of a frame moving at the constant twist v = [vx, vy, vz, wx, wy,
    wz] (its own axes, m/s, rad/s) for dt seconds: exp(dt [v]^) on SE(3), ViSP's
    vpExponentialMap::direct(v, dt). With u = w dt, theta = |u| and t = [vx, vy, vz] dt:

        R = I + sinc(theta) [u]x + mcosc(theta) [u]x^2
        p = (sinc(theta) I + mcosc(theta) [u]x + msinc(theta) u u^T) t

    sinc = sin(theta) / theta, mcosc = (1 - cos theta) / theta^2, msinc = (theta -
    sin theta) / theta^3; at theta -> 0 they tend to 1, 1/2, 1/6 (a pure translation
    moves by t)."""
    tx, ty, tz, ux, uy, uz = (float(c) * dt for c in v)
    theta = math.sqrt(ux * ux + uy * uy + uz * uz)
    s, c, m = _sinc(theta), _mcosc(theta), _msinc(theta)
    u_dot_t = ux * tx + uy * ty + uz * tz
    T = np.eye(4)
    T[:3, :3] = rotation_from_theta_u((ux, uy, uz))
    T[0, 3] = s * tx + c * (uy * tz - uz * ty) + m * ux * u_dot_t
    T[1, 3] = s * ty + c * (uz * tx - ux * tz) + m * uy * u_dot_t
    T[2, 3] = s * tz + c * (ux * ty - uy * tx) + m * uz * u_dot_t
    return T


def checked_pose_input(block, name, value):
    """An input holding a 4 x 4 homogeneous transform, as a float array; a clear error
    (the block, the input, what is accepted) otherwise."""
    T = np.asarray(value, dtype=float) if value is not None else None
    if T is None or T.shape != (4, 4) or not np.isfinite(T).all() or \
            not np.array_equal(T[3], [0.0, 0.0, 0.0, 1.0]):
        shape = "None" if T is None else f"shape {T.shape}"
        raise block.error(f"input '{name}' is not a homogeneous transform ({shape}) at t = "
                          f"{block.time:g} s",
                          hint="a finite 4 x 4 array [[R, t], [0, 0, 0, 1]] (m)")
    return T


class FreeCamera(Block):
    """A free-flying camera moved by a velocity twist in its own frame: ViSP's
    vpSimulatorCamera, the plant of eye-in-hand visual servoing.

    Frames: the camera's are OpenCV's and ViSP's (x right, y down, z forward, m); a pose
    aTb maps p_b to p_a = aTb p_b. The state is wMc, the camera in the world; the
    world is the object frame unless wMo says where the object is. At start wMc = wMo
    cMo0^-1, cMo0 from initial_cMo. Each tick the outputs are the pose now, then the
    twist v (applied in the camera frame, held constant over the period, as
    vpSimulatorCamera::setVelocity(CAMERA_FRAME, v)) moves the camera by the exponential
    map on SE(3): wMc <- wMc exp(v Ts) (twist_exponential; ViSP's
    vpExponentialMap::direct). The motion is exact for a twist held over the period, with
    no integration error whatever Ts. cMo = wMc^-1 wMo.

    Speed limits, as a robot has them: before it is applied, a twist whose translation
    exceeds max_translation_m_s or whose rotation exceeds max_rotation_deg_s (in any
    component) is scaled down whole, by the one factor that brings the component most
    over its limit to it, so its direction is kept (vpRobot::saturateVelocities, which
    vpSimulatorCamera::setVelocity applies; its init sets 1 m/s and 90 deg/s, the
    defaults here). At a high gain the start of a servo is then speed-limited, not an
    overshoot of the linear step (docs/visual-servoing.md, the lambda study); .inf
    removes a limit.

    The default initial pose puts the object 1 m ahead on the optical axis, facing the
    camera; a graph sets the review's start, [0.15, -0.1, 1, 10 deg, -10 deg, 50 deg] as
    theta-u (in radians: [0.15, -0.1, 1.0, 0.174533, -0.174533, 0.872665]).
    Ports: v in (not feedthrough); cMo, wMc out (4 x 4). Sample time: inherited (the
    block needs a period). Feedthrough: none.

        camera: {type: FreeCamera, params: {initial_cMo: [0.15, -0.1, 1.0, 0.174533,
                 -0.174533, 0.872665]}}
    """

    inputs = (In("v", "vector", feedthrough=False,
                 doc="camera twist [vx, vy, vz, wx, wy, wz] in the camera frame, m/s, rad/s"),)
    outputs = (Out("cMo", "array", initial=np.eye(4),
                   doc="4 x 4 pose of the object in the camera (p_c = cMo p_o), m"),
               Out("wMc", "array", initial=np.eye(4),
                   doc="4 x 4 pose of the camera in the world (p_w = wMc p_c), m"))
    states = ("wMc",)
    initial_cMo = Param("vector", [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], length=6,
                        doc="the object's pose in the camera at start: " + _POSE_HINT)
    wMo = Param("vector", [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], length=6,
                doc="the object's pose in the world (zeros: the world is the object "
                    "frame): " + _POSE_HINT)
    max_translation_m_s = Param("float", 1.0, min=0.0, strict_min=True, allow_inf=True,
                                units="m/s", tunable=True,
                                doc="the largest |vx|, |vy|, |vz| (.inf: no limit)")
    max_rotation_deg_s = Param("float", 90.0, min=0.0, strict_min=True, allow_inf=True,
                               units="deg/s", tunable=True,
                               doc="the largest |wx|, |wy|, |wz| (.inf: no limit)")
    rotation = Param("choice", "theta_u", choices=ROTATIONS,
                     doc="how initial_cMo and wMo give the rotation: theta_u (ViSP's "
                         "vpThetaUVector) or rxyz (vpRxyzVector, R = Rx Ry Rz)")

    def configure(self):
        if not self.Ts > 0.0:
            raise self.error("the camera integrates its twist over the period: it needs "
                             "a discrete sample time",
                             hint="give the block (or the graph) a rate, e.g. rate: 0.04")

    def start(self):
        self._wMo = pose_matrix(self.wMo, self.rotation)
        self.wMc = self._wMo @ inverse_pose(pose_matrix(self.initial_cMo, self.rotation))

    def output(self, v):
        return inverse_pose(self.wMc) @ self._wMo, self.wMc.copy()

    def update(self, v):
        twist = np.asarray(v, dtype=float).reshape(-1) if v is not None else np.zeros(0)
        if twist.shape != (6,) or not np.isfinite(twist).all():
            raise self.error(f"input 'v' is {v!r} at t = {self.time:g} s",
                             hint="6 finite numbers [vx, vy, vz, wx, wy, wz] (m/s, rad/s)")
        self.wMc = self.wMc @ twist_exponential(self.saturated(twist), self.Ts)

    def saturated(self, twist):
        """The twist scaled whole so that no component exceeds its limit."""
        limits = (self.max_translation_m_s,) * 3 + (math.radians(self.max_rotation_deg_s),) * 3
        over = max(abs(c) / limit for c, limit in zip(twist.tolist(), limits))
        return twist / over if over > 1.0 else twist
