"""Calibration study: the thesis's error sources, measured (issue 16, item 5).

The thesis names its own error sources as the cameras' unequal focal lengths and their
mounting angle. This study builds that imperfect rig in SyntheticStereo (the right camera's
focal length 3 % longer, a 1 degree mounting yaw, its principal point 2 px lower) and
runs the thesis model (graphs/red_object_localization.yaml, through
benchmarks/accuracy_study.py's depth sweep: one red ball, X = 15 ... 233 cm, Y = 1 cm,
Z = 1.9 cm, jittered placements, clutter and noise) six ways:

  ideal         the parallel rig of today's accuracy study (no imperfection)
  uncalibrated  the imperfect rig, DisparityLocalization with baseline + field of view as
                today (epipolar_tol_px raised to 6 so that the 2 px offset and the 3 %
                focal ratio still let the blobs match; at the default 2 px the far ones do
                not)
  calibrated    the imperfect rig, DisparityLocalization with `calibration:` the stereo
                file a calibration of the same rig wrote: 80 chessboard views (9 x 6 inner
                corners, 25 mm squares) rendered through the rig's two cameras
                (SyntheticStereo.stereo_model(), blocks/sim/targets.py: noise 2 DN, blur
                0.8 px) at 640x480 (the same cameras scaled: calibrate at the sensor's full
                size), calibrated by servolink.runtime.app.calibrate.calibrate_stereo
                (plumb_bob, refine joint: calibrateCamera, then stereoCalibrate refining
                the intrinsics), the model scaled back to the rig's resolution -- or, when
                that module is not importable, by cv2.calibrateCamera +
                cv2.stereoCalibrate on the same corners directly (the output says which);
                the blobs' centroids are undistorted and rectified (the images are not)
  calibrated_rectified  the same file, but the IMAGES rectified: the thesis graph with
                StereoRectify (blocks/camera/stereo_rectify.py, alpha 0, bilinear, maps
                computed once) between the rig and the detectors, and DisparityLocalization
                with the file and `rectified_input: true` (rectified_graph writes that
                graph next to the results): both views resampled into one parallel camera
  ideal_shipped the ideal rig detected as the thesis graph ships (no --centroids): the
                accuracy study's own figures, the reference issue 16 names
  true_file     the imperfect rig, DisparityLocalization with the rig's true StereoModel
                (SyntheticStereo.stereo_model()) as the file: what is left without any
                calibration error (the control: calibrated minus true_file is the
                calibration's share, true_file minus ideal the imperfect rig's images')

    python benchmarks/calibration_study.py [--out out/calibration] [--placements N]
        [--frames F] [--views V] [--calib-resolution 640x480]
        [--resolutions 320x240,640x480] [--jobs J] [--quick] [--isolate | --phase]
        [--centroids unmixed|weighted|binary]

--isolate runs, instead, the ideal rig and each imperfection alone (and two controls of the
right view's sub-pixel sampling phase: a yaw of exactly 5 px, a 0.5 px vertical offset),
each with its true StereoModel as the file, seeds 1-3, and prints mean |depth error| with
the paired difference from ideal (benchmarks/README.md: which one makes the gap).
--phase runs the ideal and the imperfect rig (true file) at the depths whose disparity is
6.0, 6.1, ... 6.9 and 14.0 ... 14.9 px: the depth error against the disparity's
fractional part, the two views' relative sub-pixel phase.

Every variant detects with `--centroids` (default unmixed: the color_detection subsystem's
`centroids` parameter, set on both cameras; weighted is what the thesis graph ships),
so that the variants differ in the rig and the localisation only.

Writes calibration_study.csv (one row per variant, resolution and depth: mean / std / max
depth error in % of the true X, mean |y|, |z| error in mm, found %), calibration.csv
(the calibration's recovered values against the rig's truth), the stereo file(s)
stereo_<res>.yaml, rectified_<res>.yaml (calibrated_rectified's graph), and
calibration_study.png (depth error against depth, the variants; with matplotlib when
it is importable, otherwise drawn with OpenCV by plot_cv2).
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import accuracy_study as acc  # noqa: E402

FOCAL_RATIO = 1.03
YAW_DEG = 1.0
VERTICAL_OFFSET_PX = 2.0
UNCALIBRATED_TOL_PX = 6.0
RIG_SETS = {"rig.focal_ratio_right": FOCAL_RATIO, "rig.yaw_deg": YAW_DEG,
            "rig.vertical_offset_px": VERTICAL_OFFSET_PX}
VARIANTS = ("ideal", "uncalibrated", "calibrated", "calibrated_rectified", "true_file",
            "ideal_shipped")


def detection_sets(centroids: str) -> dict:
    """--set overrides that make both cameras' colour detection use `centroids`."""
    return {f"{camera}.centroids": centroids for camera in ("detect_left", "detect_right")}
