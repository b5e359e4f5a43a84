"""The visual-servoing review's lambda study (seed paper 003, its Table 1): settling time
of the IBVS experiment against the gain lambda, at Ts = 0.040 s.

Runs graphs/ibvs_four_points.yaml once per lambda (0.5, 1, 5, 10, 20, 25, 30, 40, 45, 49,
50 by default), each until the error |s - s*| has stayed under --settle (relative to its
start, 1e-3) for a second, or diverged (100 times its start, or not finite), or the
--duration bound. The settling time is the graph's own Settling block's: the first tick
from which |e| stays under the bound. By default the features are the renderer's exact
points (features: 0), as ViSP's simulation computes them; --measured runs the whole
vision front end instead (at high gains its tracker loses the dots that jump farther
than its gate in one period).

Writes lambda_study.csv (one row per lambda: lambda Ts, settling time, the outcome, the
review's settling time where it gives one) and lambda_study.png (settling time against
lambda with the review's points; |e| against time; the four points' image trajectories
and the camera's path in 3D for three gains).

The shape, not the milliseconds (the review timed a display loop by the wall clock): the
discrete loop's error shrinks by 1 - lambda Ts each period near the goal, so settling
takes about ln(1 / settle) / -ln|1 - lambda Ts| periods: fastest at lambda Ts = 1
(deadbeat, lambda = 25 here), oscillating beyond, and not converging from
lambda Ts = 2 (lambda = 50).

    python benchmarks/ibvs_lambda_study.py [--out out/lambda] [--lambdas 0.5,1,...]
        [--settle 1e-3] [--duration 60] [--measured]
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import io
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
GRAPH = os.path.join(HERE, "..", "graphs", "ibvs_four_points.yaml")
LAMBDAS = (0.5, 1, 5, 10, 20, 25, 30, 40, 45, 49, 50)
REVIEW_MS = {0.5: 32859.0, 1: 18268.6, 5: 4783.62, 30: 2042.15, 45: 4864.16}  # Table 1
REVIEW_UNSTABLE = (49,)
SHOWN = (1, 25, 45)  # the gains whose trajectories the figure draws
LOGGED = ["ibvs.e_norm", "target.pixels", "camera.wMc"]


def run_one(gain, settle=1e-3, duration=60.0, measured=False, graph=GRAPH):
    """One closed-loop run: {lambda, lambda_ts, settling_s, outcome, ticks, e0, e_end,
    series}."""
    from servolink.runtime.build.compiler import compile_file
    from servolink.runtime.run.scheduler import Simulator
    model = compile_file(graph, {"lambda": float(gain), "settle": settle,
                                 "features": 1 if measured else 0, "settle.quiet": True})
    sim = Simulator(model, log=LOGGED)
    with contextlib.redirect_stdout(io.StringIO()):  # the graph's once-a-second print
        ticks = sim.run(steps=sim.steps_for(duration))
    block = model.by_path["settle"].block
    ts = float(model.base_period)
    if block.diverged_at is not None:
        outcome, settling = "diverged", math.nan
    elif block.since is None:
        outcome, settling = "not settled", math.nan
    else:
        outcome, settling = "settled", block.since
    rec = sim.recorded()
    return {"lambda": gain, "lambda_ts": gain * ts, "settling_s": settling, "outcome": outcome,
            "ticks": ticks, "e0": block.first, "e_end": block.last,
            "series": {name: rec[name] for name in LOGGED}}


def write_csv(rows, path):
    with open(path, "w", newline="") as handle:
        out = csv.writer(handle)
        out.writerow(["lambda", "lambda_ts", "settling_s", "outcome", "ticks", "e_start",
                      "e_end", "review_settling_s"])
        for r in rows:
            review = REVIEW_MS.get(r["lambda"])
            out.writerow([r["lambda"], f"{r['lambda_ts']:.3f}", f"{r['settling_s']:.3f}",
                          r["outcome"], r["ticks"], f"{r['e0']:.6g}", f"{r['e_end']:.6g}",
                          "unstable" if r["lambda"] in REVIEW_UNSTABLE else
                          (f"{review / 1000:.3f}" if review else "")])


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(15, 9))
    ax = fig.add_subplot(2, 3, 1)
    done = [r for r in rows if r["outcome"] == "settled"]
    ax.plot([r["lambda"] for r in done], [r["settling_s"] for r in done], "o-",
            label="servolink (Ts = 0.04 s)")
    ax.plot(list(REVIEW_MS), [v / 1000 for v in REVIEW_MS.values()], "s",
            label="the review's Table 1 (wall clock)")
    for r in rows:
        if r["outcome"] != "settled":
            ax.axvline(r["lambda"], color="r", alpha=0.3)
    ax.axvline(25, ls=":", color="k", label="lambda Ts = 1 (deadbeat)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("lambda (1/s)")
    ax.set_ylabel("settling time (s)")
    ax.legend(fontsize=8)
    ax = fig.add_subplot(2, 3, 2)
    for r in rows:
        t, e = r["series"]["ibvs.e_norm"]
        ax.semilogy(t, np.maximum(np.asarray(e, float), 1e-12), label=f"{r['lambda']:g}")
    ax.set_xlim(0, 10)
    ax.set_ylim(1e-6, 10)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|s - s*|")
    ax.legend(fontsize=7, ncol=2, title="lambda")
    shown = [r for r in rows if r["lambda"] in SHOWN]
    for k, r in enumerate(shown):
        ax = fig.add_subplot(2, 3, 3 + k) if k < 2 else fig.add_subplot(2, 3, 5)
        pixels = np.asarray(r["series"]["target.pixels"][1], float)
        for i in range(pixels.shape[1]):
            ax.plot(pixels[:, i, 0], pixels[:, i, 1], ".-", ms=2)
            ax.plot(pixels[0, i, 0], pixels[0, i, 1], "ko", ms=4)
            ax.plot(pixels[-1, i, 0], pixels[-1, i, 1], "g*", ms=8)
        ax.set_xlim(0, 640)
        ax.set_ylim(480, 0)
        ax.set_aspect("equal")
        ax.set_title(f"image trajectories, lambda = {r['lambda']:g} ({r['outcome']})",
                     fontsize=9)
    ax = fig.add_subplot(2, 3, 6, projection="3d")
    for r in shown:
        poses = np.asarray(r["series"]["camera.wMc"][1], float)
        ax.plot(poses[:, 0, 3], poses[:, 1, 3], poses[:, 2, 3], label=f"lambda {r['lambda']:g}")
    ax.scatter([0.1, 0.1, -0.1, -0.1], [0.1, -0.1, -0.1, 0.1], [0, 0, 0, 0], c="k")
    ax.set_title("camera path (object frame, m)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join("out", "lambda"))
    ap.add_argument("--lambdas", default=",".join(f"{x:g}" for x in LAMBDAS))
    ap.add_argument("--settle", type=float, default=1e-3,
                    help="|e| bound relative to its start (default 1e-3)")
    ap.add_argument("--duration", type=float, default=60.0, help="bound per run, s")
    ap.add_argument("--measured", action="store_true",
                    help="the vision front end's features, not the renderer's")
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args(argv)
    gains = [float(x) for x in args.lambdas.split(",")]
    gains = [int(g) if g.is_integer() else g for g in gains]
    os.makedirs(args.out, exist_ok=True)
    rows = []
    for gain in gains:
        r = run_one(gain, args.settle, args.duration, args.measured)
        rows.append(r)
        print(f"lambda {gain:>5g}  lambda Ts {r['lambda_ts']:.2f}  {r['outcome']:<11}"
              f"  settling {r['settling_s']:7.2f} s  |e| {r['e0']:.3g} -> {r['e_end']:.3g}"
              f"  ({r['ticks']} ticks)")
    write_csv(rows, os.path.join(args.out, "lambda_study.csv"))
    if not args.no_plot:
        plot(rows, os.path.join(args.out, "lambda_study.png"))
    print(f"wrote {os.path.join(args.out, 'lambda_study.csv')}"
          + ("" if args.no_plot else " and lambda_study.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
