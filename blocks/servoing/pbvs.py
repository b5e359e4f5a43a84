import numpy as np

from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

from ..pose import _rigid

TRANSLATIONS = ("camera_in_desired", "object_in_camera")


class PBVS(Block):
    """Position-based visual servoing: the camera twist v that takes the pose cMo to cdMo.

    Both laws use the rotation c*Rc of c*Mc = cdMo cMo^-1 (the current camera in the
    desired one), through its theta-u vector (ViSP's vpFeatureThetaU built from cdRc),
    and give w = -gain theta u; `translation` chooses the rest (Chaumette and
    Hutchinson's two PBVS choices, the review's section B):
    - camera_in_desired: e = (c*t_c, theta u), the camera's position in the desired frame
      (ViSP's vpFeatureTranslation built from cdMc, whose interaction matrix is
      [c*Rc 0]): v = -gain c*Rc^T c*t_c. The camera's centre moves on a straight line to
      the desired one.
    - object_in_camera: e = (c t_o - c*t_o, theta u), the object's origin in the camera
      against where it should be: v = -gain ((c*t_o - c t_o) + [c t_o]x theta u), the
      review's formula (the inverse interaction matrix [[-I, [c t_o]x L^-1], [0, L^-1]]
      applied to e, with L^-1 theta u = theta u). The object's origin moves on a straight
      line in the camera frame, so in the image.
    Either way e decays as exp(-gain t) in continuous time. v = [vx, vy, vz, wx, wy, wz]
    in the camera frame (m/s, rad/s), ViSP's vpServo convention; the poses are rigid 4 x 4
    transforms (docs/vision-conventions.md, Poses). Sample time: inherited. Feedthrough:
    cMo, cdMo.

        pbvs: {type: PBVS, params: {gain: 0.5, translation: camera_in_desired}}
    """

    inputs = (In("cMo", "array", doc="the object's pose in the camera, 4 x 4"),
              In("cdMo", "array", doc="the object's pose in the desired camera, 4 x 4"))
    outputs = (Out("v", "vector", initial=np.zeros(6),
                   doc="camera twist [vx, vy, vz, wx, wy, wz], m/s and rad/s"),
               Out("e", "vector", initial=np.zeros(6),
                   doc="the error: translation (m), then theta u of c*Rc (rad)"))
    gain = Param("float", 0.5, min=0.0, strict_min=True, units="1/s", tunable=True,
                 doc="lambda: the error's exponential decay rate")
    translation = Param("choice", "camera_in_desired", choices=TRANSLATIONS,
                  doc="the translation servoed: camera_in_desired (c*t_c, a straight "
                      "camera path) or object_in_camera (c t_o - c*t_o, a straight "
                      "image path of the object's origin)")

    def output(self, cMo, cdMo):
        current = _rigid.pose_input(self, cMo, "cMo")
        desired = _rigid.pose_input(self, cdMo, "cdMo")
        cdMc = _rigid.compose(desired, _rigid.invert(current))
        tu = _rigid.theta_u(cdMc)
        gain = self.gain
        if self.translation == "camera_in_desired":
            t = (cdMc[3], cdMc[7], cdMc[11])
            e = list(t) + tu
            v = [-gain * ((cdMc[i] * t[0] + cdMc[4 + i] * t[1]) + cdMc[8 + i] * t[2])
                 for i in range(3)]
        else:
            t = (current[3], current[7], current[11])
            t_star = (desired[3], desired[7], desired[11])
            e = [t[0] - t_star[0], t[1] - t_star[1], t[2] - t_star[2]] + tu
            cross = (t[1] * tu[2] - t[2] * tu[1], t[2] * tu[0] - t[0] * tu[2],
                     t[0] * tu[1] - t[1] * tu[0])
            v = [-gain * ((t_star[i] - t[i]) + cross[i]) for i in range(3)]
        v += [-gain * tu[i] for i in range(3)]
        return np.array(v, dtype=float), np.array(e, dtype=float)
