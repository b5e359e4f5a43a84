import numpy as np

from servolink.runtime.api.block import Block, In, Out

from . import _rigid


class PoseInvert(Block):
    """Inverse of a rigid transform: y = [[R^T, -R^T t], [0, 0, 0, 1]], so bTa from aTb.

    The rotation is transposed exactly, not inverted numerically; an input that is not
    rigid (R^T R = I within 1e-6, det R = +1, bottom row [0, 0, 0, 1]) is an error, as a
    general inverse is not what it would get. Sample time: inherited. Feedthrough: a.

        oMc: {type: PoseInvert}   # a: cMo
    """

    inputs = (In("a", "array", doc="aTb, 4 x 4"),)
    outputs = (Out("y", "array", initial=np.eye(4), doc="bTa, 4 x 4"),)

    def output(self, a):
        return _rigid.as_array(_rigid.invert(_rigid.pose_input(self, a, "a")))
