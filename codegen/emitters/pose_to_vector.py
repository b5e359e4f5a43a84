from ..emitter import Emitter
from .pose_c import RPY, THETA_U, block, load, require_widths


class PoseToVectorEmitter(Emitter):
    """The translation, then sl_pose_theta_u or sl_pose_rpy (_rigid.theta_u and rpy in C,
    the near-pi branch included), the choice compiled in."""

    def out_widths(self, in_widths):
        require_widths(self, in_widths, [("a", 16)])
        return [6]

    def _helper(self):
        if self.block.rotation == "theta_u":
            return THETA_U, "sl_pose_theta_u"
        return RPY, "sl_pose_rpy"

    def support(self):
        return [self._helper()[0]]

    def output(self, ins, outs):
        y = outs[0]
        return block([load("a", ins[0], 16), "double angles[3];",
                      f"{self._helper()[1]}(a, angles);",
                      f"{y[0]} = a[3];", f"{y[1]} = a[7];", f"{y[2]} = a[11];",
                      f"{y[3]} = angles[0];", f"{y[4]} = angles[1];", f"{y[5]} = angles[2];"])
