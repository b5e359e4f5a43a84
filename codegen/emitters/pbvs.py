from ..emitter import Emitter
from .pose_c import COMPOSE, INVERT, THETA_U, block, load, require_widths


class PBVSEmitter(Emitter):
    """PBVS.output in C: c*Mc = cdMo cMo^-1 and its theta u through the pose helpers, then
    the chosen translation's law, every sum in the block's order; the gain is tunable."""

    def parameters(self):
        return [self.param("gain")]

    def out_widths(self, in_widths):
        require_widths(self, in_widths, [("cMo", 16), ("cdMo", 16)])
        return [6, 6]

    def support(self):
        return [COMPOSE, INVERT, THETA_U]

    def output(self, ins, outs):
        v, e = outs
        body = [load("current", ins[0], 16), load("desired", ins[1], 16),
                "double inverse[16], cdMc[16], tu[3];",
                "sl_pose_invert(current, inverse);",
                "sl_pose_compose(desired, inverse, cdMc);",
                "sl_pose_theta_u(cdMc, tu);",
                f"const double gain = {self.param_ref('gain')};"]
        if self.block.translation == "camera_in_desired":
            body += ["const double t[3] = {cdMc[3], cdMc[7], cdMc[11]};"]
            body += [f"{e[i]} = t[{i}];" for i in range(3)]
            body += [f"{v[i]} = -gain * ((cdMc[{i}] * t[0] + cdMc[{4 + i}] * t[1])"
                     f" + cdMc[{8 + i}] * t[2]);" for i in range(3)]
        else:
            body += ["const double t[3] = {current[3], current[7], current[11]};",
                     "const double t_star[3] = {desired[3], desired[7], desired[11]};",
                     "const double cross[3] = {t[1] * tu[2] - t[2] * tu[1],",
                     "                         t[2] * tu[0] - t[0] * tu[2],",
                     "                         t[0] * tu[1] - t[1] * tu[0]};"]
            body += [f"{e[i]} = t[{i}] - t_star[{i}];" for i in range(3)]
            body += [f"{v[i]} = -gain * ((t_star[{i}] - t[{i}]) + cross[{i}]);"
                     for i in range(3)]
        body += [f"{e[3 + i]} = tu[{i}];" for i in range(3)]
        body += [f"{v[3 + i]} = -gain * tu[{i}];" for i in range(3)]
        return block(body)
