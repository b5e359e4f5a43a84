import math
import sys

import numpy as np

from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param

INTERACTIONS = ("current", "desired", "mean")
CONFIGURATIONS = ("eye_in_hand", "eye_to_hand")
ALL_DOFS = [0, 1, 2, 3, 4, 5]


def interaction_rows(x, y, depth):
    """The two rows of a point's interaction matrix (vpFeaturePoint::interaction), written
    term by term as the C emitter writes them."""
    return ([-1.0 / depth, 0.0, x / depth, x * y, -(1.0 + x * x), y],
            [0.0, -1.0 / depth, y / depth, 1.0 + y * y, -(x * y), -x])


class IBVS(Block):
    """Image-based visual servoing of n points: the camera twist v = -lambda L^+ (s - s*).

    s and s_star are the points' current and desired normalized image coordinates (x =
    X/Z, y = Y/Z in the camera frame: x right, y down, z forward; an n x 2 array, or a
    flat vector [x0, y0, x1, y1, ...]), Z and Z_star their depths in metres. The error is
    e = s - s* (2n, in that order), and each point gives two rows of the interaction
    matrix (ViSP's vpFeaturePoint):

        L = [[-1/Z, 0, x/Z, x*y, -(1 + x^2), y], [0, -1/Z, y/Z, 1 + y^2, -x*y, -x]]

    `interaction` picks the points L is computed at, as vpServo::setInteractionMatrixType:
    current (s with Z; without Z connected, s with Z_star, the usual constant-depth
    approximation), desired (s* with Z_star) or mean ((L + L*)/2, ViSP's MEAN). `dofs`
    are the twist components the robot actuates (0..5 = vx, vy, vz, wx, wy, wz; a
    pan-tilt head: [3, 4]); the law uses L_r, those columns of L, and v is zero in the
    others (ViSP's setCameraDoF), so L_r v_r is the least-squares fit of -lambda e.

    The pseudo-inverse is numpy's SVD of L_r (LAPACK), keeping the singular values
    sigma > rcond * sigma_max, as vpMatrix::pseudoInverse with vpServo's threshold 1e-6
    (the default): a rank-deficient L_r (three collinear points, fewer than three points)
    gives the minimum-norm least-squares twist. The C code does the SVD itself (one-sided
    Jacobi) and matches v to 1e-12 relative, not bit for bit (docs/codegen.md); e, L,
    e_norm and the gain are bit-identical.

    The gain: fixed (lambda = lambda_0), or adaptive as vpAdaptiveGain,

        lambda(x) = (lambda_0 - lambda_inf) exp(-slope_0 x / (lambda_0 - lambda_inf))
                    + lambda_inf

    with x the infinity norm of L_r^+ e, the twist before the gain, as
    vpServo::computeControlLaw evaluates it (`lambda(e1)`, e1 = J^+ e, and
    vpAdaptiveGain::operator()(vpColVector) takes its infinityNorm): lambda(0) =
    lambda_0, lambda -> lambda_inf for large x, and its slope at 0 is -slope_0.

    `configuration`: eye_in_hand, the camera moves and the points are still: v is the
    camera's twist, v = -lambda L_r^+ e. eye_to_hand, the camera is still and watches the
    moving target: the points see the target's motion as the camera's opposite (ViSP's
    EYETOHAND servo types negate L), so v = +lambda L_r^+ e is the target's twist
    expressed in the camera frame (about the camera's origin), which the robot's own
    velocity twist matrix and Jacobian then map to its joints.

    A lost point: NaN or inf in s or s* or a depth the law uses, or such a depth <= 0 (a
    point at or behind the camera), makes `valid` false and v zero for that tick; e and L
    are given as computed (NaN where the point is lost). e_norm is the Euclidean norm of
    e, sqrt(e_0^2 + ... + e_{2n-1}^2) summed in order (a NaN when a point is lost).

    Outputs: v (6: vx, vy, vz m/s, wx, wy, wz rad/s, camera frame), e (2n), e_norm, L (2n
    x 6, the matrix the law used before the column selection) and valid.
    Sample time: inherited. Feedthrough: s, s_star, Z, Z_star.

        servo: {type: IBVS, params: {n_points: 4, interaction: current, lambda_0: 1.0}}
    """

    inputs = (In("s", "array", doc="(n, 2) current points [x, y], normalized"),
              In("s_star", "array", doc="(n, 2) desired points [x, y], normalized"),
              In("Z", "vector", optional=True,
                 doc="(n,) current depths, m (interaction current or mean)"),
              In("Z_star", "vector", optional=True,
                 doc="(n,) desired depths, m (interaction desired or mean; current "
                     "without Z)"))
    n_points = Param("int", 4, min=1, max=32, doc="number of points n")
    interaction = Param("choice", "current", choices=INTERACTIONS,
                        doc="where L is computed: current s, desired s*, or their mean")
    gain = Param("choice", "fixed", choices=("fixed", "adaptive"),
                 doc="fixed: lambda = lambda_0; adaptive: vpAdaptiveGain's lambda(x)")
    lambda_0 = Param("float", 1.0, min=0.0, strict_min=True, max=1000.0, units="1/s",
                     tunable=True, doc="the gain (adaptive: the gain at x = 0)")
    lambda_inf = Param("float", 0.1, min=0.0, strict_min=True, max=1000.0, units="1/s",
                       tunable=True, doc="adaptive: the gain for a large x")
    slope_0 = Param("float", 1.0, min=0.0, max=1.0e6, tunable=True,
                    doc="adaptive: minus the gain's slope at x = 0")
    configuration = Param("choice", "eye_in_hand", choices=CONFIGURATIONS,
                          doc="eye_in_hand: v moves the camera; eye_to_hand: v moves "
                              "the target, in the camera frame")
    dofs = Param("vector", ALL_DOFS, integer=True, min=0, max=5,
                 doc="actuated twist components, 0..5 = vx vy vz wx wy wz (pan-tilt: "
                     "[3, 4])")
    rcond = Param("float", 1.0e-6, min=1.0e-12, max=0.1, tunable=True,
                  doc="singular values <= rcond * the largest count as zero (ViSP: 1e-6)")

    def output_ports(self):
        n = self.n_points
        return (Out("v", "vector", initial=np.zeros(6),
                    doc="camera twist [vx, vy, vz, wx, wy, wz] (m/s, rad/s)"),
                Out("e", "vector", initial=np.zeros(2 * n), doc="(2n,) error s - s*"),
                Out("e_norm", "scalar", doc="Euclidean norm of e"),
                Out("L", "array", initial=np.zeros((2 * n, 6)),
                    doc="(2n, 6) interaction matrix used"),
                Out("valid", dtype="bool", initial=False,
                    doc="false while a point is lost (then v is zero)"))

    def check(self):
        dofs = [int(d) for d in self.dofs]
        if not dofs or len(set(dofs)) != len(dofs):
            raise self.error(f"dofs {dofs} must name each twist component once",
                             param="dofs",
                             hint="give distinct indices 0..5 (vx vy vz wx wy wz), e.g. "
                                  "[3, 4] for a pan-tilt head")
        if self.gain == "adaptive" and self.lambda_inf > self.lambda_0:
            raise self.error(
                f"lambda_inf {self.lambda_inf:g} is above lambda_0 {self.lambda_0:g}: "
                "the adaptive gain would fall without bound as the error grows",
                param="lambda_inf", hint="give lambda_inf <= lambda_0")

    def configure(self):
        current = "Z" if "Z" in self.connected else "Z_star"
        if self.interaction in ("desired", "mean") or current == "Z_star":
            if "Z_star" not in self.connected:
                need = ("the desired depths" if self.interaction != "current" else
                        "depths (Z, or Z_star as the constant-depth approximation)")
                raise self.error(f"interaction {self.interaction} needs {need}, but no "
                                 "depth input is connected", param="interaction",
                                 hint="connect Z_star" if self.interaction != "current"
                                 else "connect Z (or Z_star)")

    def start(self):
        self.params_changed({"lambda_0", "lambda_inf", "slope_0"})

    def params_changed(self, names):
        # vpAdaptiveGain's coefficients, lambda(x) = a exp(-b x) + c; a difference within
        # DBL_EPSILON is a constant gain there (no slope divided by almost zero)
        self._a = self.lambda_0 - self.lambda_inf
        self._b = 0.0 if abs(self._a) <= sys.float_info.epsilon else self.slope_0 / self._a
        self._c = self.lambda_inf

    def adaptive_gain(self, x):
        """vpAdaptiveGain's lambda(x), operation for operation (the C code's too)."""
        return self._a * math.exp(-self._b * x) + self._c

    def _flat(self, value, per_point, name):
        flat = np.asarray(value, dtype=float).ravel()
        if flat.size != per_point * self.n_points:
            shape = f"({self.n_points}, 2)" if per_point == 2 else f"({self.n_points},)"
            raise self.error(f"input '{name}' has {flat.size} values, n_points = "
                             f"{self.n_points} needs {per_point * self.n_points}",
                             param="n_points", hint=f"give '{name}' as a {shape} array "
                             "(or its row-major flat vector), or set n_points")
        return flat.tolist()

    def output(self, s, s_star, Z=None, Z_star=None):
        n = self.n_points
        cur, des = self._flat(s, 2, "s"), self._flat(s_star, 2, "s_star")
        z_cur = self._flat(Z, 1, "Z") if "Z" in self.connected else None
        z_des = self._flat(Z_star, 1, "Z_star") if "Z_star" in self.connected else None
        if z_cur is None:
            z_cur = z_des
        error = [cur[i] - des[i] for i in range(2 * n)]
        acc = 0.0
        for value in error:
            acc = acc + value * value
        e_norm = math.sqrt(acc)

        used_depths = {"current": [z_cur], "desired": [z_des],
                       "mean": [z_cur, z_des]}[self.interaction]
        valid = all(math.isfinite(c) for c in cur + des) and all(
            0.0 < d < math.inf for depths in used_depths for d in depths)

        rows = []
        for i in range(n):
            if self.interaction == "desired":
                rows += interaction_rows(des[2 * i], des[2 * i + 1], z_des[i])
                continue
            here = interaction_rows(cur[2 * i], cur[2 * i + 1], z_cur[i])
            if self.interaction == "mean":
                there = interaction_rows(des[2 * i], des[2 * i + 1], z_des[i])
                here = [[(a + b) / 2.0 for a, b in zip(ra, rb)]
                        for ra, rb in zip(here, there)]
            rows += here
        L = np.array(rows, dtype=float)

        v = np.zeros(6)
        if valid:
            dofs = [int(d) for d in self.dofs]
            twist = self._pinv_apply([[row[d] for d in dofs] for row in rows], error)
            size = 0.0
            for value in twist:
                size = max(size, abs(value))
            lam = self.lambda_0 if self.gain == "fixed" else self.adaptive_gain(size)
            scale = -lam if self.configuration == "eye_in_hand" else lam
            for j, d in enumerate(dofs):
                v[d] = scale * twist[j]
        return v, np.array(error), e_norm, L, valid

    def _pinv_apply(self, matrix, error):
        """L_r^+ e = sum over kept k of V_k (U_k . e) / sigma_k, in the C code's order."""
        U, sigma, Vt = np.linalg.svd(np.array(matrix), full_matrices=False)
        U, sigma, Vt = U.tolist(), sigma.tolist(), Vt.tolist()
        largest = 0.0
        for value in sigma:
            largest = max(largest, value)
        out = [0.0] * len(Vt[0])
        for k, value in enumerate(sigma):
            if not value > self.rcond * largest:
                continue
            dot = 0.0
            for r, e in enumerate(error):
                dot = dot + U[r][k] * e
            coefficient = dot / value
            for i in range(len(out)):
                out[i] = out[i] + Vt[k][i] * coefficient
        return out
