"""IBVS in C: the error, its norm, the interaction matrix, the gain and the twist's scaling
are blocks/servoing/ibvs.py's operations in its order (bit-identical); the pseudo-inverse
is this file's one-sided Jacobi SVD instead of LAPACK's, so v matches to 1e-12 relative
(docs/codegen.md, "Where C and Python are not bit-identical")."""
from __future__ import annotations

import sys

from ..emitter import Emitter, c_double

MAX_ROWS = 64  # 2 * IBVS.n_points' maximum

# One-sided (Hestenes) Jacobi: rotate pairs of columns of A (m x k, row-major) until every
# pair is orthogonal; then A V = W, whose column norms are the singular values and whose
# normalized columns are U's. A column below 1e-15 of A's Frobenius norm is numerical zero
# (rcond >= 1e-12 drops it anyway): rotating noise against noise would never converge.
PINV_APPLY = f"""\
/* blocks/servoing/ibvs.py IBVS._pinv_apply: out = A^+ e through A's SVD, keeping the
 * singular values sigma > rcond * sigma_max (vpMatrix::pseudoInverse's rule) */
#define SL_IBVS_MAX_ROWS {MAX_ROWS}
#define SL_IBVS_SWEEPS 60
static void sl_ibvs_pinv_apply(int m, int k, const double *a, const double *e,
                               double rcond, double *out) {{
    double w[SL_IBVS_MAX_ROWS * 6], v[36], sigma[6];
    double frobenius = 0.0, negligible, largest = 0.0;
    int r, i, j, p, q, sweep;
    for (r = 0; r < m * k; ++r) {{
        w[r] = a[r];
        frobenius = frobenius + a[r] * a[r];
    }}
    negligible = 1e-15 * sqrt(frobenius);
    for (i = 0; i < k; ++i) {{
        for (j = 0; j < k; ++j) {{
            v[i * k + j] = (i == j) ? 1.0 : 0.0;
        }}
    }}
    for (sweep = 0; sweep < SL_IBVS_SWEEPS; ++sweep) {{
        int rotated = 0;
        for (p = 0; p < k - 1; ++p) {{
            for (q = p + 1; q < k; ++q) {{
                double alpha = 0.0, beta = 0.0, gamma = 0.0, zeta, t, c, s;
                for (r = 0; r < m; ++r) {{
                    alpha = alpha + w[r * k + p] * w[r * k + p];
                    beta = beta + w[r * k + q] * w[r * k + q];
                    gamma = gamma + w[r * k + p] * w[r * k + q];
                }}
                if (sqrt(alpha) <= negligible || sqrt(beta) <= negligible) continue;
                if (fabs(gamma) <= 1e-15 * sqrt(alpha) * sqrt(beta)) continue;
                rotated = 1;
                zeta = (beta - alpha) / (2.0 * gamma);
                t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                c = 1.0 / sqrt(1.0 + t * t);
                s = c * t;
                for (r = 0; r < m; ++r) {{
                    double wp = w[r * k + p], wq = w[r * k + q];
                    w[r * k + p] = c * wp - s * wq;
                    w[r * k + q] = s * wp + c * wq;
                }}
                for (r = 0; r < k; ++r) {{
                    double vp = v[r * k + p], vq = v[r * k + q];
                    v[r * k + p] = c * vp - s * vq;
                    v[r * k + q] = s * vp + c * vq;
                }}
            }}
        }}
        if (!rotated) break;
    }}
    for (j = 0; j < k; ++j) {{
        double acc = 0.0;
        for (r = 0; r < m; ++r) {{
            acc = acc + w[r * k + j] * w[r * k + j];
        }}
        sigma[j] = sqrt(acc);
        if (sigma[j] > largest) largest = sigma[j];
    }}
    for (i = 0; i < k; ++i) {{
        out[i] = 0.0;
    }}
    for (j = 0; j < k; ++j) {{
        double dot = 0.0, coefficient;
        if (!(sigma[j] > rcond * largest)) continue;
        for (r = 0; r < m; ++r) {{
            dot = dot + (w[r * k + j] / sigma[j]) * e[r];
        }}
        coefficient = dot / sigma[j];
        for (i = 0; i < k; ++i) {{
            out[i] = out[i] + v[i * k + j] * coefficient;
        }}
    }}
}}
"""


def rows_c(x: str, y: str, depth: str) -> list[list[str]]:
    """ibvs.interaction_rows in C, term for term."""
    return [[f"(-1.0 / {depth})", "0.0", f"({x} / {depth})", f"({x} * {y})",
             f"(-(1.0 + {x} * {x}))", f"{y}"],
            ["0.0", f"(-1.0 / {depth})", f"({y} / {depth})", f"(1.0 + {y} * {y})",
             f"(-({x} * {y}))", f"(-{x})"]]


ROW_MAJOR = ", row-major [x0, y0, x1, ...]"  # how a flat feature vector is read


