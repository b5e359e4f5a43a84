import math

import numpy as np
from servolink.runtime.api.block import Block, In
from servolink.runtime.api.params import Param

from ._report import report_at_stop

AXES = ("x", "y", "z")
COLUMNS = (["object", "found", "frames"]
           + [f"{kind}_{axis}_{unit}" for axis in AXES
              for kind, unit in (("true", "m"), ("est", "m"), ("err", "mm"), ("err", "pct"))]
           + ["status"])


class LocalizationReport(Block):
    """Compare estimated object positions with the ground truth; print a table at the end.

    Each hit, every true object is paired with the nearest valid estimate (at most
    `gate_ratio` times the object's true range away; each estimate is used once, nearest
    pairs first). The run's mean estimate per object is compared with its true position:
    the table gives both, the error in millimetres, and the error as a percentage of the
    true coordinate (the thesis's figure of merit; shown only where |true| >= 5 mm), and
    how many frames found the object; an object no frame found is listed as not detected.
    With `csv`, the same table is written to a file (replacing any older one), also when
    nothing was detected.
    Positions are in the rig frame (x forward, y left, z up), metres.

        report: {type: LocalizationReport, params: {csv: out/localization.csv}}
    """

    inputs = (In("xyz", "array", doc="estimated positions, K x 3, one row per object "
                                      "(NaN rows ignored)"),
              In("truth", "array", doc="true positions, N x 3, one row per object"),
              In("valid", "array", optional=True, doc="which rows of xyz are valid (K)"))
    states = ("sums", "found", "frames")
    gate_ratio = Param("float", 0.25, min=0, strict_min=True,
                       doc="largest accepted distance, as a fraction of the true range")
    csv = Param("str", "", doc="also write the table to this CSV file (empty: do not)")
    quiet = Param("bool", False, doc="do not print the table (still written to csv)")

    def start(self):
        self.sums = None
        self.found = None
        self.frames = 0

    def output(self, xyz, truth, valid):
        return None

    def update(self, xyz, truth, valid):
        truth = np.asarray(truth, dtype=float).reshape(-1, 3)
        est = np.asarray(xyz, dtype=float).reshape(-1, 3)
        keep = np.isfinite(est).all(axis=1)
        if valid is not None:
            keep &= np.asarray(valid, dtype=bool).reshape(-1)[: len(est)]
        est = est[keep]
        if self.sums is None or len(self.sums) != len(truth):
            self.sums = np.zeros((len(truth), 3))
            self.found = np.zeros(len(truth), dtype=int)
        self.frames += 1
        self._truth = truth
        if not len(est) or not len(truth):
            return
        dist = np.linalg.norm(truth[:, None, :] - est[None, :, :], axis=2)
        gate = self.gate_ratio * np.linalg.norm(truth, axis=1)
        taken_t, taken_e = set(), set()
        for flat in np.argsort(dist, axis=None):
            i, j = divmod(int(flat), dist.shape[1])
            if i in taken_t or j in taken_e or dist[i, j] > gate[i]:
                continue
            taken_t.add(i)
            taken_e.add(j)
            self.sums[i] += est[j]
            self.found[i] += 1

    def rows(self) -> list[dict]:
        """One row per true object: truth, mean estimate, errors, detection count."""
        truth = getattr(self, "_truth", None)
        if truth is None:
            return []
        rows = []
        for i, true in enumerate(truth):
            n = int(self.found[i])
            mean = self.sums[i] / n if n else np.full(3, math.nan)
            row = {"object": i + 1, "found": n, "frames": self.frames}
            for a, axis in enumerate(AXES):
                row[f"true_{axis}_m"] = float(true[a])
                row[f"est_{axis}_m"] = float(mean[a])
                row[f"err_{axis}_mm"] = float((mean[a] - true[a]) * 1000)
                row[f"err_{axis}_pct"] = float(abs(mean[a] - true[a]) / abs(true[a]) * 100) \
                    if abs(true[a]) >= 0.005 else math.nan
            row["status"] = "detected" if n else "not detected"
            rows.append(row)
        return rows

    def table(self) -> str:
        def pct(value):
            return "    -" if math.isnan(value) else f"{value:5.2f}"

        lines = ["object  true x / y / z (m)        estimated x / y / z (m)   "
                 "error x / y / z (mm)      error x / y / z (%)   found"]
        rows = self.rows()
        if not rows:
            lines.append("     -  no object in the ground truth" if self.frames
                         else "     -  no frame was run")
        for r in rows:
            if not r["found"]:
                lines.append(
                    f"{r['object']:>6}  " + " ".join(f"{r[f'true_{a}_m']:7.4f}" for a in AXES)
                    + "   not detected".ljust(75) + f"0/{r['frames']}")
                continue
            lines.append(
                f"{r['object']:>6}  " + " ".join(f"{r[f'true_{a}_m']:7.4f}" for a in AXES)
                + "   " + " ".join(f"{r[f'est_{a}_m']:7.4f}" for a in AXES)
                + "   " + " ".join(f"{r[f'err_{a}_mm']:+7.2f}" for a in AXES)
                + "   " + " ".join(pct(r[f"err_{a}_pct"]) for a in AXES)
                + f"   {r['found']}/{r['frames']}")
        return "\n".join(lines)

    def stop(self):
        report_at_stop(self, COLUMNS)
