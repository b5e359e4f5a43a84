"""Self-calibration of the vergence rig's camera distance L_c (Seed 000, Sec. III-C, Eq. 6)
and its saving into the graph file.

Runs graphs/vergence_ranging.yaml with calibrate: 1: while the cameras are locked on the
object and the ultrasonic ranger's reading is valid, each frame gives L_c = z (cot t1 +
cot t2) and the graph's calibration subsystem keeps their mean. In simulation the ball is
placed on the midline at each of --distances in turn (held --hold seconds, moved in
--move seconds); on the robot (--target graphs/targets/vergence_board.yaml --mode
realtime) you move the object along the midline yourself for --duration seconds.
--save writes the result into the graph's Lc_m through the tuning save path
(runtime/tuning/save.py: only that value's text changes, the old file is kept as .bak).

    python benchmarks/vergence_calibrate.py [GRAPH] [--distances 0.3,0.4,0.5,0.6,0.7]
        [--hold 3] [--target FILE --duration S --mode realtime] [--set NAME=VALUE] [--save]
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
GRAPH = os.path.join(HERE, "..", "graphs", "vergence_ranging.yaml")
SAMPLES, MEAN = "calibration/mean.samples", "calibration/mean.lc_m"


def placements_path(distances, hold_s, move_s=0.5):
    """Waypoints [t, x, y, z]: the ball held on the midline at each distance in turn."""
    path, t = [], 0.0
    for z in distances:
        path += [[t, z, 0.0, 0.0], [t + hold_s, z, 0.0, 0.0]]
        t += hold_s + move_s
    return path, t - move_s


def calibrate(graph=GRAPH, distances=(0.3, 0.4, 0.5, 0.6, 0.7), hold_s=3.0, move_s=0.5,
              target=None, sets=None, duration_s=None, realtime=False):
    """Run the calibration; {"lc_m", "samples", "placements": [{distance_m, samples,
    lc_m}] (simulation only), "model"}."""
    from servolink.runtime.build.compiler import compile_file
    from servolink.runtime.run.scheduler import Simulator

    overrides = {"calibrate": 1, **(sets or {})}
    if target is None:
        path, duration = placements_path(distances, hold_s, move_s)
        overrides["path"] = path
    else:
        duration = duration_s
    model = compile_file(graph, overrides, target)
    sim = Simulator(model, log=[SAMPLES, MEAN])
    if realtime:  # paced on the clock, as servolink run --mode realtime
        from servolink.runtime.run.pacing import Runner
        Runner(sim, steps=sim.steps_for(duration)).run()
    else:
        sim.run(duration=duration)
    rec = sim.recorded()
    t = rec[SAMPLES][0]
    count = np.asarray(rec[SAMPLES][1], float)
    total = count * np.asarray(rec[MEAN][1], float)  # the running sum of L_c samples
    placements = []
    if target is None:
        for i, z in enumerate(distances):
            start, end = i * (hold_s + move_s), i * (hold_s + move_s) + hold_s
            a = int(np.searchsorted(t, start - 1e-9)) - 1
            b = int(np.searchsorted(t, end + 1e-9)) - 1
            n = count[b] - (count[a] if a >= 0 else 0.0)
            s = total[b] - (total[a] if a >= 0 else 0.0)
            placements.append({"distance_m": z, "samples": int(n),
                               "lc_m": float(s / n) if n else float("nan")})
    return {"lc_m": float(rec[MEAN][1][-1]), "samples": int(count[-1]),
            "placements": placements, "model": model}


def save(graph, lc_m):
    """Write Lc_m into the graph file (runtime/tuning/save.py); its result dict."""
    from servolink.runtime.build.compiler import compile_file
    from servolink.runtime.tuning.save import save_tuned

    return save_tuned(compile_file(graph), graph, {"Lc_m": round(lc_m, 6)})


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("graph", nargs="?", default=GRAPH)
    p.add_argument("--distances", default="0.3,0.4,0.5,0.6,0.7",
                   help="simulation: the placements on the midline, m")
    p.add_argument("--hold", type=float, default=3.0, help="simulation: seconds at each")
    p.add_argument("--target", help="a target profile (the robot)")
    p.add_argument("--duration", type=float, default=60.0,
                   help="with --target: seconds to calibrate")
    p.add_argument("--mode", choices=["simulation", "realtime"], default="simulation")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--save", action="store_true", help="write Lc_m into the graph file")
    args = p.parse_args(argv)
    from servolink.runtime.build.changes import parse_assignments

    distances = [float(v) for v in args.distances.split(",")]
    result = calibrate(args.graph, distances, args.hold, target=args.target,
                       sets=parse_assignments(args.set), duration_s=args.duration,
                       realtime=args.mode == "realtime")
    for p_ in result["placements"]:
        print(f"placement {p_['distance_m']:.2f} m: {p_['samples']} frames, "
              f"L_c {p_['lc_m'] * 100:.3f} cm")
    print(f"L_c = {result['lc_m']:.6f} m from {result['samples']} frames")
    if result["samples"] == 0:
        print("no frame was locked with a valid ranger reading: nothing saved",
              file=sys.stderr)
        return 1
    if args.save:
        done = save(args.graph, result["lc_m"])
        print(f"saved Lc_m into {done['file']}" + (f" (old file: {done['backup']})"
                                                    if done["backup"] else " (unchanged)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