class IBVSEmitter(Emitter):
    """IBVS.output for its n_points, interaction, gain, configuration and dofs."""

    def parameters(self):
        names = ["lambda_0", "rcond"]
        if self.block.gain == "adaptive":
            names += ["lambda_inf", "slope_0"]
        return [self.param(name) for name in names]

    def checks(self):
        if self.block.gain != "adaptive":
            return []
        P, L = self.param_ref, self.label
        return [(f"!({P('lambda_inf')} > {P('lambda_0')})", "lambda_inf",
                 f"{L('lambda_inf')} <= {L('lambda_0')}")]

    def states(self):
        if self.block.gain != "adaptive":
            return []
        return [self.var("gain_a"), self.var("gain_b"), self.var("gain_c")]

    def derive(self):
        if self.block.gain != "adaptive":
            return []
        P, V = self.param_ref, self.var_ref
        return [f"{V('gain_a')} = {P('lambda_0')} - {P('lambda_inf')};",
                f"{V('gain_b')} = (fabs({V('gain_a')}) <= "
                f"{c_double(sys.float_info.epsilon)}) ? 0.0 : "
                f"{P('slope_0')} / {V('gain_a')};",
                f"{V('gain_c')} = {P('lambda_inf')};"]

    def out_widths(self, in_widths):
        n = self.block.n_points
        for index, (name, per_point) in enumerate((("s", 2), ("s_star", 2), ("Z", 1),
                                                  ("Z_star", 1))):
            connected = name in self.block.connected
            if connected and in_widths[index] != per_point * n:
                raise self.unsupported(f"{name} width", in_widths[index],
                                       f"{name} of {per_point * n} elements (n_points = "
                                       f"{n}{ROW_MAJOR if per_point == 2 else ''})")
        return [6, 2 * n, 1, 12 * n, 1]

    def output(self, ins, outs):
        block, n = self.block, self.block.n_points
        s, s_star, z, z_star = ins
        v, e, e_norm, L, valid = outs
        z_cur = z if "Z" in block.connected else z_star
        lines = [f"{e[i]} = {s[i]} - {s_star[i]};" for i in range(2 * n)]
        acc = "0.0"
        for i in range(2 * n):
            acc = f"({acc} + {e[i]} * {e[i]})"
        lines.append(f"{e_norm} = sqrt({acc});")

        finite = [f"isfinite({sig[i]})" for sig in (s, s_star) for i in range(2 * n)]
        depths = {"current": [z_cur], "desired": [z_star],
                  "mean": [z_cur, z_star]}[block.interaction]
        finite += [f"({d[i]} > 0.0 && {d[i]} < INFINITY)" for d in depths for i in range(n)]
        lines.append(f"{valid} = ({' && '.join(finite)}) ? 1.0 : 0.0;")

        for i in range(n):
            if block.interaction == "desired":
                entries = rows_c(s_star[2 * i], s_star[2 * i + 1], z_star[i])
            else:
                entries = rows_c(s[2 * i], s[2 * i + 1], z_cur[i])
                if block.interaction == "mean":
                    there = rows_c(s_star[2 * i], s_star[2 * i + 1], z_star[i])
                    entries = [[f"(({a} + {b}) / 2.0)" for a, b in zip(ra, rb)]
                               for ra, rb in zip(entries, there)]
            for half in range(2):
                for c in range(6):
                    lines.append(f"{L[(2 * i + half) * 6 + c]} = {entries[half][c]};")

        dofs = [int(d) for d in block.dofs]
        k = len(dofs)
        P, V = self.param_ref, self.var_ref
        if block.gain == "fixed":
            lam = P("lambda_0")
        else:
            lam = f"({V('gain_a')} * exp(-{V('gain_b')} * size) + {V('gain_c')})"
        sign = "-" if block.configuration == "eye_in_hand" else ""
        body = [f"double a[{2 * n * k}], err[{2 * n}], twist[{k}], size = 0.0, scale;"]
        body += [f"a[{r * k + j}] = {L[r * 6 + d]};" for r in range(2 * n)
                 for j, d in enumerate(dofs)]
        body += [f"err[{r}] = {e[r]};" for r in range(2 * n)]
        body += [f"sl_ibvs_pinv_apply({2 * n}, {k}, a, err, {P('rcond')}, twist);",
                 f"for (int j = 0; j < {k}; ++j) {{",
                 "    if (fabs(twist[j]) > size) size = fabs(twist[j]);",
                 "}",
                 f"scale = {sign}{lam};"]
        body += [f"{v[d]} = scale * twist[{dofs.index(d)}];" if d in dofs else
                 f"{v[d]} = 0.0;" for d in range(6)]
        lines.append(f"if ({valid} != 0.0) {{")
        lines += ["    " + line for line in body]
        lines.append("} else {")
        lines += [f"    {v[d]} = 0.0;" for d in range(6)]
        lines.append("}")
        return lines

    def support(self):
        return [PINV_APPLY]
