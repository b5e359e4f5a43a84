"""Vergence ranging study (Seed 000, issue 15): graphs/vergence_ranging.yaml in simulation,
the paper's Fig. 9, 10, 11 and its self-calibration, measured.

  ranging      measured against actual distance, 0.3 - 2 m, the ball on the midline
               (Fig. 9), beside the error bound the servo step implies: every angle the
               ranging reads is a multiple of step s = 0.5 deg within one step of the
               true angle (the loop dithers between the two steps around it), so with
               z = L_c / (cot t1 + cot t2), dz/dt = z^2 / (L_c sin^2 t):
               |dz| <= z^2 / L_c (s / sin^2 t1 + s / sin^2 t2) (the half-step bound, the
               nearest step, is drawn dashed).
  stability    the reading over 8 s at 1 m with the moving averages (centroid 3 frames,
               angles 10) and without them (window 1) (Fig. 10): standard deviation and
               range of the valid readings.
  recentre     time to re-centre after the ball jumps sideways by 5 - 20 cm at 0.8 m,
               with the PID and with the paper's fixed-step rule (Fig. 7, 11): from the
               jump to the first frame both errors stay within lock_px for 10 frames.
  calibration  L_c recovered from placements on the midline (benchmarks/
               vergence_calibrate.py) against the rig's true 0.2 m.

    python benchmarks/vergence_study.py [--out /tmp/vergence_study] [--quick]

Writes ranging.csv, stability.csv, recentre.csv, calibration.csv and vergence_study.png
into --out (created; default /tmp/vergence_study) and prints a summary.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import importlib.util
import io
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
GRAPH = os.path.join(HERE, "..", "graphs", "vergence_ranging.yaml")
FRAME_S = 0.05
TRUE_LC_M = 0.2
DISTANCES_M = (0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.25, 1.5, 1.75, 2.0)
JUMPS_M = (0.05, 0.1, 0.15, 0.2)
LOG = ["ranging/range.y", "ranging/ok.y", "plant/xyz.y1", "det_l/smooth.y",
       "det_r/smooth.y", "track/logic.state", "plant/send_l.y", "plant/send_r.y"]


def _calibrate_module():
    spec = importlib.util.spec_from_file_location(
        "vergence_calibrate", os.path.join(HERE, "vergence_calibrate.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(path, duration_s, sets=None, log=LOG):
    """Run the graph with the ball on `path` (waypoints); {signal: values} per frame."""
    from servolink.runtime.build.compiler import compile_file
    from servolink.runtime.run.scheduler import Simulator

    model = compile_file(GRAPH, {"path": path, "Lc_m": TRUE_LC_M, **(sets or {})})
    sim = Simulator(model, log=log)
    with contextlib.redirect_stdout(io.StringIO()):  # the graph's own report
        sim.run(duration=duration_s)
    rec = sim.recorded()
    out = {name: np.asarray(values, float) for name, (_t, values) in rec.items()}
    out["t"] = rec[log[0]][0]
    return out


def step_bound(z, step_deg=0.5, lc=TRUE_LC_M):
    """|dz| for angles off by step_deg each, for a ball on the midline at z."""
    t = math.atan2(z, lc / 2)  # each camera's angle from the baseline
    s = math.radians(step_deg)
    return z * z / lc * (2 * s / math.sin(t) ** 2)


def ranging_study(distances, settle_s, hold_s):
    rows = []
    for z in distances:
        rec = run([[0.0, z, 0.0, 0.0], [100.0, z, 0.0, 0.0]], settle_s + hold_s)
        keep = (rec["t"] >= settle_s) & (rec["ranging/ok.y"] > 0)
        got = rec["ranging/range.y"][keep]
        bound, half = step_bound(z), step_bound(z, 0.25)
        mean = float(got.mean()) if len(got) else math.nan
        rows.append({"actual_m": z, "measured_m": mean,
                     "error_m": mean - z, "std_m": float(got.std()) if len(got) else math.nan,
                     "valid_frames": int(len(got)), "frames": int((rec["t"] >= settle_s).sum()),
                     "bound_step_m": bound, "bound_half_step_m": half,
                     "within_bound": bool(abs(mean - z) <= bound),
                     "within_half_step": bool(abs(mean - z) <= half)})
    return rows


def stability_study(z, duration_s, settle_s):
    series, rows = {}, []
    for label, window in (("moving_average", None), ("none", 1)):
        sets = {} if window is None else {"ranging.window": window,
                                          "det_l.window": window, "det_r.window": window}
        rec = run([[0.0, z, 0.0, 0.0], [100.0, z, 0.0, 0.0]], duration_s, sets)
        series[label] = rec
        keep = (rec["t"] >= settle_s) & (rec["ranging/ok.y"] > 0)
        got = rec["ranging/range.y"][keep]
        rows.append({"smoothing": label, "actual_m": z, "mean_m": float(got.mean()),
                     "std_m": float(got.std()), "range_m": float(np.ptp(got)),
                     "valid_frames": int(len(got))})
    return rows, series


def recentre_time(rec, jump_s, lock_px=3.0, hold_frames=10):
    """Seconds from the jump to the first frame from which both errors stay within
    lock_px for hold_frames frames (inf: never)."""
    t = rec["t"]
    ok = (np.abs(rec["det_l/smooth.y"]) <= lock_px) & (np.abs(rec["det_r/smooth.y"]) <= lock_px)
    start = int(np.searchsorted(t, jump_s + 1e-9))
    for k in range(start, len(t) - hold_frames + 1):
        if ok[k:k + hold_frames].all():
            return float(t[k] - jump_s)
    return math.inf


def recentre_study(jumps, z, jump_s, after_s):
    rows = []
    for dy in jumps:
        path = [[0.0, z, 0.0, 0.0], [jump_s, z, 0.0, 0.0], [jump_s + FRAME_S, z, dy, 0.0],
                [100.0, z, dy, 0.0]]
        row = {"jump_m": dy, "distance_m": z,
               "jump_deg": math.degrees(math.atan2(dy, z))}
        for rule, use_pid in (("pid", 1), ("fixed_step", 0)):
            rec = run(path, jump_s + after_s, {"track.use_pid": use_pid})
            row[f"{rule}_s"] = recentre_time(rec, jump_s)
        rows.append(row)
    return rows


def calibration_study(distances, hold_s):
    cal = _calibrate_module()
    with contextlib.redirect_stdout(io.StringIO()):
        result = cal.calibrate(GRAPH, distances, hold_s)
    rows = [{"placement": i + 1, "distance_m": p["distance_m"], "samples": p["samples"],
             "lc_m": p["lc_m"]} for i, p in enumerate(result["placements"])]
    rows.append({"placement": "all", "distance_m": "", "samples": result["samples"],
                 "lc_m": result["lc_m"]})
    return rows, result


def write_csv(path, rows):
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v)
                             for k, v in row.items()})


def plot(path, ranging, series, recentre, calibration, settle_s):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    ax = axes[0, 0]
    z = np.array([r["actual_m"] for r in ranging])
    err = np.array([r["error_m"] for r in ranging])
    bound = np.array([r["bound_step_m"] for r in ranging])
    half = np.array([r["bound_half_step_m"] for r in ranging])
    ax.errorbar(z, [r["measured_m"] for r in ranging], yerr=bound, fmt="o", capsize=4,
                label="measured (bars: 0.5 deg step bound)")
    ax.plot([0, 2.1], [0, 2.1], "k:", label="measured = actual")
    ax.set(xlabel="actual distance (m)", ylabel="measured distance (m)",
           title="Fig. 9: measured against actual distance")
    ax.legend(loc="upper left")
    inset = ax.inset_axes([0.58, 0.08, 0.38, 0.38])
    inset.fill_between(z, -bound * 100, bound * 100, alpha=0.2, label="step bound")
    inset.plot(z, half * 100, "k--", z, -half * 100, "k--", lw=0.8)
    inset.plot(z, err * 100, "o-", ms=3)
    inset.set(xlabel="m", ylabel="error (cm)")
    ax = axes[0, 1]
    for label, rec in series.items():
        keep = rec["ranging/ok.y"] > 0
        ax.plot(rec["t"][keep], rec["ranging/range.y"][keep], ".", ms=3,
                label=f"{label.replace('_', ' ')}")
    ax.axvline(settle_s, color="k", lw=0.5)
    ax.set(xlabel="time (s)", ylabel="measured distance (m)",
           title="Fig. 10: stability at 1 m, with and without the moving average")
    ax.legend()
    ax = axes[1, 0]
    jumps = [r["jump_m"] * 100 for r in recentre]
    width = 1.5
    ax.bar(np.array(jumps) - width / 2, [r["pid_s"] for r in recentre], width, label="PID")
    ax.bar(np.array(jumps) + width / 2, [r["fixed_step_s"] for r in recentre], width,
           label="fixed 0.5 deg step")
    ax.set(xlabel="sideways jump at 0.8 m (cm)", ylabel="time to re-centre (s)",
           title="Fig. 11: re-centring with and without PID")
    ax.legend()
    ax = axes[1, 1]
    per = [r for r in calibration if r["placement"] != "all"]
    ax.plot([r["distance_m"] for r in per], [r["lc_m"] * 100 for r in per], "o",
            label="per placement")
    total = calibration[-1]["lc_m"] * 100
    ax.axhline(TRUE_LC_M * 100, color="k", label="true L_c")
    ax.axhspan(TRUE_LC_M * 99, TRUE_LC_M * 101, alpha=0.15, label="1 %")
    ax.axhline(total, color="C1", ls="--", label=f"calibrated {total:.2f} cm")
    ax.set(xlabel="placement distance (m)", ylabel="L_c (cm)",
           title="Self-calibration of L_c (Eq. 6)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_study(out, quick=False):
    os.makedirs(out, exist_ok=True)
    distances = (0.3, 0.6, 1.0, 2.0) if quick else DISTANCES_M
    settle_s, hold_s = (2.0, 1.0) if quick else (3.0, 2.0)
    ranging = ranging_study(distances, settle_s, hold_s)
    stability, series = stability_study(1.0, 4.0 if quick else 8.0, 2.0)
    recentre = recentre_study((0.1,) if quick else JUMPS_M, 0.8, 2.5, 3.0 if quick else 5.0)
    calibration, _result = calibration_study((0.3, 0.4, 0.5, 0.6, 0.7),
                                             2.0 if quick else 3.0)
    files = {}
    for name, rows in (("ranging", ranging), ("stability", stability),
                       ("recentre", recentre), ("calibration", calibration)):
        files[name] = os.path.join(out, f"{name}.csv")
        write_csv(files[name], rows)
    files["png"] = os.path.join(out, "vergence_study.png")
    plot(files["png"], ranging, series, recentre, calibration, 2.0)
    return {"ranging": ranging, "stability": stability, "recentre": recentre,
            "calibration": calibration, "files": files}


def summary(result):
    lines = ["Fig. 9  actual  measured  error   bound(0.5 deg)  within"]
    for r in result["ranging"]:
        lines.append(f"        {r['actual_m']:5.2f}  {r['measured_m']:7.4f}  "
                     f"{r['error_m'] * 100:+6.2f} cm  {r['bound_step_m'] * 100:6.2f} cm  "
                     f"{'yes' if r['within_bound'] else 'NO'}")
    for r in result["stability"]:
        lines.append(f"Fig. 10 {r['smoothing']:15s} std {r['std_m'] * 1000:6.2f} mm  range "
                     f"{r['range_m'] * 1000:6.2f} mm ({r['valid_frames']} frames)")
    for r in result["recentre"]:
        lines.append(f"Fig. 11 jump {r['jump_m'] * 100:4.0f} cm ({r['jump_deg']:4.1f} deg): "
                     f"PID {r['pid_s']:.2f} s, fixed step {r['fixed_step_s']:.2f} s")
    cal = result["calibration"][-1]
    lines.append(f"L_c     {cal['lc_m'] * 100:.3f} cm from {len(result['calibration']) - 1} "
                 f"placements ({cal['samples']} frames); true {TRUE_LC_M * 100:.1f} cm, "
                 f"error {(cal['lc_m'] / TRUE_LC_M - 1) * 100:+.2f} %")
    lines += [f"wrote {path}" for path in result["files"].values()]
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="/tmp/vergence_study", help="output folder")
    p.add_argument("--quick", action="store_true", help="fewer distances, shorter runs")
    args = p.parse_args(argv)
    print(summary(run_study(args.out, args.quick)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
