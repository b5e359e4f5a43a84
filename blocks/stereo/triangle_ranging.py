import math

from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class TriangleRanging(Block):
    """Distance from two camera angles, as the median AE of triangle ABC (the stepper
    ranging paper, docs/stepper-ranging.md): object A, left camera B, right camera C,
    E the middle of BC; D1 and D2 the triangle's inner angles at B and C, between the
    baseline and each camera's line of sight (90 deg: looking straight ahead).

        BF = BC sin D2          (F: the foot of the perpendicular from B to CA)
        D3 = 180 - (D1 + D2)    (the angle at A)
        AB = BF / sin D3
        AG = AB sin D1,  GB = AB cos D1   (G: the foot of the perpendicular from A to BC)
        BE = BC / 2,  GE = BE - GB
        AE = sqrt(AG^2 + GE^2)

    valid is false, and distance NaN, when an angle is not finite, the lines of sight do
    not meet in front of the baseline (D1, D2 <= 0 or D3 < min_angle_deg: nearly parallel
    lines, where a step of angle moves AE without bound), or AE is below min_distance_m
    (the paper's 20 cm).
    Sample time: inherited. Feedthrough: d1_deg, d2_deg.

        range: {type: TriangleRanging, params: {baseline_m: 0.2, min_distance_m: 0.2}}
    """

    inputs = (In("d1_deg", "scalar", doc="inner angle at the left camera B, deg"),
              In("d2_deg", "scalar", doc="inner angle at the right camera C, deg"))
    outputs = (Out("distance", "scalar", doc="AE, m (NaN when not valid)"),
               Out("valid", "scalar", dtype="bool", doc="the triangle closes in range"))
    baseline_m = Param("float", 0.2, min=0.0, strict_min=True, max=10.0, units="m",
                       tunable=True, doc="BC, the distance between the cameras")
    min_distance_m = Param("float", 0.2, min=0.0, units="m", tunable=True,
                           doc="shorter distances are not valid")
    min_angle_deg = Param("float", 0.05, min=0.0, max=90.0, units="deg", tunable=True,
                          doc="smallest angle D3 at the object that counts as a crossing")

    def output(self, d1_deg, d2_deg):
        d3_deg = 180.0 - (d1_deg + d2_deg)
        if not (d1_deg > 0 and d2_deg > 0 and d3_deg >= self.min_angle_deg
                and math.isfinite(d3_deg)):
            return math.nan, False
        d1, d2, d3 = (math.radians(a) for a in (d1_deg, d2_deg, d3_deg))
        bf = self.baseline_m * math.sin(d2)
        ab = bf / math.sin(d3)
        ag, gb = ab * math.sin(d1), ab * math.cos(d1)
        ge = self.baseline_m / 2 - gb
        ae = math.sqrt(ag * ag + ge * ge)
        return (ae, True) if ae >= self.min_distance_m else (math.nan, False)