BOARD = (9, 6, 0.025)
COLUMNS = ("variant", "resolution", "x_cm", "placements", "found_pct", "err_x_pct_mean",
           "err_x_pct_std", "err_x_pct_max", "err_x_mm_mean", "err_y_mm_mean",
           "err_z_mm_mean")
CAL_COLUMNS = ("resolution", "method", "views", "rms_px", "baseline_true_mm",
               "baseline_mm", "baseline_err_pct", "rotation_err_deg", "fx_left_err_pct",
               "fx_right_err_pct", "cy_right_err_px")


def imperfect_rig(resolution: str, rig_sets=None):
    """The SyntheticStereo block of the study's imperfect rig (for its cameras), or of the
    rig that `rig_sets` ("rig.<param>": value, as RIG_SETS) describes."""
    from servolink.runtime.api.testing import make_block
    w, h = acc.RESOLUTIONS[resolution]
    rig = {k.split(".", 1)[1]: v for k, v in (RIG_SETS if rig_sets is None
                                               else rig_sets).items()}
    block = make_block("SyntheticStereo", Ts=0.1, resolution=[w, h],
                       baseline_m=acc.BASELINE_M, hfov_deg=acc.HFOV_DEG, **rig)
    block.start()
    return block


def isolation_rigs(resolution="320x240"):
    """name -> rig sets of the one-at-a-time experiment: each of RIG_SETS alone, and two
    controls that keep or break the right view's sub-pixel sampling phase of the
    background: the yaw that turns the view by exactly 5 px (f tan(yaw) = 5) and a
    0.5 px vertical offset."""
    f = acc.focal_px(resolution)
    rigs = {k.split(".", 1)[1]: {k: v} for k, v in RIG_SETS.items()}
    rigs["yaw_deg_5px"] = {"rig.yaw_deg": math.degrees(math.atan(5.0 / f))}
    rigs["vertical_offset_px_0.5"] = {"rig.vertical_offset_px": 0.5}
    return rigs


def phase_depths(disparities_px, resolution="320x240"):
    """The depths (m) at which the ball's silhouette centroids are the given disparities
    apart: x with f b x / (x^2 - R^2) = d (accuracy_study's sphere disparity), so
    x = (f b + sqrt((f b)^2 + 4 d^2 R^2)) / (2 d)."""
    fb = acc.focal_px(resolution) * acc.BASELINE_M
    r = acc.RADIUS_M
    return tuple((fb + math.sqrt(fb * fb + 4 * d * d * r * r)) / (2 * d)
                 for d in disparities_px)


PHASE_DISPARITIES_PX = tuple(round(base + k / 10, 1) for base in (6.0, 14.0)
                             for k in range(10))  # about 2.2 m and 1 m, 0.1 px apart


def isolate(out, placements=30, frames=3, seeds=(1, 2, 3), jobs=1, resolution="320x240",
            rigs=None, depths=None, centroids="unmixed"):
    """The ideal rig and each of `rigs` (default: isolation_rigs() and all three) with
    its true StereoModel as the file (no calibration error), the same placements and
    seeds, at `depths` (default the depth sweep's). Returns (names, {(name, seed, x_cm):
    per-placement |depth error| % in placement order})."""
    os.makedirs(out, exist_ok=True)
    if rigs is None:
        rigs = isolation_rigs(resolution) | {"all": RIG_SETS}
    rigs = {"ideal": {}} | rigs
    errors = {}
    for name, rig in rigs.items():
        sets = dict(rig) | detection_sets(centroids)
        if rig:
            path = os.path.abspath(os.path.join(out, f"{name}_truth.yaml"))
            imperfect_rig(resolution, rig).stereo_model().write(path)
            sets["localize.calibration"] = path
        for seed in seeds:
            result = acc.run_study(os.path.join(out, f"{name}_seed{seed}"), placements,
                                   frames, resolutions=(resolution,), jobs=jobs, seed=seed,
                                   plots=False, experiments={"depth"}, sets=sets,
                                   depths=depths or acc.DEPTHS_M)
            for p in sorted(result["placements"], key=lambda p: p.index):
                key = (name, seed, round(p.config.position_m[0] * 100, 3))
                errors.setdefault(key, []).append(
                    abs(p.est_m[0] - p.true_m[0]) / p.true_m[0] * 100)
    return list(rigs), errors


