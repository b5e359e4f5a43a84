"""Stepper ranging study: measured against actual distance over 0.2 - 2 m, with the
bound that the 0.9 degree step implies (issue 15, seed 002; docs/stepper-ranging.md).

Runs graphs/stepper_ranging.yaml (the synthetic rig on stepper plants, ObjectMatcher,
the search chart, TriangleRanging) with the ball first in front of the left camera for
the preview (its first frame stores the reference), then at each test distance x and
each lateral offset y (default -10, 2 and 15 cm: in front of the right camera, near the
midline, to the left; the search finds what starts out of view), at camera height.
Each placement runs until both cameras have been centred for `--settle` frames; its
readings are the last frame's: AE from the counted steps alone (the paper's "deviation
of the cameras from the centre") and from steps and pixels (P1/P = D1/D added).

The bound: a camera is centred when the angle from pixels, P1/P * D, is within half a
step (0.45 deg). That linear reading of u = cx - f tan(angle) has the slope
(D/2) / tan(D/2) = 0.907 at the centre, so the true angle is then within
atan(tan(D/2) * 0.45 deg / (D/2)) = 0.496 deg (60 deg view): each inner angle from the
steps alone is within that of the true one (D1 = 90 deg + atan2(y - BC/2, x), D2 = 90
deg - atan2(y + BC/2, x)). AE over that box of angle errors, computed by intersecting
the two lines of sight (numpy, not the paper's chain of sines), gives [lower, upper]
around the true distance; the steps-alone reading must lie inside at every tested
distance. BC, the step and the view are read from the graph's parameters.
min_distance_m is lowered to 0.1 m for the study so that the 0.2 m reading is not
refused by the validity limit it is measured at.

    python benchmarks/stepper_study.py --out /tmp/stepper_study [--distances 0.2,0.5,...]
                                       [--offsets=-0.1,0.02,0.15] [--settle 5]

Writes distance.csv (one row per placement) and distance.png (measured against actual
with the bound; the errors with the bound) to --out; prints the table and exits 1 when
a reading lies outside its bound or a placement never locks.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import io
import itertools
import math
import os
import sys

import numpy as np
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GRAPH = os.path.join(REPO, "graphs", "stepper_ranging.yaml")
DISTANCES = (0.2, 0.3, 0.4, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0)
OFFSETS_M = (-0.1, 0.02, 0.15)
with open(GRAPH) as _f:
    _RIG = yaml.safe_load(_f)["parameters"]
BASELINE_M = float(_RIG["baseline_m"])
_HALF_VIEW = math.radians(_RIG["hfov_deg"]) / 2
# the true angle off the axis at which P1/P * D reads half a step
CENTRED_DEG = math.degrees(math.atan(math.tan(_HALF_VIEW) * math.radians(
    _RIG["step_deg"] / 2) / _HALF_VIEW))
SIGNALS = ("distance.y", "distance_steps.y", "true_distance.y", "locked.y")


def inner_angles(x, y, baseline=BASELINE_M):
    """(D1, D2) in degrees: triangle ABC's angles at B (y = +b/2) and C (y = -b/2)."""
    return (90.0 + math.degrees(math.atan2(y - baseline / 2, x)),
            90.0 - math.degrees(math.atan2(y + baseline / 2, x)))


def crossing_distance(d1_deg, d2_deg, baseline=BASELINE_M):
    """|EA| where the lines of sight from B and C at inner angles D1, D2 meet (E the
    middle of BC at the origin): B + s (sin D1, -cos D1) = C + t (sin D2, cos D2)."""
    d1, d2 = math.radians(d1_deg), math.radians(d2_deg)
    b, c = np.array([0.0, baseline / 2]), np.array([0.0, -baseline / 2])
    m = np.array([[math.sin(d1), -math.sin(d2)], [-math.cos(d1), -math.cos(d2)]])
    s, _ = np.linalg.solve(m, c - b)
    return float(np.linalg.norm(b + s * np.array([math.sin(d1), -math.cos(d1)])))


def bound(x, y, half_step_deg=CENTRED_DEG, grid=9):
    """[lower, upper] of AE with each inner angle anywhere within +-half_step_deg."""
    d1, d2 = inner_angles(x, y)
    errs = np.linspace(-half_step_deg, half_step_deg, grid)
    values = [crossing_distance(d1 + e1, d2 + e2) for e1, e2 in itertools.product(errs, errs)]
    return min(values), max(values)


