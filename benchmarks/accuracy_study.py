"""Accuracy study: the thesis's Chapter 4 experiments, in simulation.

Runs the thesis model (graphs/red_object_localization.yaml: SyntheticStereo with clutter
and sensor noise, the two colour-detection subsystems, DisparityLocalization) with ONE red
ball per run, at each test position of the thesis plus a small random jitter per
placement, and a different rig seed per placement (so the clutter and the noise differ).
Each placement runs a few frames; its estimate is the mean over the frames that found
the ball. Per test position the error statistics are taken over the placements.

    python benchmarks/accuracy_study.py --out out/study [--placements N] [--frames F]
                                        [--quick] [--jobs J] [--resolutions 320x240,...]

Experiments (each at every resolution; b = 5.09 cm and 60 degree HFOV unless swept):

  fig4_6_depth       X = 15, 30, 45, 75, 233 cm (the thesis) and 100, 150 cm,
                     Y = 1 cm, Z = 1.9 cm held
  fig4_10_horizontal Y = -5, 1, 8 cm, X = 50 cm, Z = 1.9 cm held
  fig4_14_vertical   Z = -4.6, 1.9, 8 cm, X = 50 cm, Y = 1 cm held
  fig4_15_disparity  disparity against depth for b = 2.5, 5.09, 7.5, 10, 15 cm
                     (X as the depth sweep, Y = 1 cm, Z = 1.9 cm)
  fig4_16_baseline   the X = 233 cm estimate against b (the same runs' 233 cm rows)

The thesis does not state the held coordinates. Y = 1 cm and Z = 1.9 cm are the middle
values of its own Y and Z sweeps (and Z = 1.9 cm keeps the 15 cm ball, 37 px in radius at
320x240, inside the frame; Z = -4.6 cm would clip it at the bottom edge); X = 50 cm for the
Y and Z sweeps sits inside its 30-75 cm test range, where every offset stays in view.

Errors, per placement and axis a: err_a_mm = est_a - true_a (mean estimate over the
frames), err_a_pct = |est_a - true_a| / |true_a| * 100 (the thesis's figure of merit:
percent of the true coordinate, for y and z too). The tables give, over the placements,
the mean, the std and the max of err_a_pct, and the mean, std and max of |err_a_mm|.

Targets (from the issue), at 320x240, b = 5.09 cm: mean depth error <= 1 % at every depth
of the depth sweep; mean y error <= 2 % at every Y of the horizontal sweep, mean z error
<= 2 % at every Z of the vertical sweep; every placement found.

Writes out/<name>.csv for each figure, placements.csv (every placement), targets.csv,
and <name>.png plots when matplotlib is installed (pip install -e ".[study]").
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import io
import math
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
THESIS = os.path.join(REPO, "graphs", "red_object_localization.yaml")

RESOLUTIONS = {"320x240": (320, 240), "640x480": (640, 480)}
BASELINE_M = 0.0509
HFOV_DEG = 60.0
RADIUS_M = 0.02
DEPTHS_M = (0.15, 0.30, 0.45, 0.75, 1.00, 1.50, 2.33)
THESIS_DEPTHS_M = (0.15, 0.30, 0.45, 0.75, 2.33)
HORIZONTAL_M = (-0.05, 0.01, 0.08)
VERTICAL_M = (-0.046, 0.019, 0.08)
BASELINES_M = (0.025, 0.0509, 0.075, 0.10, 0.15)
HELD_Y_M = 0.01        # the depth and vertical sweeps
HELD_Z_M = 0.019       # the depth and horizontal sweeps
HELD_X_M = 0.50        # the horizontal and vertical sweeps
FAR_X_M = 2.33         # Fig. 4.16
JITTER_M = 0.005       # uniform +-5 mm per axis and placement
DEPTH_TARGET_PCT = 1.0
LATERAL_TARGET_PCT = 2.0
TARGET_RESOLUTION = "320x240"

FIGURES = ("fig4_6_depth", "fig4_10_horizontal", "fig4_14_vertical",
           "fig4_15_disparity", "fig4_16_baseline")
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Config:
    """One test position of one experiment: the nominal ball centre and the rig."""
    experiment: str          # depth, horizontal, vertical, baseline
    resolution: str          # key of RESOLUTIONS
    baseline_m: float
    position_m: tuple[float, float, float]

    @property
    def key(self):
        return (self.experiment, self.resolution, self.baseline_m, self.position_m)


@dataclass
class Placement:
    config: Config
    index: int
    seed: int
    true_m: tuple[float, float, float]
    frames: int
    found: int = 0
    est_m: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    disparity_px: float = math.nan
    sets: dict = field(default_factory=dict)    # extra --set overrides (ablations)
    extra: dict = field(default_factory=dict)
    graph: str = THESIS                         # or a variant of it with the same blocks


def focal_px(resolution: str) -> float:
    width = RESOLUTIONS[resolution][0]
    return (width / 2) / math.tan(math.radians(HFOV_DEG) / 2)


def in_full_view(resolution: str, baseline_m: float, position_m) -> bool:
    """The ball's silhouette lies wholly inside both images (a clipped one biases its
    centroid). The silhouette's half-extent is f R / sqrt(x^2 - R^2) on the axis, a
    little more off it (the ellipse stretches radially): 10 % and 1 px of margin."""
    width, height = RESOLUTIONS[resolution]
    f = focal_px(resolution)
    x, y, z = position_m
    if x <= RADIUS_M:
        return False
    r = 1.1 * f * RADIUS_M / math.sqrt(x * x - RADIUS_M * RADIUS_M) + 1.0
    cx, cy = (width - 1) / 2, (height - 1) / 2
    v = cy - f * z / x
    for y_c in (baseline_m / 2, -baseline_m / 2):
        u = cx - f * (y - y_c) / x
        if u - r < 0 or u + r > width - 1 or v - r < 0 or v + r > height - 1:
            return False
    return True


def configs(resolutions, depths=DEPTHS_M) -> list[Config]:
    out = []
    for res in resolutions:
        out += [Config("depth", res, BASELINE_M, (x, HELD_Y_M, HELD_Z_M)) for x in depths]
        out += [Config("horizontal", res, BASELINE_M, (HELD_X_M, y, HELD_Z_M))
                for y in HORIZONTAL_M]
        out += [Config("vertical", res, BASELINE_M, (HELD_X_M, HELD_Y_M, z))
                for z in VERTICAL_M]
        out += [Config("baseline", res, b, (x, HELD_Y_M, HELD_Z_M))
                for b in BASELINES_M if b != BASELINE_M for x in DEPTHS_M]
    return out


def make_placements(config: Config, n: int, frames: int, seed: int,
                    sets: dict | None = None, graph: str = THESIS) -> list[Placement]:
    """n jittered placements of one configuration, reproducible from `seed`. The rig seed
    (clutter and noise) and the jitter depend on the placement index only, so every
    configuration sees the same n backgrounds."""
    out = []
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        jitter = rng.uniform(-JITTER_M, JITTER_M, size=3)
        true = tuple(float(p + j) for p, j in zip(config.position_m, jitter))
        out.append(Placement(config, i, seed * 100003 + i, true, frames,
                             sets=dict(sets or {}), graph=graph))
    return out


def sets_for(placement: Placement, scratch: str) -> dict:
    """--set overrides for one run: one ball, the rig, and the sinks silenced into a
    scratch folder (the PNG snapshot only once per run)."""
    c = placement.config
    return {
        "rig.objects": [{"color": "red", "radius_m": RADIUS_M,
                         "position_m": list(placement.true_m)}],
        "resolution": list(RESOLUTIONS[c.resolution]),
        "baseline_m": c.baseline_m,
        "hfov_deg": HFOV_DEG,
        "radius_m": RADIUS_M,
        "rig.seed": placement.seed,
        "video.file": os.path.join(scratch, "study.mp4"),
        "snapshot.folder": scratch,
        "snapshot.every": 1_000_000,
        "report.csv": os.path.join(scratch, "study.csv"),
        "report.quiet": True,
    } | placement.sets


def estimate(xyz_frames, disparity_frames, truth_frames, gate_ratio=0.25):
    """Per frame, the valid row nearest the true centre (within gate_ratio of its range,
    as LocalizationReport pairs them); returns (found, mean xyz, mean disparity)."""
    picked, disparities = [], []
    for xyz, disp, truth in zip(xyz_frames, disparity_frames, truth_frames):
        xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
        true = np.asarray(truth, dtype=float).reshape(-1, 3)[0]
        ok = np.all(np.isfinite(xyz), axis=1)
        if not ok.any():
            continue
        dist = np.where(ok, np.linalg.norm(np.where(ok[:, None], xyz, 0) - true, axis=1),
                        np.inf)
        j = int(np.argmin(dist))
        if dist[j] <= gate_ratio * np.linalg.norm(true):
            picked.append(xyz[j])
            disparities.append(float(np.asarray(disp, dtype=float).reshape(-1)[j]))
    if not picked:
        return 0, (math.nan,) * 3, math.nan
    mean = np.mean(picked, axis=0)
    return len(picked), tuple(float(v) for v in mean), float(np.mean(disparities))


def run_placement(placement: Placement, threads: int = 1) -> Placement:
    from servolink.runtime.run.scheduler import Simulator
    from servolink.runtime.build.compiler import compile_file

    notices = io.StringIO()  # the sinks' "wrote ..." lines; warnings are passed on
    with tempfile.TemporaryDirectory(prefix="servolink-study-") as scratch, \
            contextlib.redirect_stderr(notices):
        model = compile_file(placement.graph, sets_for(placement, scratch))
        sim = Simulator(model, threads=threads,
                        log=["localize.xyz", "localize.disparity", "rig.truth"])
        sim.run(steps=placement.frames)
        rec = sim.recorded()
        found, est, disp = estimate(rec["localize.xyz"][1], rec["localize.disparity"][1],
                                    rec["rig.truth"][1])
        rows = sim.model.by_path["report"].block.rows()
    for line in notices.getvalue().splitlines():
        if "warning" in line:
            print(line, file=sys.stderr)
    placement.found, placement.est_m, placement.disparity_px = found, est, disp
    if rows:  # the graph's own report, for cross-checks
        placement.extra = {"report_found": rows[0]["found"],
                           "report_est_m": (rows[0]["est_x_m"], rows[0]["est_y_m"],
                                            rows[0]["est_z_m"])}
    return placement


def _run_one(placement):
    return run_placement(placement)


def run_all(placements: list[Placement], jobs: int, progress=None) -> list[Placement]:
    """Run every placement, in `jobs` processes (each simulator single-threaded)."""
    done = []
    if jobs <= 1:
        for i, p in enumerate(placements):
            done.append(run_placement(p))
            if progress:
                progress(i + 1, len(placements))
        return done
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for i, p in enumerate(pool.map(_run_one, placements, chunksize=4)):
            done.append(p)
            if progress:
                progress(i + 1, len(placements))
    return done


# -- statistics ----------------------------------------------------------------------------
def _stats(values):
    values = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if values.size == 0:
        return math.nan, math.nan, math.nan
    return float(values.mean()), float(values.std()), float(values.max())


def summarize(placements: list[Placement]) -> dict[tuple, dict]:
    """Config key -> one table row of error statistics over its placements."""
    groups: dict[tuple, list[Placement]] = {}
    for p in placements:
        groups.setdefault(p.config.key, []).append(p)
    table = {}
    for key, group in groups.items():
        c = group[0].config
        f = focal_px(c.resolution)
        nominal_x = c.position_m[0]
        row = {"experiment": c.experiment, "resolution": c.resolution,
               "baseline_cm": round(c.baseline_m * 100, 3),
               "x_cm": round(c.position_m[0] * 100, 3), "y_cm": round(c.position_m[1] * 100, 3),
               "z_cm": round(c.position_m[2] * 100, 3),
               "placements": len(group), "frames": group[0].frames,
               "found_pct": 100.0 * sum(p.found for p in group) / sum(p.frames for p in group),
               "placements_found": sum(p.found > 0 for p in group),
               "in_full_view": in_full_view(c.resolution, c.baseline_m, c.position_m)}
        for a, axis in enumerate(AXES):
            true = np.array([p.true_m[a] for p in group])
            est = np.array([p.est_m[a] for p in group])
            err_mm = (est - true) * 1000
            row[f"mean_true_{axis}_m"] = float(true.mean())
            row[f"mean_est_{axis}_m"] = _stats(est)[0]
            pct = np.abs(est - true) / np.abs(true) * 100
            row[f"err_{axis}_pct_mean"], row[f"err_{axis}_pct_std"], \
                row[f"err_{axis}_pct_max"] = _stats(pct)
            row[f"err_{axis}_mm_bias"] = _stats(err_mm)[0]
            row[f"err_{axis}_mm_mean"], row[f"err_{axis}_mm_std"], \
                row[f"err_{axis}_mm_max"] = _stats(np.abs(err_mm))
        disp = np.array([p.disparity_px for p in group])
        row["disparity_px_theory"] = f * c.baseline_m / nominal_x
        row["disparity_px_mean"], row["disparity_px_std"], _ = _stats(disp)
        # What the silhouette centroids should give at each placement's own depth: the
        # sphere's image is centred on its projected centre scaled by x^2 / (x^2 - R^2),
        # so d = f b x / (x^2 - R^2) (DisparityLocalization undoes that for the depth).
        sphere = [f * c.baseline_m * p.true_m[0] / (p.true_m[0] ** 2 - RADIUS_M ** 2)
                  for p in group]
        row["disparity_px_sphere"] = float(np.mean(sphere))
        row["disparity_px_err_mean"] = _stats(
            [p.disparity_px - s for p, s in zip(group, sphere)])[0]
        table[key] = row
    return table


def figure_rows(table: dict[tuple, dict]) -> dict[str, list[dict]]:
    rows = list(table.values())
    base = [r for r in rows if r["baseline_cm"] == round(BASELINE_M * 100, 3)]
    sweep = [r for r in rows if r["experiment"] in ("depth", "baseline")]

    def order(r):
        return (r["resolution"], r["baseline_cm"], r["x_cm"], r["y_cm"], r["z_cm"])

    return {
        "fig4_6_depth": sorted([r for r in base if r["experiment"] == "depth"], key=order),
        "fig4_10_horizontal": sorted([r for r in base if r["experiment"] == "horizontal"],
                                     key=order),
        "fig4_14_vertical": sorted([r for r in base if r["experiment"] == "vertical"],
                                   key=order),
        "fig4_15_disparity": sorted(sweep, key=order),
        "fig4_16_baseline": sorted([r for r in sweep if r["x_cm"] == FAR_X_M * 100],
                                   key=order),
    }


COMMON = ["experiment", "resolution", "baseline_cm", "x_cm", "y_cm", "z_cm", "placements",
          "frames", "found_pct", "in_full_view"]


def _axis_columns(axis):
    return ([f"mean_true_{axis}_m", f"mean_est_{axis}_m"]
            + [f"err_{axis}_pct_{s}" for s in ("mean", "std", "max")]
            + [f"err_{axis}_mm_{s}" for s in ("bias", "mean", "std", "max")])


FIGURE_COLUMNS = {
    "fig4_6_depth": COMMON + _axis_columns("x") + _axis_columns("y") + _axis_columns("z"),
    "fig4_10_horizontal": COMMON + _axis_columns("y") + _axis_columns("x") + _axis_columns("z"),
    "fig4_14_vertical": COMMON + _axis_columns("z") + _axis_columns("x") + _axis_columns("y"),
    "fig4_15_disparity": COMMON + ["disparity_px_theory", "disparity_px_sphere",
                                   "disparity_px_mean", "disparity_px_std",
                                   "disparity_px_err_mean"]
    + _axis_columns("x"),
    "fig4_16_baseline": COMMON + _axis_columns("x") + ["disparity_px_theory",
                                                       "disparity_px_mean"],
}
PLACEMENT_COLUMNS = ["experiment", "resolution", "baseline_cm", "x_cm", "y_cm", "z_cm",
                     "placement", "seed", "frames", "found", "true_x_m", "true_y_m",
                     "true_z_m", "est_x_m", "est_y_m", "est_z_m", "disparity_px"]
TARGET_COLUMNS = ["target", "resolution", "position", "value_pct", "limit_pct", "result"]


def _fmt(value):
    if isinstance(value, float):
        return "nan" if not math.isfinite(value) else f"{value:.6g}"
    return value


def write_csv(path, columns, rows):
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_fmt(row[c]) for c in columns])


def placement_rows(placements):
    for p in placements:
        c = p.config
        yield {"experiment": c.experiment, "resolution": c.resolution,
               "baseline_cm": round(c.baseline_m * 100, 3),
               "x_cm": round(c.position_m[0] * 100, 3), "y_cm": round(c.position_m[1] * 100, 3),
               "z_cm": round(c.position_m[2] * 100, 3), "placement": p.index, "seed": p.seed,
               "frames": p.frames, "found": p.found,
               **{f"true_{a}_m": p.true_m[i] for i, a in enumerate(AXES)},
               **{f"est_{a}_m": p.est_m[i] for i, a in enumerate(AXES)},
               "disparity_px": p.disparity_px}


def check_targets(figures: dict[str, list[dict]], resolution=TARGET_RESOLUTION) -> list[dict]:
    """PASS/FAIL per test position: depth error <= 1 % at every depth; y and z <= 2 %;
    every placement found."""
    checks = []
    for fig, axis, limit in (("fig4_6_depth", "x", DEPTH_TARGET_PCT),
                             ("fig4_10_horizontal", "y", LATERAL_TARGET_PCT),
                             ("fig4_14_vertical", "z", LATERAL_TARGET_PCT)):
        for r in figures[fig]:
            if r["resolution"] != resolution:
                continue
            value = r[f"err_{axis}_pct_mean"]
            ok = (math.isfinite(value) and value <= limit
                  and r["placements_found"] == r["placements"])
            checks.append({"target": f"mean {axis} error", "resolution": resolution,
                           "position": f"{axis.upper()} = {r[f'{axis}_cm']:g} cm",
                           "value_pct": value, "limit_pct": limit,
                           "result": "PASS" if ok else "FAIL"})
    return checks


# -- plots -------------------------------------------------------------------------------
def write_plots(out: str, figures: dict[str, list[dict]]) -> list[str]:
    """PNG per figure; returns the files written. Needs matplotlib (imported here)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    resolutions = sorted({r["resolution"] for rows in figures.values() for r in rows},
                         key=lambda s: RESOLUTIONS[s][0])
    markers = dict(zip(resolutions, "os^D"))

    def save(fig, name):
        path = os.path.join(out, f"{name}.png")
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)

    for name, axis, title in (("fig4_6_depth", "x", "Depth (X-varying)"),
                              ("fig4_10_horizontal", "y", "Horizontal (Y-varying)"),
                              ("fig4_14_vertical", "z", "Vertical (Z-varying)")):
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
        lo = hi = None
        for res in resolutions:
            rows = [r for r in figures[name] if r["resolution"] == res]
            if not rows:
                continue
            true = np.array([r[f"mean_true_{axis}_m"] for r in rows]) * 100
            est = np.array([r[f"mean_est_{axis}_m"] for r in rows]) * 100
            pct = np.array([r[f"err_{axis}_pct_mean"] for r in rows])
            std = np.array([r[f"err_{axis}_pct_std"] for r in rows])
            ax1.plot(true, est, markers[res], label=f"estimate, {res}")
            ax2.errorbar(true, pct, yerr=std, marker=markers[res], capsize=3, label=res)
            lo = min(true.min(), lo if lo is not None else np.inf)
            hi = max(true.max(), hi if hi is not None else -np.inf)
        if lo is not None:
            ax1.plot([lo, hi], [lo, hi], "k--", lw=1, label="ideal")
        ax1.set(xlabel=f"true {axis.upper()} (cm)", ylabel=f"estimated {axis.upper()} (cm)",
                title=f"(a) {title}: estimate vs ideal")
        limit = DEPTH_TARGET_PCT if axis == "x" else LATERAL_TARGET_PCT
        ax2.axhline(limit, color="r", ls=":", lw=1, label=f"target {limit:g} %")
        ax2.set(xlabel=f"true {axis.upper()} (cm)", ylabel="mean |error| (% of true)",
                title="(b) percent error (mean, +-1 std over placements)")
        ax2.set_ylim(bottom=0)
        for ax in (ax1, ax2):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        save(fig, name)

    rows = figures["fig4_15_disparity"]
    fig, axes = plt.subplots(1, len(resolutions), figsize=(5 * len(resolutions), 4),
                             squeeze=False)
    for ax, res in zip(axes[0], resolutions):
        for b in sorted({r["baseline_cm"] for r in rows}):
            sel = [r for r in rows if r["resolution"] == res and r["baseline_cm"] == b]
            x = np.array([r["x_cm"] for r in sel])
            theory = np.array([r["disparity_px_theory"] for r in sel])
            meas = np.array([r["disparity_px_mean"] for r in sel])
            full = np.array([r["in_full_view"] for r in sel], dtype=bool)
            line, = ax.plot(x, theory, "-", lw=1)
            ax.plot(x[full], meas[full], "o", color=line.get_color(), label=f"b = {b:g} cm")
            ax.plot(x[~full], meas[~full], "x", color=line.get_color())
        ax.set(xlabel="depth X (cm)", ylabel="disparity (px)", yscale="log",
               title=f"Disparity vs depth, {res} (lines: f b / X; x: clipped)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    save(fig, "fig4_15_disparity")

    rows = figures["fig4_16_baseline"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for res in resolutions:
        sel = [r for r in rows if r["resolution"] == res]
        b = np.array([r["baseline_cm"] for r in sel])
        ax1.plot(b, [r["mean_est_x_m"] * 100 for r in sel], markers[res] + "-", label=res)
        ax2.errorbar(b, [r["err_x_pct_mean"] for r in sel],
                     yerr=[r["err_x_pct_std"] for r in sel], marker=markers[res],
                     capsize=3, label=res)
    ax1.axhline(FAR_X_M * 100, color="k", ls="--", lw=1, label="true 233 cm")
    ax1.set(xlabel="baseline b (cm)", ylabel="estimated X (cm)",
            title="(a) X = 233 cm estimate vs baseline")
    ax2.set(xlabel="baseline b (cm)", ylabel="mean |error| (% of true)",
            title="(b) percent error at 233 cm")
    ax2.set_ylim(bottom=0)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    save(fig, "fig4_16_baseline")
    return written


# -- the study -----------------------------------------------------------------------------
def run_study(out: str, placements: int = 30, frames: int = 3,
              baseline_placements: int | None = None, resolutions=tuple(RESOLUTIONS),
              jobs: int = 1, seed: int = 1, plots: bool = True, progress=None,
              experiments=None, sets: dict | None = None, graph: str = THESIS,
              depths=DEPTHS_M) -> dict:
    """Run the study, write the CSVs (and plots) to `out`; `sets`: extra parameter
    overrides for every run (e.g. {"rig.background": "plain"}); `graph`: the thesis graph
    or a variant with the same block names (calibration_study's rectified one); `depths`:
    the depth sweep's X values (m); returns
    {"figures": {name: rows}, "targets": [...], "placements": [...], "plots": [...],
    "plot_note": str or None}."""
    os.makedirs(out, exist_ok=True)
    if baseline_placements is None:
        baseline_placements = max(1, placements // 3)
    todo = []
    for c in configs(resolutions, depths):
        if experiments is not None and c.experiment not in experiments:
            continue
        n = baseline_placements if c.experiment == "baseline" else placements
        todo += make_placements(c, n, frames, seed, sets, graph)
    done = run_all(todo, jobs, progress)
    table = summarize(done)
    figures = figure_rows(table)
    for name in FIGURES:
        write_csv(os.path.join(out, f"{name}.csv"), FIGURE_COLUMNS[name], figures[name])
    write_csv(os.path.join(out, "placements.csv"), PLACEMENT_COLUMNS, placement_rows(done))
    targets = check_targets(figures) if TARGET_RESOLUTION in resolutions else []
    write_csv(os.path.join(out, "targets.csv"), TARGET_COLUMNS, targets)
    result = {"figures": figures, "targets": targets, "placements": done, "plots": [],
              "plot_note": None}
    if plots:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            result["plot_note"] = ("matplotlib is not installed: CSVs only; for the PNG "
                                   "plots: pip install -e \".[study]\" (or pip install "
                                   "matplotlib)")
        else:
            result["plots"] = write_plots(out, figures)
    return result


def format_summary(result: dict) -> str:
    f = result["figures"]
    lines = []

    def table(title, header, rows):
        lines.append(title)
        widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in
                  enumerate(header)] if rows else [len(h) for h in header]
        lines.append("  " + "  ".join(str(h).rjust(w) for h, w in zip(header, widths)))
        for r in rows:
            lines.append("  " + "  ".join(str(v).rjust(w) for v, w in zip(r, widths)))
        lines.append("")

    def pcts(r, a):
        return [f"{r[f'err_{a}_pct_mean']:.3f}", f"{r[f'err_{a}_pct_std']:.3f}",
                f"{r[f'err_{a}_pct_max']:.3f}", f"{r[f'err_{a}_mm_mean']:.2f}",
                f"{r[f'err_{a}_mm_max']:.2f}"]

    head = ["res", "pos", "n", "found%", "mean%", "std%", "max%", "mean|mm|", "max|mm|"]
    for name, axis, title in (("fig4_6_depth", "x", "Depth sweep (Fig. 4.6), depth error "
                               "% of true X; Y = 1 cm, Z = 1.9 cm"),
                              ("fig4_10_horizontal", "y", "Horizontal sweep (Fig. 4.10), "
                               "y error % of true Y; X = 50 cm, Z = 1.9 cm"),
                              ("fig4_14_vertical", "z", "Vertical sweep (Fig. 4.14), z "
                               "error % of true Z; X = 50 cm, Y = 1 cm")):
        rows = [[r["resolution"], f"{axis.upper()}={r[f'{axis}_cm']:g}cm", r["placements"],
                 f"{r['found_pct']:.0f}"] + pcts(r, axis) for r in f[name]]
        if rows:
            table(title, head, rows)
    rows = [[r["resolution"], f"{r['baseline_cm']:g}", f"{r['x_cm']:g}",
             "yes" if r["in_full_view"] else "CLIPPED", f"{r['found_pct']:.0f}",
             f"{r['disparity_px_theory']:.3f}", f"{r['disparity_px_sphere']:.3f}",
             f"{r['disparity_px_mean']:.3f}", f"{r['err_x_pct_mean']:.3f}"]
            for r in f["fig4_15_disparity"]]
    if rows:
        table("Disparity vs depth (Fig. 4.15); sphere: f b x / (x^2 - R^2) at the placements' "
              "depths, what silhouette centroids give",
              ["res", "b cm", "X cm", "in view", "found%", "f b/X px", "sphere px",
               "measured px", "x err %"], rows)
    rows = [[r["resolution"], f"{r['baseline_cm']:g}", f"{r['mean_est_x_m'] * 100:.2f}",
             f"{r['err_x_pct_mean']:.3f}", f"{r['err_x_pct_std']:.3f}",
             f"{r['err_x_pct_max']:.3f}"] for r in f["fig4_16_baseline"]]
    if rows:
        table("X = 233 cm estimate vs baseline (Fig. 4.16)",
              ["res", "b cm", "est X cm", "mean%", "std%", "max%"], rows)
    if result["targets"]:
        lines.append(f"Targets at {TARGET_RESOLUTION}, b = {BASELINE_M * 100:g} cm, "
                     f"{HFOV_DEG:g} deg HFOV, noise on:")
        for t in result["targets"]:
            lines.append(f"  {t['result']}  {t['target']} at {t['position']}: "
                         f"{t['value_pct']:.3f} % (limit {t['limit_pct']:g} %)")
        ok = all(t["result"] == "PASS" for t in result["targets"])
        lines.append(f"overall: {'PASS' if ok else 'FAIL'}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join("out", "study"), help="output folder")
    ap.add_argument("--placements", type=int, default=30,
                    help="jittered placements per test position (default 30)")
    ap.add_argument("--baseline-placements", type=int, default=None,
                    help="placements per point of the baseline sweep (default placements/3)")
    ap.add_argument("--frames", type=int, default=3, help="frames per placement (default 3)")
    ap.add_argument("--resolutions", default="320x240,640x480",
                    help="comma-separated, of " + ", ".join(RESOLUTIONS))
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                    help="worker processes (default: the CPU count)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the jitter and the rig seeds")
    ap.add_argument("--quick", action="store_true",
                    help="a fast check: 5 placements, 2 frames, 2 per baseline point")
    ap.add_argument("--no-plots", action="store_true", help="CSV files only")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="an extra parameter override for every run, as servolink run "
                         "--set (repeatable), e.g. rig.background=plain or rig.noise_std=0")
    ap.add_argument("--experiments", default=None,
                    help="comma-separated subset of depth, horizontal, vertical, baseline")
    args = ap.parse_args(argv)
    resolutions = tuple(s.strip() for s in args.resolutions.split(",") if s.strip())
    for r in resolutions:
        if r not in RESOLUTIONS:
            ap.error(f"unknown resolution {r!r}; one of {', '.join(RESOLUTIONS)}")
    sets = {}
    for item in args.set:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            ap.error(f"--set {item!r} is not NAME=VALUE")
        sets[name.strip()] = yaml.safe_load(text)
    experiments = None
    if args.experiments:
        experiments = {e.strip() for e in args.experiments.split(",") if e.strip()}
        unknown = experiments - {"depth", "horizontal", "vertical", "baseline"}
        if unknown:
            ap.error(f"unknown experiment(s): {', '.join(sorted(unknown))}")
    placements, frames, bp = args.placements, args.frames, args.baseline_placements
    if args.quick:
        placements, frames, bp = 5, 2, 2
    start = time.perf_counter()

    def progress(i, n):
        if sys.stderr.isatty() and (i % 20 == 0 or i == n):
            print(f"\r  {i}/{n} runs", end="\n" if i == n else "", file=sys.stderr,
                  flush=True)

    result = run_study(args.out, placements, frames, bp, resolutions, args.jobs, args.seed,
                       plots=not args.no_plots, progress=progress,
                       experiments=experiments, sets=sets)
    print(format_summary(result))
    print(f"\n{len(result['placements'])} runs in {time.perf_counter() - start:.0f} s; "
          f"CSV files in {args.out}/")
    if result["plots"]:
        print(f"plots: {', '.join(os.path.basename(p) for p in result['plots'])}")
    if result["plot_note"]:
        print(result["plot_note"])
    ok = all(t["result"] == "PASS" for t in result["targets"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
