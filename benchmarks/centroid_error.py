"""Per-view centroid error of the colour detection's sub-pixel estimators, against truth.

The accuracy study's rig (SyntheticStereo, 320x240, 60 degree HFOV, clutter, noise 2 DN,
one red ball of R = 2 cm at the depth sweep's positions with a +-5 mm jitter) and, with
--imperfect, the calibration study's (right focal length 3 % longer, 1 degree yaw, 2 px
lower). Each view goes through graphs/subsystems/color_detection.yaml's operations
(ColorConvert, HSVThreshold, Morphology close + open, BlobAnalysis) three ways: binary
centroids, the chroma weight (HSVThreshold's soft weight, the thesis graph's estimator
before BlobAnalysis had an image input) and unmixed (BlobAnalysis's image input, what the
graph ships). The truth is the centre of the ball's silhouette, worked out from the camera,
not the image: the centre's ray scaled by z^2 / (z^2 - R^2) (the cone of rays tangent to
the sphere), through the camera matrix. Prints per depth the rms u error per view and the
mean |u_left - u_right| error (what a depth estimate sees), in pixels; and what each
estimator's BlobAnalysis call costs on the thesis scene (its five balls, `--resolution`),
the three timed interleaved in one process, medians and the ratio to binary.

    python benchmarks/centroid_error.py                 # ~5 s
    python benchmarks/centroid_error.py --imperfect --noise 0
    python benchmarks/centroid_error.py --timing-only --resolution 1920x1080
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from servolink.runtime.api.testing import make_block

DEPTHS_M = (0.15, 0.30, 0.45, 0.75, 1.00, 1.50, 2.33)
RADIUS_M = 0.02
ESTIMATORS = ("binary", "chroma", "unmixed")


def detectors():
    """One view's centroids by each estimator (the color_detection subsystem's blocks)."""
    convert = make_block("ColorConvert", conversion="BGR2HSV")
    threshold = make_block("HSVThreshold", hue=[[0, 10], [170, 180]], sat=[100, 255],
                           val=[70, 255], soft_weight=True)
    clean = make_block("Morphology", ops=["close", "open"], kernel=[3, 3], shape="rect")
    blobs = {"binary": make_block("BlobAnalysis", min_area=4, connected=("mask",)),
             "chroma": make_block("BlobAnalysis", min_area=4, connected=("mask", "weight")),
             "unmixed": make_block("BlobAnalysis", min_area=4, connected=("mask", "image"))}
    for block in (convert, threshold, clean, *blobs.values()):
        block.check()
        block.start()

    def detect(image):
        mask, weight = threshold.output(convert.output(image))
        mask = clean.output(mask)
        return {"binary": blobs["binary"].output(mask, None)[1],
                "chroma": blobs["chroma"].output(mask, weight)[1],
                "unmixed": blobs["unmixed"].output(mask, None, image)[1]}
    return detect


def silhouette_u(rig, side, position):
    rot, centre = rig.camera(side)[:2]
    c = rot @ (np.asarray(position) - centre)
    z = c[2]
    ray = c[:2] / z * (z * z / (z * z - RADIUS_M ** 2))
    return rig.camera_model(side).normalized_to_pixels(ray[None])[0, 0]


def run(placements=10, frames=2, seed=1, noise=2.0, imperfect=False):
    """{depth: {estimator: (rms u error per view, mean |disparity error|)}}, px."""
    detect = detectors()
    rng = np.random.default_rng(seed)
    extra = dict(focal_ratio_right=1.03, yaw_deg=1.0, vertical_offset_px=2.0) if imperfect \
        else {}
    out = {}
    for x in DEPTHS_M:
        errors = {name: [] for name in ESTIMATORS}
        for _ in range(placements):
            position = np.array([x, 0.01, 0.019]) + rng.uniform(-0.005, 0.005, 3)
            rig = make_block("SyntheticStereo", Ts=0.1, resolution=[320, 240],
                             baseline_m=0.0509, hfov_deg=60, background="clutter",
                             noise_std=noise, seed=int(rng.integers(1 << 30)),
                             objects=[{"color": "red", "radius_m": RADIUS_M,
                                       "position_m": position.tolist()}], **extra)
            rig.check()
            rig.start()
            truth = [silhouette_u(rig, side, position) for side in ("left", "right")]
            for frame in range(frames):
                rig._clock.tick = frame
                views = rig.output()[:2]
                found = [detect(view) for view in views]
                for name in ESTIMATORS:
                    if all(len(f[name]) == 1 for f in found):
                        errors[name].append([f[name][0, 0] - t for f, t in zip(found, truth)])
        out[x] = {}
        for name, e in errors.items():
            e = np.array(e)
            out[x][name] = (float(np.sqrt((e ** 2).mean())),
                            float(np.abs(e[:, 0] - e[:, 1]).mean()))
    return out


THESIS_BALLS_M = ([0.30, 0.08, 0.08], [0.45, -0.05, 0.019], [0.75, 0.08, -0.046],
                  [0.75, -0.05, -0.046], [2.33, 0.01, -0.046])  # the thesis graph's


def timing(resolution=(320, 240), repeats=300):
    """Median seconds of one BlobAnalysis call per estimator on one view of the thesis
    scene (the same mask, weight and image for all three, interleaved)."""
    rig = make_block("SyntheticStereo", Ts=0.1, resolution=list(resolution),
                     baseline_m=0.0509, hfov_deg=60, background="clutter", noise_std=2,
                     objects=[{"color": "red", "radius_m": RADIUS_M, "position_m": p}
                              for p in THESIS_BALLS_M])
    rig.check()
    rig.start()
    image = rig.output()[0]
    convert = make_block("ColorConvert", conversion="BGR2HSV")
    threshold = make_block("HSVThreshold", hue=[[0, 10], [170, 180]], sat=[100, 255],
                           val=[70, 255], soft_weight=True)
    clean = make_block("Morphology", ops=["close", "open"], kernel=[3, 3], shape="rect")
    for block in (convert, threshold, clean):
        block.start()
    mask, weight = threshold.output(convert.output(image))
    mask = clean.output(mask).copy()
    calls = {"binary": ((("mask",)), (mask, None)),
             "chroma": (("mask", "weight"), (mask, weight.copy())),
             "unmixed": (("mask", "image"), (mask, None, image))}
    blocks = {}
    for name, (ports, _args) in calls.items():
        blocks[name] = make_block("BlobAnalysis", min_area=4, connected=ports)
        blocks[name].start()
    times = {name: [] for name in calls}
    for _ in range(repeats):
        for name, (_ports, args) in calls.items():
            t0 = time.perf_counter()
            blocks[name].output(*args)
            times[name].append(time.perf_counter() - t0)
    return {name: float(np.median(t)) for name, t in times.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--placements", type=int, default=10)
    ap.add_argument("--frames", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--noise", type=float, default=2.0, help="sensor noise, DN")
    ap.add_argument("--imperfect", action="store_true", help="the calibration study's rig")
    ap.add_argument("--resolution", default="320x240", help="of the timing's view, WxH")
    ap.add_argument("--timing-only", action="store_true")
    args = ap.parse_args(argv)
    try:
        size = tuple(int(v) for v in args.resolution.lower().split("x"))
        assert len(size) == 2 and min(size) > 0
    except (ValueError, AssertionError):
        ap.error(f"--resolution {args.resolution!r}: give WxH, e.g. 640x480")
    cost = timing(size)
    print(f"BlobAnalysis per view, thesis scene at {size[0]}x{size[1]} (medians of 300 "
          "interleaved calls): " + ", ".join(f"{name} {1e6 * t:.0f} us ({t / cost['binary']:.1f}x)"
                                          for name, t in cost.items()))
    if args.timing_only:
        return 0
    table = run(args.placements, args.frames, args.seed, args.noise, args.imperfect)
    print("rms u error per view / mean |disparity error|, px "
          f"({'imperfect' if args.imperfect else 'ideal'} rig, noise {args.noise:g} DN, "
          f"{args.placements} placements x {args.frames} frames)")
    print("  X cm " + "".join(f"{name:>22}" for name in ESTIMATORS))
    for x, row in table.items():
        print(f"  {100 * x:4.0f} " + "".join(f"{rms:>13.4f} / {disp:.4f}"
                                           for rms, disp in row.values()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
