"""The C of blocks/pose/_rigid.py: one static helper per function there, operation for
operation and in the same order (row-major poses, T[4 * i + j]), and what the pose
emitters share. A helper module, not a block's emitter: no block module is named so."""
from __future__ import annotations

from typing import Any

from ..emitter import c_double

# the bounds of blocks/pose/_rigid.py (the same doubles)
SMALL_ANGLE = 1e-8
NEAR_PI = 1e-4

COMPOSE = """\
static void sl_pose_compose(const double *a, const double *b, double *y)
{
    for (int i = 0; i < 3; i++) {
        const double a0 = a[4 * i], a1 = a[4 * i + 1], a2 = a[4 * i + 2];
        for (int j = 0; j < 4; j++) {
            y[4 * i + j] = (a0 * b[j] + a1 * b[4 + j]) + a2 * b[8 + j];
        }
        y[4 * i + 3] = y[4 * i + 3] + a[4 * i + 3];
    }
    y[12] = 0.0; y[13] = 0.0; y[14] = 0.0; y[15] = 1.0;
}
"""

INVERT = """\
static void sl_pose_invert(const double *a, double *y)
{
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            y[4 * i + j] = a[4 * j + i];
        }
        y[4 * i + 3] = -((a[i] * a[3] + a[4 + i] * a[7]) + a[8 + i] * a[11]);
    }
    y[12] = 0.0; y[13] = 0.0; y[14] = 0.0; y[15] = 1.0;
}
"""

FROM_THETA_U = f"""\
static void sl_pose_from_theta_u(const double *p, double *y)
{{
    const double wx = p[3], wy = p[4], wz = p[5];
    const double theta = sqrt((wx * wx + wy * wy) + wz * wz);
    double sinc, mcosc;
    if (theta < {c_double(SMALL_ANGLE)}) {{
        sinc = 1.0;
        mcosc = 0.5;
    }} else {{
        const double half = 0.5 * theta;
        const double half_sinc = sin(half) / half;
        sinc = sin(theta) / theta;
        mcosc = 0.5 * (half_sinc * half_sinc);
    }}
    const double c = cos(theta);
    y[0] = c + mcosc * (wx * wx);
    y[1] = mcosc * (wx * wy) - sinc * wz;
    y[2] = mcosc * (wx * wz) + sinc * wy;
    y[3] = p[0];
    y[4] = mcosc * (wx * wy) + sinc * wz;
    y[5] = c + mcosc * (wy * wy);
    y[6] = mcosc * (wy * wz) - sinc * wx;
    y[7] = p[1];
    y[8] = mcosc * (wx * wz) - sinc * wy;
    y[9] = mcosc * (wy * wz) + sinc * wx;
    y[10] = c + mcosc * (wz * wz);
    y[11] = p[2];
    y[12] = 0.0; y[13] = 0.0; y[14] = 0.0; y[15] = 1.0;
}}
"""

FROM_RPY = """\
static void sl_pose_from_rpy(const double *p, double *y)
{
    const double cr = cos(p[3]), sr = sin(p[3]);
    const double cp = cos(p[4]), sp = sin(p[4]);
    const double cy = cos(p[5]), sy = sin(p[5]);
    y[0] = cp * cy;
    y[1] = -(cp * sy);
    y[2] = sp;
    y[3] = p[0];
    y[4] = (sr * sp) * cy + cr * sy;
    y[5] = cr * cy - (sr * sp) * sy;
    y[6] = -(sr * cp);
    y[7] = p[1];
    y[8] = sr * sy - (cr * sp) * cy;
    y[9] = (cr * sp) * sy + sr * cy;
    y[10] = cr * cp;
    y[11] = p[2];
    y[12] = 0.0; y[13] = 0.0; y[14] = 0.0; y[15] = 1.0;
}
"""

THETA_U = f"""\
static void sl_pose_theta_u(const double *T, double *tu)
{{
    const double kx = T[9] - T[6], ky = T[2] - T[8], kz = T[4] - T[1];
    const double s = sqrt((kx * kx + ky * ky) + kz * kz) / 2.0;
    const double c = ((T[0] + T[5]) + T[10] - 1.0) / 2.0;
    const double theta = atan2(s, c);
    if (1.0 + c > {c_double(NEAR_PI)}) {{
        const double factor = (theta < {c_double(SMALL_ANGLE)}) ? 0.5 : theta / (2.0 * s);
        tu[0] = kx * factor;
        tu[1] = ky * factor;
        tu[2] = kz * factor;
        return;
    }}
    const double diagonal[3] = {{T[0], T[5], T[10]}};
    const int k = (diagonal[0] >= diagonal[1] && diagonal[0] >= diagonal[2]) ? 0
                  : (diagonal[1] >= diagonal[2]) ? 1 : 2;
    const double one_minus_c = 1.0 - c;
    double u[3] = {{0.0, 0.0, 0.0}};
    u[k] = sqrt((diagonal[k] - c) / one_minus_c);
    const double scale = (2.0 * one_minus_c) * u[k];
    for (int j = 0; j < 3; j++) {{
        if (j != k) {{
            u[j] = (T[4 * j + k] + T[4 * k + j]) / scale;
        }}
    }}
    if ((u[0] * kx + u[1] * ky) + u[2] * kz < 0.0) {{
        u[0] = -u[0];
        u[1] = -u[1];
        u[2] = -u[2];
    }}
    tu[0] = theta * u[0];
    tu[1] = theta * u[1];
    tu[2] = theta * u[2];
}}
"""

RPY = """\
static void sl_pose_rpy(const double *T, double *a)
{
    const double r = atan2(-T[6], T[10]);
    const double cr = cos(r), sr = sin(r);
    a[0] = r;
    a[1] = atan2(T[2], cr * T[10] - sr * T[6]);
    a[2] = atan2(cr * T[4] + sr * T[8], cr * T[5] + sr * T[9]);
}
"""


def require_widths(emitter: Any, in_widths: list[int], ports: list[tuple[str, int]]) -> None:
    """Each input as wide as its port's fixed shape (a pose 16, a vector 6)."""
    for width, (port, expected) in zip(in_widths, ports):
        if width != expected:
            what = "a 4 x 4 pose (16 elements)" if expected == 16 else "a 6-vector"
            raise emitter.unsupported(port, f"an input of width {width}", what)


def load(name: str, signal: Any, width: int) -> str:
    """A local C array holding an input signal's elements (the helpers take pointers)."""
    return f"const double {name}[{width}] = {{{', '.join(signal[j] for j in range(width))}}};"


def store(signal: Any, name: str, width: int) -> list[str]:
    return [f"{signal[j]} = {name}[{j}];" for j in range(width)]


def identity_initial(out: Any) -> list[str]:
    """A pose output reads the identity before its block first runs (Out initial)."""
    return [f"{out[j]} = 1.0;" for j in (0, 5, 10, 15)]


def block(body: list[str]) -> list[str]:
    return ["{"] + [f"    {line}" for line in body] + ["}"]
