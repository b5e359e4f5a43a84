import numpy as np

from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from . import _rigid

ROTATIONS = ("theta_u", "rpy")


class PoseFromVector(Block):
    """Pose from a 6-vector: [tx, ty, tz, tux, tuy, tuz] (theta-u) or [tx, ty, tz, r, p, y].

    theta_u (ViSP's vpHomogeneousMatrix(tx, ty, tz, tux, tuy, tuz)): Rodrigues' formula
    R = cos(t) I + (1 - cos t)/t^2 w w^T + sin(t)/t [w]x with w = theta u and t = |w|,
    (1 - cos t)/t^2 taken as 2 sin^2(t/2)/t^2; below t = 1e-8 rad the two ratios are their
    limits 1 and 1/2, exact to the double there (ViSP's vpMath::sinc bound). Any w is
    accepted; |w| > pi gives the same rotation as a shorter vector the other way round.
    rpy (ViSP's vpRxyzVector): R = Rx(r) Ry(p) Rz(y). Translation in metres, angles in
    radians. Sample time: inherited. Feedthrough: p.

        cdMo: {type: PoseFromVector, params: {rotation: theta_u}}
    """

    inputs = (In("p", "vector", doc="[tx, ty, tz] m, then theta-u or [r, p, y] rad"),)
    outputs = (Out("y", "array", initial=np.eye(4), doc="the pose, 4 x 4"),)
    rotation = Param("choice", "theta_u", choices=ROTATIONS,
                     doc="what the last three numbers are: theta_u (the axis times the "
                         "angle) or rpy (R = Rx(r) Ry(p) Rz(y))")

    def output(self, p):
        vector = _rigid.vector_input(self, p, "p")
        build = _rigid.from_theta_u if self.rotation == "theta_u" else _rigid.from_rpy
        return _rigid.as_array(build(vector))