def placement(x, y, settle=5, max_frames=120, seed=0):
    """Run the graph with the ball at (x, y, 0): the last frame's (steps alone, steps
    and pixels, true) distances and the frames it took, or None when it never locks."""
    from servolink.runtime.build.compiler import compile_file
    from servolink.runtime.run.scheduler import Simulator

    preview, target = [0.5, 0.1, 0.0], [x, y, 0.0]
    ball = {"color": "red", "radius_m": 0.03, "trajectory": {
        "waypoints": [[0.0, *preview], [0.05, *preview], [0.06, *target]]}}
    model = compile_file(GRAPH, {"rig.objects": [ball], "min_distance_m": 0.1,
                                 "rig.seed": seed})
    sim = Simulator(model, log=list(SIGNALS))
    with contextlib.redirect_stdout(io.StringIO()):  # the graph's own print
        sim.start()
        try:
            for _ in range(max_frames):
                sim.advance(1)
                locked = sim.recorders["locked.y"][1]
                if len(locked) >= settle and all(locked[-settle:]):
                    rec = {name: sim.recorders[name][1][-1] for name in SIGNALS}
                    return (rec["distance_steps.y"], rec["distance.y"],
                            rec["true_distance.y"], len(locked))
        finally:
            sim.stop()
    return None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="/tmp/stepper_study", help="output folder")
    parser.add_argument("--distances", default=",".join(map(str, DISTANCES)),
                        help="comma-separated distances x ahead of E, m")
    parser.add_argument("--offsets", default=",".join(map(str, OFFSETS_M)),
                        help="comma-separated lateral offsets y, m (positive: left)")
    parser.add_argument("--settle", type=int, default=5,
                        help="frames both cameras stay centred before the reading")
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    rows, failed = [], 0
    places = itertools.product((float(v) for v in args.distances.split(",")),
                               [float(v) for v in args.offsets.split(",")])
    for seed, (x, y) in enumerate(places):
        got = placement(x, y, settle=args.settle, seed=seed)
        true = math.hypot(x, y)
        lo, hi = bound(x, y)
        if got is None:
            failed += 1
            print(f"x = {x:.2f} m, y = {y:.2f} m: never locked")
            continue
        steps, pixels, rig_true, frames = got
        inside = lo <= steps <= hi
        failed += not inside
        rows.append({"x_m": x, "y_m": y, "true_m": true, "rig_true_m": rig_true,
                     "steps_m": steps, "steps_error_m": steps - true,
                     "steps_pixels_m": pixels, "steps_pixels_error_m": pixels - true,
                     "bound_lower_m": lo, "bound_upper_m": hi,
                     "bound_lower_error_m": lo - true, "bound_upper_error_m": hi - true,
                     "within_bound": inside, "frames": frames})
    path = os.path.join(args.out, "distance.csv")
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["x_m"])
        writer.writeheader()
        writer.writerows(rows)
    print(f"{'x m':>5} {'y m':>6} {'true m':>7} {'steps m':>8} {'err mm':>7} "
          f"{'bound mm':>17} {'steps+px m':>10} {'err mm':>7}  within")
    for r in rows:
        print(f"{r['x_m']:5.2f} {r['y_m']:6.2f} {r['true_m']:7.3f} {r['steps_m']:8.4f} "
              f"{1e3 * r['steps_error_m']:7.1f} [{1e3 * r['bound_lower_error_m']:7.1f}, "
              f"{1e3 * r['bound_upper_error_m']:6.1f}] {r['steps_pixels_m']:10.4f} "
              f"{1e3 * r['steps_pixels_error_m']:7.1f}  {r['within_bound']}")
    plot(rows, os.path.join(args.out, "distance.png"))
    print(f"wrote {path} and distance.png")
    return 1 if failed else 0


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def column(name, scale=1.0):
        return np.array([r[name] for r in rows]) * scale

    true = column("true_m")
    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=(11, 4.5))
    ax.errorbar(true, true, yerr=[true - column("bound_lower_m"),
                                  column("bound_upper_m") - true],
                fmt="none", ecolor="0.6", capsize=3, label="bound from the 0.9 deg step")
    ax.plot([0, true.max()], [0, true.max()], "k:", lw=1, label="actual")
    ax.plot(true, column("steps_m"), "o", mfc="none", label="steps alone")
    ax.plot(true, column("steps_pixels_m"), "x", label="steps and pixels")
    ax.set(xlabel="actual distance AE (m)", ylabel="measured distance (m)",
           title="Stepper ranging: measured against actual")
    ax.legend()
    ax_err.errorbar(true, np.zeros_like(true), yerr=[-column("bound_lower_error_m", 1e3),
                                                     column("bound_upper_error_m", 1e3)],
                    fmt="none", ecolor="0.6", capsize=3, label="bound")
    ax_err.axhline(0.0, color="k", lw=0.5)
    ax_err.plot(true, column("steps_error_m", 1e3), "o", mfc="none", label="steps alone")
    ax_err.plot(true, column("steps_pixels_error_m", 1e3), "x", label="steps and pixels")
    ax_err.set(xlabel="actual distance AE (m)", ylabel="error (mm)",
               title="Error (every placement)")
    ax_err.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
