"""Benchmark: the thesis pipeline in servolink against a hand-written OpenCV script.

Run (from the repository root):

    benchmarks/.venv/bin/python benchmarks/thesis_pipeline.py     # or /tmp/venv/bin/python

What is processed: per resolution (320x240, 640x480, 1280x720, 1920x1080), a fixed set
of stereo frame pairs (default 60) rendered in advance, untimed, into memory by the
SyntheticStereo block: the thesis graph's scene (five red balls at the thesis's test
positions, clutter background, sensor noise 2 DN), each ball moving on a slow small
sine so that every frame differs. Every side below processes exactly these frames.

Sides (each timed over the whole frame set; medians over --repeats, interleaved). The
servolink sides are timed in their steady state: before the clock starts, each run plays
the last frames for the ticks in which its parallel layers measure their ways
(concurrency.Layer: 3 x PROBE ticks at the start of a run, and again only when the load
changes), as the compile is left out.

* B   hand-written OpenCV, single-threaded Python, cv2.setNumThreads(1): per camera
      cvtColor BGR2HSV, two cv2.inRange (hue 0-10 and 170-180 with saturation >= 100
      and value >= 70) OR'ed, morphologyEx close then open (3x3 rect),
      connectedComponentsWithStats (8-connected) and its centroids, blobs of area >= 4
      left to right; then matching (epipolar 2 px, area ratio 2, d > 0, greedy by
      cost), triangulation x = f b / d, y, z (docs/vision-conventions.md) with the
      sphere correction, and the overlay drawn like DrawOverlay (markers, boxes,
      circles, one XYZ label) on a copy of the left frame. `handwritten()` below.
* A1  servolink, "same operations, same threads": benchmarks/thesis_pipeline.yaml (the
      thesis graph with its rig replaced by FramePlayer, below, and its file sinks
      removed) with the color_detection subsystems set to do what B does
      (threshold.soft_weight false, blobs.method labels, i.e.
      connectedComponentsWithStats), Simulator(threads=1), cv2.setNumThreads(1).
      overhead = t(A1) / t(B) - 1: the engine and its blocks against plain code.
* A2  servolink "as shipped": the same graph file with the shipped subsystem (contour
      blobs, soft-weighted sub-pixel centroids) and the graph's own `threads: 2` (the
      two cameras' branches on a thread pool). cv2.setNumThreads(1) here too: the only
      parallelism is servolink's two branch threads, no OpenCV worker threads, so the
      comparison with single-threaded B is the engine's concurrency plus its blob path.
      speedup = t(B) / t(A2).
* A2t1 A2 with Simulator(threads=1): the same graph and frames on one branch thread.
      scaling = t(A2t1) / t(A2), what the second branch thread buys.
* B-cv2mt (information only, --no-cv2mt skips it): B again with OpenCV's own default
      thread count, what a user gets without calling setNumThreads.

"Same detections": a separate, untimed run of each servolink variant logs the blob
centroids of both cameras and localize.xyz; per frame, B and A1 must agree exactly in
counts and to 1e-9 px in centroids (they compute the same numbers by a different
route); A2 must have the same counts and centroids within 0.5 px (its weighted
centroids differ from binary ones by design); the largest differences are printed.

Depth against the truth: per frame, each valid row's x against the x of its nearest
rendered ball, |x - x_true| / x_true; the largest over all frames, for B and A2.

Goals (issue 14), at each of 320x240, 640x480, 1280x720 and 1920x1080 (PASS/FAIL lines at
the end): overhead A1/B-1 <= 5 % with A1's detections equal to B's; A2 at least 3x faster
than B with the same detections (counts equal, centroids within 0.5 px) and a largest
depth error against the truth no worse than B's; scaling A2t1/A2 >= 1.6x. The scaling
goal assumes two free cores: the header line says how far this run had them.
The machines are shared: compare medians of one run, not figures of different runs.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import yaml

from servolink.runtime.api.block import Block, EndOfRun, Out
from servolink.runtime.api.params import Param
from servolink.runtime.api.text import counted
from servolink.runtime.run.concurrency import Layer
from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api import registry
from servolink.runtime.api.testing import make_block

HERE = Path(__file__).resolve().parent
GRAPH = HERE / "thesis_pipeline.yaml"
THESIS = HERE.parent / "graphs" / "red_object_localization.yaml"
RESOLUTIONS = [(320, 240), (640, 480), (1280, 720), (1920, 1080)]
OVERHEAD_GOAL_PCT = 5.0  # A1/B-1, at every resolution
SPEEDUP_GOAL = 3.0  # B/A2, at every resolution
SCALING_GOAL = 1.6  # A2t1/A2: two branch threads against one
CV2_DEFAULT_THREADS = cv2.getNumThreads()


# ------------------------------------------------------------- the user-defined source


class FramePlayer(Block):
    """Play stereo frame pairs held in memory, one pair per tick; the run ends after
    the last pair (EndOfRun). No state: the pair is the one of this tick's frame index.

    Ports: outputs left, right (uint8 H x W x 3 BGR, the stored arrays themselves).
    Parameter: clip, the name under which the script stored the pairs (`player_sets`):
    a parameter holds YAML-like values, not a list of images.
    Sample time: inherited.

        player: {type: FramePlayer}      # compile_file(path, player_sets(pairs))
    """

    outputs = (Out("left", "image", initial=None, doc="left image"),
               Out("right", "image", initial=None, doc="right image"))
    clip = Param("str", "", doc="key of the stored (left, right) pairs (player_sets)")
    CLIPS: dict = {}

    def start(self):
        self._frames = FramePlayer.CLIPS[self.clip]

    def output(self):
        i = round(self.time / self.Ts)
        if i >= len(self._frames):
            raise EndOfRun
        return self._frames[i]


def player_sets(frames) -> dict:
    """The compile_file sets that make `player` play these frames (stored by id)."""
    key = f"clip{id(frames)}"
    FramePlayer.CLIPS.clear()  # one clip at a time: the frames of the current resolution
    FramePlayer.CLIPS[key] = frames
    return {"player.clip": key}


registry.register(FramePlayer)


# ------------------------------------------------------------------------- the scene


def thesis_scene() -> dict:
    """The thesis graph's rig and localisation parameters, read from its file."""
    doc = yaml.safe_load(THESIS.read_text())
    ws = doc["parameters"]
    rig = doc["blocks"]["rig"]["params"]
    return {"baseline_m": float(ws["baseline_m"]), "hfov_deg": float(ws["hfov_deg"]),
            "radius_m": float(ws["radius_m"]), "noise_std": float(rig["noise_std"]),
            "background": rig["background"],
            "positions": [o["position_m"] for o in rig["objects"]]}


