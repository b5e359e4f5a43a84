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
import os
import sys
import time

import numpy as np
import yaml
from servolink.runtime.api.testing import make_block

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import accuracy_study as acc  # noqa: E402
import calibration_study as cs  # noqa: E402

DETECTION = os.path.join(acc.REPO, "graphs", "subsystems", "color_detection.yaml")
ESTIMATORS = {"binary": ("mask",), "chroma": ("mask", "weight"), "unmixed": ("mask", "image")}


def detection_blocks() -> dict:
    """type and parameters of each block of the color_detection subsystem, its workspace
    parameters filled in: the benchmark detects exactly as the thesis graph does."""
    doc = yaml.safe_load(open(DETECTION))
    values = doc.get("parameters", {})
    fill = {f"${k}": v for k, v in values.items()}
    return {name: (spec["type"], {k: fill.get(v, v) if isinstance(v, str) else v
                                  for k, v in spec.get("params", {}).items()})
            for name, spec in doc["blocks"].items()}


def front():
    """The subsystem's blocks up to the blob analysis, started: image -> (mask, weight)."""
    spec = detection_blocks()
    convert, threshold, clean = (make_block(spec[n][0], **spec[n][1])
                                 for n in ("hsv", "threshold", "clean"))
    for block in (convert, threshold, clean):
        block.start()

    def masks(image):
        mask, weight = threshold.output(convert.output(image))
        return clean.output(mask), weight
    return masks


def blob_blocks() -> dict:
    """The subsystem's BlobAnalysis once per estimator (its centroids choice made by the
    ports connected), started."""
    kind, params = detection_blocks()["blobs"]
    params = {k: v for k, v in params.items() if k != "centroids"}
    blocks = {name: make_block(kind, connected=ports, **params)
              for name, ports in ESTIMATORS.items()}
    for block in blocks.values():
        block.start()
    return blocks


def detectors():
    """One view's centroids by each estimator."""
    masks, blobs = front(), blob_blocks()

    def detect(image):
        mask, weight = masks(image)
        return {"binary": blobs["binary"].output(mask, None)[1],
                "chroma": blobs["chroma"].output(mask, weight)[1],
                "unmixed": blobs["unmixed"].output(mask, None, image)[1]}
    return detect


def silhouette_u(rig, side, position):
    rot, centre = rig.camera(side)[:2]
    c = rot @ (np.asarray(position) - centre)
    z = c[2]
    ray = c[:2] / z * (z * z / (z * z - acc.RADIUS_M ** 2))
    return rig.camera_model(side).normalized_to_pixels(ray[None])[0, 0]


def run(placements=10, frames=2, seed=1, noise=2.0, imperfect=False):
    """{depth: {estimator: (rms u error per view, mean |disparity error|)}}, px."""
    detect = detectors()
    rng = np.random.default_rng(seed)
    extra = {k.split(".", 1)[1]: v for k, v in cs.RIG_SETS.items()} if imperfect else {}
    width, height = acc.RESOLUTIONS["320x240"]
    out = {}
    for x in acc.DEPTHS_M:
        errors = {name: [] for name in ESTIMATORS}
        for _ in range(placements):
            position = np.array([x, acc.HELD_Y_M, acc.HELD_Z_M]) \
                + rng.uniform(-acc.JITTER_M, acc.JITTER_M, 3)
            rig = make_block("SyntheticStereo", Ts=0.1, resolution=[width, height],
                             baseline_m=acc.BASELINE_M, hfov_deg=acc.HFOV_DEG,
                             background="clutter", noise_std=noise,
                             seed=int(rng.integers(1 << 30)),
                             objects=[{"color": "red", "radius_m": acc.RADIUS_M,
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


def timing(resolution=(320, 240), repeats=300):
    """Median seconds of one BlobAnalysis call per estimator on one view of the thesis
    graph's scene (its rig's balls, clutter and noise; the same mask, weight and image
    for all three, interleaved)."""
    thesis = yaml.safe_load(open(acc.THESIS))
    rig_params = thesis["blocks"]["rig"]["params"]
    rig = make_block("SyntheticStereo", Ts=0.1, resolution=list(resolution),
                     baseline_m=acc.BASELINE_M, hfov_deg=acc.HFOV_DEG,
                     background=rig_params["background"], noise_std=rig_params["noise_std"],
                     objects=[{"color": "red", "radius_m": acc.RADIUS_M,
                               "position_m": o["position_m"]} for o in rig_params["objects"]])
    rig.check()
    rig.start()
    image = rig.output()[0]
    mask, weight = front()(image)
    args = {"binary": (mask, None), "chroma": (mask, weight), "unmixed": (mask, None, image)}
    blocks = blob_blocks()
    times = {name: [] for name in ESTIMATORS}
    for _ in range(repeats):
        for name, block in blocks.items():
            t0 = time.perf_counter()
            block.output(*args[name])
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
