"""The rigid-transform maths every pose and PBVS block shares, as explicit scalar formulas
on row-major lists (a pose is 16 floats, T[4 * i + j] = T[i][j]): math.sin/cos/sqrt/atan2
and plain products summed left to right, the very operations, in the very order, of the C
helpers in codegen/emitters/pose_c.py, so the C gives the same doubles.

Not a block module: the registry finds no concrete block here.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from servolink.runtime.api.block import Block

# Below this angle sin(t)/t and (1 - cos t)/t^2 are their limits 1 and 1/2 to the double
# (the next Taylor terms, t^2/6 and t^2/24, are below 2^-53): ViSP's vpMath::sinc bound.
SMALL_ANGLE = 1e-8
# 1 + cos(theta) at or below this (theta within about 0.014 rad of pi, ViSP's
# vpThetaUVector::minimum): the skew part, 2 sin(theta) u, is too small to give the axis
# to 1e-13, which is then read from the diagonal instead.
NEAR_PI = 1e-4
# how far from a rotation an input pose may be (R^T R - I, any element; the bottom row)
RIGID_TOLERANCE = 1e-6

IDENTITY = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def as_array(pose: list[float]) -> np.ndarray:
    return np.array(pose, dtype=float).reshape(4, 4)


def pose_input(block: Block, value: Any, port: str) -> list[float]:
    """An input pose as 16 floats: a 4 x 4 array, or its 16 elements row by row (a Mux,
    an FMU's outputs), refused unless it is a rigid transform (orthonormal R with det +1,
    bottom row [0, 0, 0, 1]): the blocks invert by transposing."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (4, 4) and not (arr.ndim == 1 and arr.size == 16):
        raise block.error(f"input {port} has shape {arr.shape}, not a 4 x 4 pose",
                          hint=f"accepted for {port}: a 4 x 4 homogeneous transform, or "
                               "its 16 elements in row-major order")
    T = arr.reshape(4, 4)
    R = T[:3, :3]
    finite = bool(np.all(np.isfinite(T)))
    drift = float(np.max(np.abs(R.T @ R - np.eye(3)))) if finite else math.inf
    det = float(np.linalg.det(R)) if finite else math.nan
    bottom = float(np.max(np.abs(T[3] - (0.0, 0.0, 0.0, 1.0))))
    if not (drift <= RIGID_TOLERANCE and bottom <= RIGID_TOLERANCE and det > 0.0):
        raise block.error(f"input {port} is not a rigid transform (max |R^T R - I| = "
                          f"{drift:.3g}, det R = {det:.3g}, bottom row {T[3].tolist()})",
                          hint=f"accepted for {port}: [[R, t], [0, 0, 0, 1]] with R a "
                               f"rotation (R^T R = I within {RIGID_TOLERANCE:g}, det R = +1)")
    return T.ravel().tolist()


def vector_input(block: Block, value: Any, port: str) -> list[float]:
    arr = np.asarray(value, dtype=float)
    if arr.size != 6 or (arr.ndim > 1 and max(arr.shape) != 6):
        raise block.error(f"input {port} has shape {arr.shape}, not a 6-vector",
                          hint=f"accepted for {port}: [tx, ty, tz, r1, r2, r3] (6 numbers)")
    return arr.ravel().tolist()


def compose(a: list[float], b: list[float]) -> list[float]:
    """a b for rigid a, b: R = Ra Rb, t = Ra tb + ta, the bottom row exactly [0, 0, 0, 1]."""
    y = list(IDENTITY)
    for i in range(3):
        a0, a1, a2 = a[4 * i], a[4 * i + 1], a[4 * i + 2]
        for j in range(4):
            y[4 * i + j] = (a0 * b[j] + a1 * b[4 + j]) + a2 * b[8 + j]
        y[4 * i + 3] = y[4 * i + 3] + a[4 * i + 3]
    return y


def invert(a: list[float]) -> list[float]:
    """The rigid inverse [[R^T, -R^T t], [0, 1]] (exact transpose, no general inverse)."""
    y = list(IDENTITY)
    for i in range(3):
        for j in range(3):
            y[4 * i + j] = a[4 * j + i]
        y[4 * i + 3] = -((a[i] * a[3] + a[4 + i] * a[7]) + a[8 + i] * a[11])
    return y