def format_isolation(names, errors):
    """Per depth: the mean |depth error| % over every seed's placements, and for each rig
    its paired difference from ideal (same placements) +- its standard error and in how
    many seeds its mean is above ideal's."""
    seeds = sorted({s for _n, s, _x in errors})
    lines = ["One imperfection at a time, true file: mean |depth error| % (paired "
             "difference from ideal +- std error, seeds above ideal)",
             "  X cm  " + "  ".join(f"{n:>28}" for n in names)]
    for x in sorted({x for _n, _s, x in errors}):
        base = np.concatenate([errors["ideal", s, x] for s in seeds])
        cells = []
        for n in names:
            e = np.concatenate([errors[n, s, x] for s in seeds])
            d = e - base
            above = sum(np.mean(errors[n, s, x]) > np.mean(errors["ideal", s, x])
                        for s in seeds)
            cells.append(f"{e.mean():.3f}" if n == "ideal" else
                         f"{e.mean():.3f} ({d.mean():+.3f}+-"
                         f"{d.std(ddof=1) / math.sqrt(len(d)):.3f}, {above}/{len(seeds)})")
        lines.append(f"  {x:6.2f}  " + "  ".join(c.rjust(28) for c in cells))
    return "\n".join(lines)


def stereo_views(stereo, n: int, seed: int):
    """n (name, left image, right image) chessboard views, the whole board inside both
    images, rendered through the stereo model's cameras."""
    from servolink.blocks.sim import targets

    board = targets.board_chessboard(*BOARD)
    out = []
    poses = targets.calibration_poses(stereo.left, board, 6 * n, seed=seed)
    for rvec, tvec in poses:
        Rl, _ = cv2.Rodrigues(rvec)
        rr, _ = cv2.Rodrigues(stereo.R @ Rl)
        tr = stereo.R @ tvec + stereo.T
        right_px = targets.project(stereo.right, board.object_points(), rr, tr)
        outline = targets.project(stereo.right, board.outline(8), rr, tr)
        if not (targets.inside(stereo.right, right_px, 8).all()
                and targets.inside(stereo.right, outline, 2).all()):
            continue
        k = len(out)
        left, _ = targets.render_target_view(stereo.left, board, rvec, tvec, noise_std=2.0,
                                             seed=[seed, k, 0], blur_sigma_px=0.8)
        right, _ = targets.render_target_view(stereo.right, board, rr, tr, noise_std=2.0,
                                              seed=[seed, k, 1], blur_sigma_px=0.8)
        out.append((f"view{k:02d}", left, right))
        if len(out) == n:
            break
    if len(out) < n:
        raise RuntimeError(f"only {len(out)} of {n} views show the board in both cameras")
    return out


def scaled_pair(stereo, width, height):
    """The same pair at another resolution (CameraModel.scaled; R and T unchanged)."""
    from servolink.runtime.api.camera_model import StereoModel
    return StereoModel(stereo.left.scaled(width, height), stereo.right.scaled(width, height),
                       stereo.R, stereo.T)


def rectified_graph(path, calibration):
    """Write the thesis graph with StereoRectify on the rig's images to `path`: the rig's
    left and right go through `rectify` (the calibration file, alpha 0) to the detectors
    and the overlay, and DisparityLocalization takes the same file with rectified_input.
    Derived from accuracy_study's THESIS graph (the same blocks and names, so its --set
    overrides apply), subsystem paths made absolute for the new folder."""
    import yaml

    with open(acc.THESIS) as fh:
        graph = yaml.safe_load(fh)
    here = os.path.dirname(acc.THESIS)
    for spec in graph["blocks"].values():
        if "subsystem" in spec:
            spec["subsystem"] = os.path.join(here, spec["subsystem"])
    calibration = os.path.abspath(calibration)
    graph["blocks"]["rectify"] = {"type": "StereoRectify",
                                  "params": {"calibration": calibration}}
    graph["blocks"]["localize"]["params"] |= {"calibration": calibration,
                                              "rectified_input": True}
    links = []
    for link in graph["links"]:
        for side in ("left", "right"):
            if link.startswith(f"rig.{side} ->"):
                links.append(f"rig.{side} -> rectify.{side}")
                link = link.replace(f"rig.{side} ->", f"rectify.{side} ->", 1)
        links.append(link)
    graph["links"] = links
    with open(path, "w") as fh:
        yaml.safe_dump(graph, fh, sort_keys=False)
    return path


