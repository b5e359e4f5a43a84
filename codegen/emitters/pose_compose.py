from ..emitter import Emitter
from .pose_c import COMPOSE, block, identity_initial, load, require_widths, store


class PoseComposeEmitter(Emitter):
    """y = a b through sl_pose_compose, _rigid.compose's loops in C (the rigidity check of
    the Python block has no C counterpart: the C composes whatever it is given)."""

    def out_widths(self, in_widths):
        require_widths(self, in_widths, [("a", 16), ("b", 16)])
        return [16]

    def support(self):
        return [COMPOSE]

    def initial_outputs(self, outs):
        return identity_initial(outs[0])

    def output(self, ins, outs):
        return block([load("a", ins[0], 16), load("b", ins[1], 16), "double y[16];",
                      "sl_pose_compose(a, b, y);"] + store(outs[0], "y", 16))