def from_theta_u(p: list[float]) -> list[float]:
    """Rodrigues: R = cos(t) I + (1 - cos t)/t^2 w w^T + sin(t)/t [w]x, w = theta u,
    t = |w|. (1 - cos t)/t^2 is computed as 2 sin^2(t/2)/t^2 (no cancellation near 0);
    below SMALL_ANGLE the two ratios are their limits 1 and 1/2."""
    wx, wy, wz = p[3], p[4], p[5]
    theta = math.sqrt((wx * wx + wy * wy) + wz * wz)
    if theta < SMALL_ANGLE:
        sinc, mcosc = 1.0, 0.5
    else:
        half = 0.5 * theta
        half_sinc = math.sin(half) / half
        sinc, mcosc = math.sin(theta) / theta, 0.5 * (half_sinc * half_sinc)
    c = math.cos(theta)
    return [c + mcosc * (wx * wx), mcosc * (wx * wy) - sinc * wz, mcosc * (wx * wz) + sinc * wy,
            p[0],
            mcosc * (wx * wy) + sinc * wz, c + mcosc * (wy * wy), mcosc * (wy * wz) - sinc * wx,
            p[1],
            mcosc * (wx * wz) - sinc * wy, mcosc * (wy * wz) + sinc * wx, c + mcosc * (wz * wz),
            p[2],
            0.0, 0.0, 0.0, 1.0]


def from_rpy(p: list[float]) -> list[float]:
    """R = Rx(r) Ry(p) Rz(y) (ViSP's vpRxyzVector), written out."""
    cr, sr = math.cos(p[3]), math.sin(p[3])
    cp, sp = math.cos(p[4]), math.sin(p[4])
    cy, sy = math.cos(p[5]), math.sin(p[5])
    return [cp * cy, -(cp * sy), sp, p[0],
            (sr * sp) * cy + cr * sy, cr * cy - (sr * sp) * sy, -(sr * cp), p[1],
            sr * sy - (cr * sp) * cy, (cr * sp) * sy + sr * cy, cr * cp, p[2],
            0.0, 0.0, 0.0, 1.0]


def theta_u(T: list[float]) -> list[float]:
    """theta u of T's rotation, theta in [0, pi]: theta = atan2(sin, cos) with cos from the
    trace, (tr R - 1)/2, and sin from the skew part, |R - R^T|/2 (accurate near 0 and pi,
    where acos of the trace alone is not); the axis from the skew part, 2 sin(theta) u,
    unless 1 + cos <= NEAR_PI: then from the diagonal, R_kk - cos = (1 - cos) u_k^2 for
    the largest diagonal element k, and R_jk + R_kj = 2 (1 - cos) u_j u_k for the
    others, with the sign that makes u point along the skew part (either sign at pi)."""
    kx, ky, kz = T[9] - T[6], T[2] - T[8], T[4] - T[1]
    s = math.sqrt((kx * kx + ky * ky) + kz * kz) / 2.0
    c = ((T[0] + T[5]) + T[10] - 1.0) / 2.0
    theta = math.atan2(s, c)
    if 1.0 + c > NEAR_PI:
        factor = 0.5 if theta < SMALL_ANGLE else theta / (2.0 * s)
        return [kx * factor, ky * factor, kz * factor]
    diagonal = (T[0], T[5], T[10])
    k = 0 if diagonal[0] >= diagonal[1] and diagonal[0] >= diagonal[2] else (
        1 if diagonal[1] >= diagonal[2] else 2)
    one_minus_c = 1.0 - c
    u = [0.0, 0.0, 0.0]
    u[k] = math.sqrt((diagonal[k] - c) / one_minus_c)
    scale = (2.0 * one_minus_c) * u[k]
    for j in range(3):
        if j != k:
            u[j] = (T[4 * j + k] + T[4 * k + j]) / scale
    if (u[0] * kx + u[1] * ky) + u[2] * kz < 0.0:
        u = [-u[0], -u[1], -u[2]]
    return [theta * u[0], theta * u[1], theta * u[2]]


def rpy(T: list[float]) -> list[float]:
    """[r, p, y] with R = Rx(r) Ry(p) Rz(y), p in [-pi/2, pi/2], r and y in [-pi, pi]:
    r = atan2(-R12, R22), then the rest from Rx(r)^T R = Ry(p) Rz(y), whose row 2 ends in
    cos p and row 1 is [sin y, cos y, 0]. Reading y after r keeps R exact at and near
    gimbal lock (cos p = 0: r = atan2(0, 0) = 0 and y takes the whole turn about x = z)."""
    r = math.atan2(-T[6], T[10])
    cr, sr = math.cos(r), math.sin(r)
    p = math.atan2(T[2], cr * T[10] - sr * T[6])
    y = math.atan2(cr * T[4] + sr * T[8], cr * T[5] + sr * T[9])
    return [r, p, y]