def calibrate(views, size):
    """(StereoModel, method, rms) from the rendered views: the plumb_bob distortion model
    (the rig has none; calibration is not told), refine joint (intrinsics refined in the
    stereo step)."""
    try:
        from servolink.runtime.app.calibrate import calibrate_stereo
    except ImportError:
        calibrate_stereo = None
    if calibrate_stereo is not None:
        model, report = calibrate_stereo([(n, left) for n, left, _r in views],
                                         [(n, r) for n, _l, r in views],
                                         f"chessboard:{BOARD[0]}x{BOARD[1]}:{BOARD[2]}",
                                         distortion="plumb_bob", refine="joint")
        rms = getattr(report, "rms", math.nan)
        return model, "servolink calibrate_stereo (joint)", float(rms)
    return _opencv_calibrate(views, size)


def _opencv_calibrate(views, size):
    from servolink.blocks.sim import targets
    from servolink.runtime.api.camera_model import CameraModel, StereoModel

    board = targets.board_chessboard(*BOARD)
    obj = board.object_points().astype(np.float32)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    objs, lefts, rights = [], [], []
    for _n, left, right in views:
        found = []
        for img in (left, right):
            gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            ok, c = cv2.findChessboardCorners(gray, board.pattern_size)
            if ok:
                c = cv2.cornerSubPix(gray, c, (5, 5), (-1, -1), crit)
            found.append(c if ok else None)
        if found[0] is not None and found[1] is not None:
            objs.append(obj)
            lefts.append(found[0])
            rights.append(found[1])
    _r1, K1, D1, _, _ = cv2.calibrateCamera(objs, lefts, size, None, None)
    _r2, K2, D2, _, _ = cv2.calibrateCamera(objs, rights, size, None, None)
    rms, K1, D1, K2, D2, R, T, _E, _F = cv2.stereoCalibrate(
        objs, lefts, rights, K1, D1, K2, D2, size, flags=cv2.CALIB_USE_INTRINSIC_GUESS)

    def cam(K, D, name):
        return CameraModel(size[0], size[1], K[0, 0], K[1, 1], K[0, 2], K[1, 2],
                           dist=tuple(np.ravel(D)[:5]), name=name)

    return (StereoModel(cam(K1, D1, "left"), cam(K2, D2, "right"), R, T.ravel()),
            "cv2.calibrateCamera + cv2.stereoCalibrate", float(rms))


def calibration_row(resolution, method, n, rms, model, truth):
    dR = model.R @ truth.R.T
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(dR) - 1) / 2))))
    return {"resolution": resolution, "method": method, "views": n, "rms_px": rms,
            "baseline_true_mm": truth.baseline * 1000, "baseline_mm": model.baseline * 1000,
            "baseline_err_pct": (model.baseline / truth.baseline - 1) * 100,
            "rotation_err_deg": angle,
            "fx_left_err_pct": (model.left.fx / truth.left.fx - 1) * 100,
            "fx_right_err_pct": (model.right.fx / truth.right.fx - 1) * 100,
            "cy_right_err_px": model.right.cy - truth.right.cy}