def render_frames(scene: dict, resolution, n: int):
    """n stereo pairs of the thesis scene, the balls moving on small slow sines; and the
    true ball centres (m) of each frame."""
    objects = []
    for k, pos in enumerate(scene["positions"]):
        x = pos[0]
        objects.append({"color": "red", "radius_m": scene["radius_m"], "trajectory": {
            "center_m": pos, "amplitude_m": [0.02 * x, 0.015 * x, 0.01 * x],
            "frequency_hz": [0.13 + 0.02 * k, 0.17 + 0.03 * k, 0.11 + 0.01 * k],
            "phase_rad": [0.7 * k, 1.3 * k, 2.1 * k]}})
    rig = make_block("SyntheticStereo", Ts=0.1, resolution=list(resolution),
                     baseline_m=scene["baseline_m"], hfov_deg=scene["hfov_deg"],
                     background=scene["background"], noise_std=scene["noise_std"],
                     objects=objects)
    rig.start()
    frames, truth = [], []
    for i in range(n):
        rig._clock.tick = i
        left, right, centres, _visible = rig.output(0.0, 0.0)
        frames.append((left, right))
        truth.append(np.array(centres))
    return frames, truth


# ------------------------------------------------------------- side B: hand-written


def handwritten(frames, scene: dict, resolution):
    """The thesis pipeline written plainly with OpenCV and numpy, one thread.

    Returns, per frame, (left centroids, right centroids, xyz per left blob) for the
    detection check; the overlay image is drawn and dropped, as a display would."""
    w, h = resolution
    f = (w / 2) / math.tan(math.radians(scene["hfov_deg"]) / 2)
    cx, cy = (w - 1) / 2, (h - 1) / 2
    b, radius = scene["baseline_m"], scene["radius_m"]
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))
    green = (0.0, 255.0, 0.0)
    font = cv2.FONT_HERSHEY_SIMPLEX
    results = []
    for i, (left, right) in enumerate(frames):
        found = []
        for image in (left, right):
            hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
            mask = cv2.bitwise_or(cv2.inRange(hsv, (0, 100, 70), (10, 255, 255)),
                                  cv2.inRange(hsv, (170, 100, 70), (180, 255, 255)))
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)
            n, _labels, stats, centroids = cv2.connectedComponentsWithStats(mask,
                                                                             connectivity=8)
            keep = [k for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= 4]
            keep = sorted(keep, key=lambda k: stats[k, cv2.CC_STAT_LEFT])[:10]
            found.append((centroids[keep], stats[keep]))
        (cl, sl), (cr, sr) = found

        # match: same rows (2 px), areas within 2x, positive disparity; cheapest first
        al = sl[:, cv2.CC_STAT_AREA].astype(float)
        ar = sr[:, cv2.CC_STAT_AREA].astype(float)
        dv = np.abs(cl[:, 1][:, None] - cr[:, 1][None, :])
        d = cl[:, 0][:, None] - cr[:, 0][None, :]
        ratio = np.maximum(al[:, None], ar[None, :]) / np.minimum(al[:, None], ar[None, :])
        ok = (dv <= 2.0) & (ratio <= 2.0) & (d > 0)
        cost = np.where(ok, dv / 2.0 + np.log(ratio) / math.log(2.0), np.inf)
        xyz = np.full((len(cl), 3), np.nan)
        used_l, used_r = set(), set()
        for flat in np.argsort(cost, axis=None, kind="stable"):
            li, rj = divmod(int(flat), cost.shape[1])
            if not ok[li, rj]:
                break
            if li in used_l or rj in used_r:
                continue
            used_l.add(li)
            used_r.add(rj)
            (ul, vl), (ur, vr) = cl[li], cr[rj]
            x = f * b / (ul - ur)
            y = -((ul + ur) / 2 - cx) * x / f
            z = -((vl + vr) / 2 - cy) * x / f
            x = (x + math.sqrt(x * x + 4 * radius * radius)) / 2  # sphere silhouette
            xyz[li] = x, y, z

        # overlay: marker, box, circle per left blob; the XYZ of one object, cycling
        out = left.copy()
        for (u, v), (bx, by, bw, bh, area) in zip(cl, sl):
            cv2.drawMarker(out, (round(u), round(v)), green, cv2.MARKER_CROSS, 7, 1)
            cv2.rectangle(out, (int(bx), int(by)), (int(bx + bw - 1), int(by + bh - 1)),
                          green, 1)
            r = math.sqrt(4 * area / math.pi) / 2
            cv2.circle(out, (round(u * 16), round(v * 16)), round(r * 16), green, 1,
                       cv2.LINE_AA, 4)
        labelled = np.flatnonzero(~np.isnan(xyz[:, 0]))
        if len(labelled):
            k = labelled[(i // 10) % len(labelled)]
            x, y, z = xyz[k]
            u, v = cl[k]
            text = f"X {x:.2f} Y {y:.2f} Z {z:.2f} m"
            (tw, th), base = cv2.getTextSize(text, font, 0.4, 1)
            org = (min(max(round(u) + 6, 0), max(out.shape[1] - tw, 0)),
                   min(max(round(v) - 6, th), max(out.shape[0] - base, th)))
            cv2.putText(out, text, org, font, 0.4, green, 1, cv2.LINE_AA)
        results.append((cl, cr, xyz))
    return results


# --------------------------------------------------------------- side A: servolink

A1_SETS = {f"{cam}/{name}": value for cam in ("detect_left", "detect_right")
           for name, value in (("threshold.soft_weight", False), ("blobs.method", "labels"))}
LOGGED = ["detect_left/blobs.centroids", "detect_right/blobs.centroids", "localize.xyz"]


def servolink_run(frames, resolution, variant: str, log: bool = False):
    """Compile (untimed) and run the benchmark graph over the frames; returns (seconds
    of the steady-state run, None) or, logged and untimed, (None, detections per
    frame)."""
    sets = {"resolution": list(resolution)} | player_sets(frames)
    threads = None  # the graph's own threads: 2
    if variant == "A1":
        sets |= A1_SETS
        threads = 1
    elif variant == "A2t1":
        threads = 1
    model = compile_file(str(GRAPH), sets)
    sim = Simulator(model, threads=threads, log=LOGGED if log else None)
    gc.collect()
    if not log:
        # the steady state: first the ticks in which each parallel layer measures its
        # ways (concurrency.Layer), on the last frames, untimed; then every frame once
        warm = min(len(frames), 3 * Layer.PROBE)
        FramePlayer.CLIPS[sets["player.clip"]] = frames[-warm:] + frames
        sim.start()
        if sim.advance(warm) != warm:
            raise RuntimeError(f"{variant}: the warm-up ended early")
        t0 = time.perf_counter()
        ticks = sim.run(steps=len(frames) + 1)  # the player ends the run after the last pair
        elapsed = time.perf_counter() - t0
        FramePlayer.CLIPS[sets["player.clip"]] = frames
        sim.stop()
        if ticks != len(frames):
            raise RuntimeError(f"{variant}: ran {counted(ticks, 'tick')} for "
                               f"{counted(len(frames), 'frame')}")
        return elapsed, None
    ticks = sim.run(steps=len(frames) + 1)
    if ticks != len(frames):
        raise RuntimeError(f"{variant}: ran {counted(ticks, 'tick')} for "
                           f"{counted(len(frames), 'frame')}")
    rec = sim.recorded()
    cols = [rec[name][1] for name in LOGGED]
    return None, list(zip(*cols))


def handwritten_run(frames, scene, resolution, cv2_threads: int):
    cv2.setNumThreads(cv2_threads)
    gc.collect()
    t0 = time.perf_counter()
    results = handwritten(frames, scene, resolution)
    return time.perf_counter() - t0, results


# ------------------------------------------------------------------ detection check


def _pairing(ref, got):
    """For each reference row the nearest row of `got`, or None unless one-to-one."""
    ref, got = np.asarray(ref, float).reshape(-1, 2), np.asarray(got, float).reshape(-1, 2)
    if len(ref) != len(got):
        return None
    if not len(ref):
        return np.zeros(0, int)
    dist = np.linalg.norm(ref[:, None, :] - got[None, :, :], axis=2)
    nearest = dist.argmin(axis=1)
    return nearest if len(set(nearest.tolist())) == len(nearest) else None


def compare(ref, got, px_tol: float) -> dict:
    """Per frame: the same counts, each reference blob's nearest blob within px_tol
    (one-to-one), the same valid matches; the largest centroid and xyz differences."""
    worst_px = 0.0
    worst_xyz = 0.0  # |xyz - xyz_ref| / |xyz_ref|
    bad = []
    for i, ((rl, rr, rxyz), (gl, gr, gxyz)) in enumerate(zip(ref, got, strict=True)):
        pl, pr = _pairing(rl, gl), _pairing(rr, gr)
        if pl is None or pr is None:
            bad.append(f"frame {i}: blobs {len(rl)}/{len(rr)} vs {len(gl)}/{len(gr)}, "
                       f"or not one-to-one")
            continue
        for r, g, p in ((rl, gl, pl), (rr, gr, pr)):
            if len(r):
                dp = np.abs(np.asarray(r) - np.asarray(g)[p]).max()
                worst_px = max(worst_px, float(dp))
        rx, gx = np.asarray(rxyz), np.asarray(gxyz)[pl]
        if not np.array_equal(np.isnan(rx), np.isnan(gx)):
            bad.append(f"frame {i}: valid matches differ")
            continue
        fin = ~np.isnan(rx[:, 0])
        if fin.any():
            rel = np.linalg.norm(rx[fin] - gx[fin], axis=1) / np.linalg.norm(rx[fin], axis=1)
            worst_xyz = max(worst_xyz, float(rel.max()))
    counts = [len(r[0]) for r in ref]
    return {"ok": not bad and worst_px <= px_tol, "px": worst_px, "xyz": worst_xyz,
            "bad": bad, "counts": (min(counts), max(counts))}


def depth_error(detections, truth) -> float:
    """Largest |x - x_true| / x_true over the valid rows of all frames (each row against
    its nearest true ball)."""
    worst = 0.0
    for (_l, _r, xyz), centres in zip(detections, truth, strict=True):
        xyz = np.asarray(xyz)
        xyz = xyz[~np.isnan(xyz[:, 0])]
        if len(xyz) and len(centres):
            near = np.linalg.norm(xyz[:, None, :] - centres[None, :, :], axis=2).argmin(axis=1)
            rel = np.abs(xyz[:, 0] - centres[near, 0]) / centres[near, 0]
            worst = max(worst, float(rel.max()))
    return worst


def truth_error(detections, truth) -> float:
    """Largest |xyz - true centre| / true distance over the valid rows of all frames
    (each row against its nearest true ball)."""
    worst = 0.0
    for (_l, _r, xyz), centres in zip(detections, truth, strict=True):
        xyz = np.asarray(xyz)
        xyz = xyz[~np.isnan(xyz[:, 0])]
        if len(xyz) and len(centres):
            dist = np.linalg.norm(xyz[:, None, :] - centres[None, :, :], axis=2)
            near = dist.argmin(axis=1)
            rel = dist[np.arange(len(xyz)), near] / np.linalg.norm(centres[near], axis=1)
            worst = max(worst, float(rel.max()))
    return worst


# ----------------------------------------------------------------------------- run


def parallel_capacity(seconds: float = 0.3) -> float:
    """How much faster two threads of pure OpenCV work (GIL released) ran than one, now:
    about 2 on two idle cores, about 1 when other jobs hold the second core."""
    from concurrent.futures import ThreadPoolExecutor

    cv2.setNumThreads(1)
    image = np.random.default_rng(0).integers(0, 256, (480, 640, 3), np.uint8)

    def work(reps):
        for _ in range(reps):
            cv2.cvtColor(image, cv2.COLOR_BGR2HSV)

    t0 = time.perf_counter()
    work(20)
    reps = max(20, int(20 * seconds / 2 / (time.perf_counter() - t0)))
    with ThreadPoolExecutor(2) as pool:
        t0 = time.perf_counter()
        work(2 * reps)
        one = time.perf_counter() - t0
        t0 = time.perf_counter()
        for future in [pool.submit(work, reps) for _ in range(2)]:
            future.result()
        two = time.perf_counter() - t0
    cv2.setNumThreads(CV2_DEFAULT_THREADS)
    return one / two


def check_graph_mirrors_thesis() -> None:
    """The benchmark graph is the thesis graph with rig -> player and no file sinks."""
    def pairs(doc, drop, rename):
        out = set()
        for link in doc["links"]:
            src, dsts = (part.strip() for part in link.split("->"))
            src = rename.get(src.split(".")[0], src.split(".")[0]) + "." + src.split(".")[1]
            for dst in (d.strip() for d in dsts.split(",")):
                if src.split(".")[0] not in drop and dst.split(".")[0] not in drop:
                    out.add((src, dst))
        return out

    thesis, bench = yaml.safe_load(THESIS.read_text()), yaml.safe_load(GRAPH.read_text())
    sinks = {"video", "snapshot", "report"}
    problems = []
    if pairs(thesis, sinks, {"rig": "player"}) != pairs(bench, set(), {}):
        problems.append("links")
    kept = {k: v for k, v in thesis["blocks"].items() if k not in sinks | {"rig"}}
    mine = {k: v for k, v in bench["blocks"].items() if k != "player"}
    for spec in mine.values():  # the subsystem is the same file, from benchmarks/
        if "subsystem" in spec:
            spec["subsystem"] = spec["subsystem"].removeprefix("../graphs/")
    if kept != mine:
        problems.append("blocks")
    for key in ("rate", "threads", "parameters"):
        if thesis.get(key) != bench.get(key):
            problems.append(key)
    if problems:
        raise SystemExit(f"{GRAPH.name} no longer mirrors {THESIS.name}: "
                         f"{', '.join(problems)} differ")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="stereo pairs per resolution")
    ap.add_argument("--repeats", type=int, default=7, help="timed runs per side (default 7)")
    ap.add_argument("--resolutions", default=",".join(f"{w}x{h}" for w, h in RESOLUTIONS),
                    help="comma-separated WxH list (default: the four of the issue)")
    ap.add_argument("--no-cv2mt", action="store_true",
                    help="skip the information row B with OpenCV's default threads")
    args = ap.parse_args(argv)
    resolutions = [tuple(int(v) for v in r.split("x")) for r in args.resolutions.split(",")]
    check_graph_mirrors_thesis()
    scene = thesis_scene()
    load_start, capacity_start = os.getloadavg(), parallel_capacity()

    sides = ["B", "A1", "A2", "A2t1"] + ([] if args.no_cv2mt else ["B-cv2mt"])
    table = {}
    for res in resolutions:
        print(f"{res[0]}x{res[1]}: rendering {counted(args.frames, 'stereo pair')} ...",
              file=sys.stderr, flush=True)
        frames, truth = render_frames(scene, res, args.frames)

        def run(side, log=False, res=res, frames=frames):
            if side == "B":
                return handwritten_run(frames, scene, res, 1)
            if side == "B-cv2mt":
                return handwritten_run(frames, scene, res, CV2_DEFAULT_THREADS)
            cv2.setNumThreads(1)
            return servolink_run(frames, res, side, log=log)

        # untimed first runs: warm-up, and the detections to compare
        detections = {side: run(side, log=True)[1] for side in ("B", "A1", "A2", "A2t1")}
        if "B-cv2mt" in sides:
            run("B-cv2mt")
        checks = {"A1": compare(detections["B"], detections["A1"], 1e-9),
                  "A2": compare(detections["B"], detections["A2"], 0.5),
                  "A2t1": compare(detections["A2"], detections["A2t1"], 0.0)}
        errors = {side: truth_error(detections[side], truth) for side in ("B", "A2")}
        depth = {side: depth_error(detections[side], truth) for side in ("B", "A2")}
        times = {side: [] for side in sides}
        print(f"{res[0]}x{res[1]}: {args.repeats} interleaved repeats of {sides} ...",
              file=sys.stderr, flush=True)
        for r in range(args.repeats):
            order = sides[r % len(sides):] + sides[:r % len(sides)]  # rotate to cancel drift
            for side in order:
                times[side].append(run(side)[0])
        cv2.setNumThreads(CV2_DEFAULT_THREADS)
        table[res] = {"med": {s: statistics.median(t) for s, t in times.items()},
                      "checks": checks, "errors": errors, "depth": depth,
                      "n": len(frames)}
        del frames

    load_end, capacity_end = os.getloadavg(), parallel_capacity()
    print()
    print(f"thesis pipeline, both cameras through the overlay; "
          f"{counted(args.frames, 'stereo pair')} per resolution; medians of "
          f"{counted(args.repeats, 'interleaved run')}")
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, opencv {cv2.__version__}"
          f" (default threads {CV2_DEFAULT_THREADS}), {os.cpu_count()} cpus, load average "
          f"{load_start[0]:.1f} at start, {load_end[0]:.1f} at end; two threads of OpenCV "
          f"work ran {capacity_start:.2f}x / {capacity_end:.2f}x faster than one (start / end)")
    cols = " ".join(f"{s + ' fps':>11}" for s in sides)
    ms = " ".join(f"{s + ' ms':>10}" for s in sides)
    head = f"{'resolution':<10} {cols} {ms} {'A1/B-1':>7} {'B/A2':>6} {'A2t1/A2':>7}"
    print(head)
    print("-" * len(head))
    for res, row in table.items():
        med, n = row["med"], row["n"]
        fps = " ".join(f"{n / med[s]:>11.1f}" for s in sides)
        per = " ".join(f"{1e3 * med[s] / n:>10.2f}" for s in sides)
        ovh = 100 * (med["A1"] / med["B"] - 1)
        spd = med["B"] / med["A2"]
        scl = med["A2t1"] / med["A2"]
        print(f"{res[0]}x{res[1]:<{9 - len(str(res[0]))}} {fps} {per} {ovh:>+6.1f}% "
              f"{spd:>5.2f}x {scl:>6.2f}x")
    print()
    print("detections (untimed logged runs against B, per frame; xyz error against the "
          "rendered truth):")
    for res, row in table.items():
        c1, c2 = row["checks"]["A1"], row["checks"]["A2"]
        lo, hi = c1["counts"]
        err = row["errors"]
        print(f"  {res[0]}x{res[1]}: {lo}-{hi} blobs per left frame; "
              f"A1 {'same' if c1['ok'] else 'DIFFERENT'} (max {c1['px']:.0e} px, "
              f"xyz {c1['xyz']:.0e}); A2 {'same' if c2['ok'] else 'DIFFERENT'} "
              f"(max {c2['px']:.3f} px, xyz {100 * c2['xyz']:.2f} %); "
              f"max xyz error B {100 * err['B']:.2f} %, A2 {100 * err['A2']:.2f} %; "
              f"max depth error B {100 * row['depth']['B']:.3f} %, "
              f"A2 {100 * row['depth']['A2']:.3f} %; A2t1 "
              f"{'= A2' if row['checks']['A2t1']['ok'] else 'DIFFERENT from A2'}")
        for c in (c1, c2):
            for line in c["bad"][:3]:
                print(f"    {line}")
    print()
    failed = 0
    for res, row in table.items():
        med, checks = row["med"], row["checks"]
        name = f"{res[0]}x{res[1]}"
        ovh = 100 * (med["A1"] / med["B"] - 1)
        ok = ovh <= OVERHEAD_GOAL_PCT and checks["A1"]["ok"]
        failed += not ok
        print(f"goal: engine overhead at {name}: {ovh:+.1f} % (target <= "
              f"{OVERHEAD_GOAL_PCT:g} %, same detections: "
              f"{'yes' if checks['A1']['ok'] else 'NO'}): {'PASS' if ok else 'FAIL'}")
        spd = med["B"] / med["A2"]
        depth_ok = row["depth"]["A2"] <= row["depth"]["B"]
        ok = spd >= SPEEDUP_GOAL and checks["A2"]["ok"] and depth_ok
        failed += not ok
        print(f"goal: as shipped vs single-threaded hand-written at {name}: {spd:.2f}x "
              f"(target >= {SPEEDUP_GOAL:g}x, same detections: "
              f"{'yes' if checks['A2']['ok'] else 'NO'}, depth error no worse: "
              f"{'yes' if depth_ok else 'NO'}): {'PASS' if ok else 'FAIL'}")
        scl = med["A2t1"] / med["A2"]
        ok = scl >= SCALING_GOAL and checks["A2t1"]["ok"]
        failed += not ok
        print(f"goal: two branch threads vs one at {name}: {scl:.2f}x (target >= "
              f"{SCALING_GOAL:g}x): {'PASS' if ok else 'FAIL'}")
    print(f"{'all goals PASS' if not failed else f'{failed} goal(s) FAIL'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
