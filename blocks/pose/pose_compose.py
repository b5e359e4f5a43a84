import numpy as np

from servolink.runtime.api.block import Block, In, Out

from . import _rigid


class PoseCompose(Block):
    """Product of two poses: y = a b, so aTc = aTb bTc (ViSP's aMb * bMc).

    Both inputs are rigid transforms (4 x 4 arrays, or their 16 elements row by row);
    R = Ra Rb and t = Ra tb + ta are summed left to right and the bottom row is exactly
    [0, 0, 0, 1], as the C code does. A non-rigid input is an error (docs/vision-
    conventions.md, Poses). Sample time: inherited. Feedthrough: a, b.

        cMo: {type: PoseCompose}   # a: cMw, b: wMo
    """

    inputs = (In("a", "array", doc="aTb, 4 x 4"), In("b", "array", doc="bTc, 4 x 4"))
    outputs = (Out("y", "array", initial=np.eye(4), doc="aTc = aTb bTc, 4 x 4"),)

    def output(self, a, b):
        return _rigid.as_array(_rigid.compose(_rigid.pose_input(self, a, "a"),
                                              _rigid.pose_input(self, b, "b")))
