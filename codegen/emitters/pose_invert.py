from ..emitter import Emitter
from .pose_c import INVERT, block, identity_initial, load, require_widths, store


class PoseInvertEmitter(Emitter):
    """y = [[R^T, -R^T t], [0, 1]] through sl_pose_invert, as _rigid.invert."""

    def out_widths(self, in_widths):
        require_widths(self, in_widths, [("a", 16)])
        return [16]

    def support(self):
        return [INVERT]

    def initial_outputs(self, outs):
        return identity_initial(outs[0])

    def output(self, ins, outs):
        return block([load("a", ins[0], 16), "double y[16];", "sl_pose_invert(a, y);"]
                     + store(outs[0], "y", 16))
