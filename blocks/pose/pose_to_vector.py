import numpy as np

from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from . import _rigid
from .pose_from_vector import ROTATIONS


class PoseToVector(Block):
    """6-vector of a pose: [tx, ty, tz, tux, tuy, tuz] (theta-u) or [tx, ty, tz, r, p, y].

    theta_u (ViSP's vpThetaUVector, theta in [0, pi]): theta = atan2(|R - R^T| / 2,
    (tr R - 1) / 2), the cosine from the trace and the sine from the skew part, so it
    stays accurate near 0 and pi; the axis from the skew part, which is 2 sin(theta) u,
    except within about 0.014 rad of pi (1 + cos theta <= 1e-4, ViSP's bound), where it
    is too small: there u comes from the diagonal (R_kk - cos = (1 - cos) u_k^2 for the
    largest, R_jk + R_kj = 2 (1 - cos) u_j u_k for the others) with the sign of the skew
    part; at exactly pi either sign is the same rotation. rpy: r = atan2(-R12, R22), then
    p and y from Rx(r)^T R = Ry(p) Rz(y), p in [-pi/2, pi/2]; at gimbal lock (p = +-pi/2)
    r is 0 and y holds the whole turn. A non-rigid input is an error.
    Sample time: inherited. Feedthrough: a.

        cMo_vector: {type: PoseToVector, params: {rotation: theta_u}}
    """

    inputs = (In("a", "array", doc="the pose, 4 x 4"),)
    outputs = (Out("y", "vector", initial=np.zeros(6),
                   doc="[tx, ty, tz] m, then theta-u or [r, p, y] rad"),)
    rotation = Param("choice", "theta_u", choices=ROTATIONS,
                     doc="what the last three numbers are: theta_u (the axis times the "
                         "angle) or rpy (R = Rx(r) Ry(p) Rz(y))")

    def output(self, a):
        T = _rigid.pose_input(self, a, "a")
        angles = _rigid.theta_u(T) if self.rotation == "theta_u" else _rigid.rpy(T)
        return np.array([T[3], T[7], T[11]] + angles, dtype=float)