def run(out, placements=30, frames=3, views=80, resolutions=("320x240",), jobs=1, seed=1,
        plots=True, progress=None, calib_resolution="640x480", centroids="unmixed"):
    os.makedirs(out, exist_ok=True)
    rows, cal_rows = [], []
    cw, ch = acc.RESOLUTIONS[calib_resolution]
    for res in resolutions:
        size = acc.RESOLUTIONS[res]
        truth = imperfect_rig(res).stereo_model()
        # the views are taken at calib_resolution (the same cameras, scaled), the model
        # scaled back to the rig's resolution: calibrate at the sensor's full size
        seen = scaled_pair(truth, cw, ch)
        vs = stereo_views(seen, views, seed)
        model, method, rms = calibrate(vs, (cw, ch))
        model = scaled_pair(model, *size)
        path = os.path.join(out, f"stereo_{res}.yaml")
        model.write(path)
        true_path = os.path.join(out, f"stereo_{res}_truth.yaml")
        truth.write(true_path)
        cal_rows.append(calibration_row(res, f"{method} at {calib_resolution}", len(vs), rms,
                                        model, truth))
        sets = {"ideal": {},
                "uncalibrated": RIG_SETS | {"localize.epipolar_tol_px": UNCALIBRATED_TOL_PX},
                "calibrated": RIG_SETS | {"localize.calibration": os.path.abspath(path)},
                "calibrated_rectified": RIG_SETS,
                "true_file": RIG_SETS | {"localize.calibration": os.path.abspath(true_path)}}
        graphs = {"calibrated_rectified": rectified_graph(
            os.path.join(out, f"rectified_{res}.yaml"), path)}
        sets["ideal_shipped"] = {}  # the accuracy study of the graph as it ships
        for variant in VARIANTS:
            detection = {} if variant == "ideal_shipped" else detection_sets(centroids)
            result = acc.run_study(os.path.join(out, f"{variant}_{res}"), placements, frames,
                                   resolutions=(res,), jobs=jobs, seed=seed, plots=False,
                                   progress=progress, experiments={"depth"},
                                   sets=sets[variant] | detection,
                                   graph=graphs.get(variant, acc.THESIS))
            for r in result["figures"]["fig4_6_depth"]:
                rows.append({"variant": variant, "resolution": res, "x_cm": r["x_cm"],
                             "placements": r["placements"], "found_pct": r["found_pct"],
                             **{k: r[k] for k in COLUMNS[5:]}})
    _write(os.path.join(out, "calibration_study.csv"), COLUMNS, rows)
    _write(os.path.join(out, "calibration.csv"), CAL_COLUMNS, cal_rows)
    written = []
    if plots:
        try:
            written.append(_plot(out, rows, resolutions))
        except ImportError:  # no matplotlib: the same plot drawn with OpenCV
            written.append(plot_cv2(os.path.join(out, "calibration_study.png"), rows,
                                    resolutions))
    return rows, cal_rows, written


def _write(path, columns, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow([f"{r[c]:.6g}" if isinstance(r[c], float) else r[c] for c in columns])


def _plot(out, rows, resolutions):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(resolutions), figsize=(6 * len(resolutions), 4.2),
                             squeeze=False)
    for ax, res in zip(axes[0], resolutions):
        for variant, style in zip(VARIANTS, ("k--o", "r-s", "b-^", "m-D", "g:v", "c--x")):
            sel = [r for r in rows if r["variant"] == variant and r["resolution"] == res]
            ax.errorbar([r["x_cm"] for r in sel], [r["err_x_pct_mean"] for r in sel],
                        yerr=[r["err_x_pct_std"] for r in sel], fmt=style, capsize=3,
                        label=variant)
        ax.set(xscale="log", yscale="log", xlabel="true depth X (cm)",
               ylabel="mean |depth error| (% of X)",
               title=f"{res}: focal lengths 3 % apart, 1 deg yaw, 2 px offset")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    path = os.path.join(out, "calibration_study.png")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


class _LogAxes:
    """Data (x, y) -> pixel (u, v) on log-log axes spanning the box left..right,
    top..bottom (y grows upward)."""

    def __init__(self, x_lo, x_hi, y_lo, y_hi, left, right, top, bottom):
        self.lx, self.ly = math.log10(x_lo), math.log10(y_lo)
        self.sx = (right - left) / (math.log10(x_hi) - self.lx)
        self.sy = (bottom - top) / (math.log10(y_hi) - self.ly)
        self.left, self.bottom, self.y_lo = left, bottom, y_lo

    def __call__(self, x, y):
        return (int(round(self.left + (math.log10(x) - self.lx) * self.sx)),
                int(round(self.bottom - (math.log10(max(y, self.y_lo)) - self.ly) * self.sy)))


_CV_STYLE = {"ideal": (0, 0, 0), "uncalibrated": (40, 40, 210), "calibrated": (200, 90, 20),
             "calibrated_rectified": (160, 40, 160),
             "true_file": (60, 160, 60), "ideal_shipped": (128, 128, 128)}


