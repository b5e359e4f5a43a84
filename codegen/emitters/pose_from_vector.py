from ..emitter import Emitter
from .pose_c import FROM_RPY, FROM_THETA_U, block, identity_initial, load, require_widths, store


class PoseFromVectorEmitter(Emitter):
    """Rodrigues (theta_u) or Rx Ry Rz (rpy), the choice compiled in: sl_pose_from_theta_u
    and sl_pose_from_rpy are _rigid.from_theta_u and from_rpy in C."""

    def out_widths(self, in_widths):
        require_widths(self, in_widths, [("p", 6)])
        return [16]

    def _helper(self):
        if self.block.rotation == "theta_u":
            return FROM_THETA_U, "sl_pose_from_theta_u"
        return FROM_RPY, "sl_pose_from_rpy"

    def support(self):
        return [self._helper()[0]]

    def initial_outputs(self, outs):
        return identity_initial(outs[0])

    def output(self, ins, outs):
        return block([load("p", ins[0], 6), "double y[16];", f"{self._helper()[1]}(p, y);"]
                     + store(outs[0], "y", 16))