def plot_cv2(path, rows, resolutions, width=720, height=480):
    """The study's plot drawn with OpenCV alone (matplotlib not needed): per resolution a
    panel, mean |depth error| (% of X) against the true depth X (cm), both axes
    logarithmic, one line per variant with its std as a vertical bar, decade grid lines,
    tick labels, a title and a legend (cv2.line, cv2.circle, cv2.putText). Returns path."""
    font = cv2.FONT_HERSHEY_SIMPLEX
    panels = []
    for res in resolutions:
        img = np.full((height, width, 3), 255, np.uint8)
        sel = {v: sorted((r for r in rows if r["variant"] == v and r["resolution"] == res
                          and r["err_x_pct_mean"] > 0), key=lambda r: r["x_cm"])
               for v in VARIANTS}
        ys = [r["err_x_pct_mean"] for v in VARIANTS for r in sel[v]]
        xs = [r["x_cm"] for v in VARIANTS for r in sel[v]]
        if not ys:
            ys, xs = [0.01, 10.0], [15.0, 233.0]
        y_lo = 10.0 ** math.floor(math.log10(min(ys)))
        y_hi = 10.0 ** math.ceil(math.log10(max(r["err_x_pct_mean"] + r["err_x_pct_std"]
                                               for v in VARIANTS for r in sel[v])
                                           if any(sel.values()) else max(ys)))
        x_lo, x_hi = 10.0, max(xs) * 1.3
        left, right, top, bottom = 78, width - 20, 40, height - 60

        to_px = _LogAxes(x_lo, x_hi, y_lo, y_hi, left, right, top, bottom)

        grey = (215, 215, 215)
        dec = x_lo
        while dec <= x_hi * 1.0001:  # vertical grid: 1, 2, 5 per decade
            for m in (1, 2, 5):
                x = dec * m
                if x_lo <= x <= x_hi * 1.0001:
                    u = to_px(x, y_lo)[0]
                    cv2.line(img, (u, top), (u, bottom), grey if m > 1 else (170, 170, 170))
                    label = f"{x:g}"
                    cv2.putText(img, label, (u - 4 * len(label), bottom + 18), font, 0.42,
                                (0, 0, 0), 1, cv2.LINE_AA)
            dec *= 10
        dec = y_lo
        while dec <= y_hi * 1.0001:
            for m in (1, 2, 5):
                y = dec * m
                if y_lo <= y <= y_hi * 1.0001:
                    v = to_px(x_lo, y)[1]
                    cv2.line(img, (left, v), (right, v), grey if m > 1 else (170, 170, 170))
                    if m == 1:
                        cv2.putText(img, f"{y:g}", (8, v + 5), font, 0.42, (0, 0, 0), 1,
                                    cv2.LINE_AA)
            dec *= 10
        cv2.rectangle(img, (left, top), (right, bottom), (0, 0, 0), 1)
        cv2.putText(img, "true depth X (cm)", ((left + right) // 2 - 70, height - 22), font,
                    0.5, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, "mean |depth error| (% of X)", (8, 24), font, 0.5, (0, 0, 0), 1,
                    cv2.LINE_AA)
        cv2.putText(img, f"{res}: focal lengths 3 % apart, 1 deg yaw, 2 px offset",
                    (left + 150, 24), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        for k, v in enumerate(VARIANTS):
            colour = _CV_STYLE[v]
            pts = [to_px(r["x_cm"], r["err_x_pct_mean"]) for r in sel[v]]
            for r, pt in zip(sel[v], pts):
                lo = to_px(r["x_cm"], max(r["err_x_pct_mean"] - r["err_x_pct_std"], y_lo))
                hi = to_px(r["x_cm"], r["err_x_pct_mean"] + r["err_x_pct_std"])
                cv2.line(img, (pt[0], lo[1]), (pt[0], hi[1]), colour, 1, cv2.LINE_AA)
                cv2.circle(img, pt, 4, colour, -1, cv2.LINE_AA)
            if len(pts) > 1:
                cv2.polylines(img, [np.array(pts, np.int32)], False, colour, 2, cv2.LINE_AA)
            ly = top + 22 + 20 * k  # the legend, upper left
            cv2.line(img, (left + 12, ly - 4), (left + 40, ly - 4), colour, 2, cv2.LINE_AA)
            cv2.putText(img, v, (left + 48, ly), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        panels.append(img)
    out = np.hstack(panels) if panels else np.full((height, width, 3), 255, np.uint8)
    if not cv2.imwrite(path, out):
        raise OSError(f"cannot write {path}")
    return path


def format_table(rows, cal_rows):
    lines = ["Calibration (rendered chessboard views vs the rig's truth):"]
    for c in cal_rows:
        lines.append(f"  {c['resolution']}: {c['method']}, {c['views']} views, RMS "
                     f"{c['rms_px']:.3f} px; baseline {c['baseline_mm']:.3f} mm (true "
                     f"{c['baseline_true_mm']:.3f}, {c['baseline_err_pct']:+.3f} %), rotation "
                     f"error {c['rotation_err_deg']:.4f} deg, fx left {c['fx_left_err_pct']:+.3f}"
                     f" %, fx right {c['fx_right_err_pct']:+.3f} %, cy right "
                     f"{c['cy_right_err_px']:+.3f} px")
    lines.append("")
    lines.append("Depth error, mean / std / max % of true X (found %):")
    by = {}
    for r in rows:
        by.setdefault((r["resolution"], r["x_cm"]), {})[r["variant"]] = r
    lines.append("  res      X cm   " + "   ".join(f"{v:>26}" for v in VARIANTS))
    for (res, x), d in sorted(by.items(), key=lambda kv: (kv[0][0], kv[0][1])):
        cells = []
        for v in VARIANTS:
            r = d.get(v)
            cells.append("n/a".rjust(26) if r is None else
                         f"{r['err_x_pct_mean']:.3f}/{r['err_x_pct_std']:.3f}/"
                         f"{r['err_x_pct_max']:.3f} ({r['found_pct']:.0f})".rjust(26))
        lines.append(f"  {res}  {x:6g}   " + "   ".join(cells))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join("out", "calibration"), help="output folder")
    ap.add_argument("--placements", type=int, default=30)
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--views", type=int, default=80,
                    help="calibration views (default 80: at 40 the focal lengths come out "
                         "0.02 %% long, which is the depth error at 15 cm)")
    ap.add_argument("--calib-resolution", default="640x480",
                    help="resolution the calibration views are taken at (default 640x480)")
    ap.add_argument("--resolutions", default="320x240")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="5 placements, 2 frames")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--isolate", action="store_true",
                    help="instead: each imperfection alone with its true file, against "
                         "ideal, seeds 1-3 (the first resolution)")
    from servolink.runtime.api import registry
    centroids = registry.get("BlobAnalysis").params["centroids"].choices
    ap.add_argument("--centroids", choices=[c for c in centroids if c != "auto"],
                    default="unmixed",
                    help="the colour detection's sub-pixel centroids in every variant")
    ap.add_argument("--phase", action="store_true",
                    help="instead: ideal and the imperfect rig (true file) at the depths of "
                         "disparities 6.0-6.9 and 14.0-14.9 px, seed --seed")
    args = ap.parse_args(argv)
    resolutions = tuple(s.strip() for s in args.resolutions.split(",") if s.strip())
    for r in resolutions:
        if r not in acc.RESOLUTIONS:
            ap.error(f"unknown resolution {r!r}; one of {', '.join(acc.RESOLUTIONS)}")
    placements, frames, views = args.placements, args.frames, args.views
    if args.quick:
        placements, frames = 5, 2
    start = time.perf_counter()
    if args.isolate or args.phase:
        phase = {"rigs": {"all": RIG_SETS}, "seeds": (args.seed,),
                 "depths": phase_depths(PHASE_DISPARITIES_PX, resolutions[0])}
        names, errors = isolate(args.out, placements, frames, jobs=args.jobs,
                                resolution=resolutions[0], centroids=args.centroids,
                                **(phase if args.phase else {}))
        print(format_isolation(names, errors))
        if args.phase:
            print("disparities (px) of those depths, nearest first: "
                  + ", ".join(f"{d:.1f}" for d in sorted(PHASE_DISPARITIES_PX, reverse=True)))
        print(f"\n{time.perf_counter() - start:.0f} s")
        return 0
    rows, cal_rows, written = run(args.out, placements, frames, views, resolutions,
                                  args.jobs, args.seed, plots=not args.no_plots,
                                  calib_resolution=args.calib_resolution,
                                  centroids=args.centroids)
    print(format_table(rows, cal_rows))
    print(f"\n{time.perf_counter() - start:.0f} s; CSV files in {args.out}/"
          + (f"; plot {os.path.basename(written[0])}" if written else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
