"""Measure the SCARA cell's calibration points in simulation, then fit them into the graph
(seed paper 004's procedure; docs/scara.md, docs/fit.md).

The paper fits its work-space maps from 5 points per segment, each a centroid seen and
the robot coordinates that picked the object there (Eq. 1 and 2), and the lateral
model's T0 and F from two objects of known height placed in turn at one point (Table 1,
Eq. 8). This script does the same on the simulated cell, with the graph's own blocks:

1. box A (30 mm tall) and then box B (114 mm, the paper's Table 1 heights, Z_top = -219
   and -135) at one point: one frame each; x_left and x_right of each; T0 and F from
   them (runtime/app/fit.py), which the next step's perspective factor needs;
2. flat markers (3 mm tall, 20 mm square) on a grid of known robot positions, 5 in each
   segment: one frame, with that T0 and F; each marker's centroid as the map block reads
   it (poses/u_table, poses/v_table: the rig's midpoint, brought to the table) and its
   segment;
3. `servolink fit GRAPH points.csv` (with --write: into the graph).

The robot stays parked out of the view (the graph's chart does not move it in the first
frames). Which detection is which marker is decided by the nearest projection of the
known positions (TableStereo.project: the labelling a person does by eye on a real cell).

    python benchmarks/scara_calibrate.py [GRAPH] [--out points.csv] [--write]
"""
from __future__ import annotations

import argparse
import csv
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
GRAPH = os.path.join(HERE, "..", "graphs", "scara_pick_place.yaml")
MARKER_MM, MARKER_HEIGHT_MM = 20.0, 3.0
TABLE_1 = ((30.0, "A"), (114.0, "B"))  # heights, mm: Z_top -219 and -135 (Table 1)
HEIGHT_POINT_MM = (400.0, 0.0)  # below the rig's midpoint
JITTER_PX = np.array([[0.37, 0.29], [0.81, 0.66], [0.13, 0.47], [0.58, 0.92], [0.25, 0.08]])
LOGGED = ["detect_left/blobs.centroids", "poses/u_table.y", "poses/v_table.y",
          "poses/uv.y1", "poses/x_right.y", "poses/to_robot.segment"]


def marker_grid(segments, graph=GRAPH):
    """Five marker positions (X, Y mm) in each segment of the graph's map: the corners
    and the centre of each segment's box, shrunk to keep clear of its edges, at the
    table (through the rig's own projection)."""
    rig = _rig(graph)
    points = []
    for u0, u1, v0, v1 in segments:
        u0, u1 = max(u0, 80.0), min(u1, 290.0)  # inside the common work space
        v0, v1 = max(v0, 25.0), min(v1, 262.0)
        du, dv = 0.2 * (u1 - u0), 0.2 * (v1 - v0)
        uv = np.array([(u0 + du, v0 + dv), (u1 - du, v0 + dv), ((u0 + u1) / 2, (v0 + v1) / 2),
                       (u0 + du, v1 - dv), (u1 - du, v1 - dv)])
        # the map reads the rig's midpoint, half a disparity left of the left image's
        # column; each off the pixel grid by its own fraction, as markers put down by
        # hand are (a regular grid would make the extent's quantisation look linear, and
        # the fit would absorb it unseen)
        disparity = rig.focal_px * rig.baseline_mm / (rig.camera_height_mm - MARKER_HEIGHT_MM)
        uv += [disparity / 2, 0.0]
        uv += JITTER_PX
        xyz = rig.back_project(uv, rig.table_z_mm + MARKER_HEIGHT_MM, "left")
        points += [(float(x), float(y)) for x, y, *_ in np.atleast_2d(xyz)]
    return points


def _rig(graph):
    from servolink.runtime.build.compiler import compile_file
    model = compile_file(graph)
    rig = model.by_path["rig"].block
    rig.start()
    return rig


def measure(graph, objects, sets=None):
    """One frame of the graph with the world's objects set to `objects` (and `sets`): the
    logged signals at tick 1 (the chart's first LOOK) and the rig block."""
    from servolink.runtime.build.compiler import compile_file
    from servolink.runtime.run.scheduler import Simulator
    model = compile_file(graph, {"world.objects": objects, "report.quiet": True,
                                 "report.csv": "", **(sets or {})})
    sim = Simulator(model, log=LOGGED)
    sim.run(steps=2)
    rec = sim.recorded()
    return {name: rec[name][1][1] for name in LOGGED}, model.by_path["rig"].block


def nearest(detected_uv, expected_uv):
    """For each expected point, the index of the nearest detection (each used once)."""
    taken, found = set(), []
    for e in expected_uv:
        order = np.argsort(np.hypot(*(detected_uv - e).T))
        pick = next(int(i) for i in order if int(i) not in taken)
        taken.add(pick)
        found.append(pick)
    return found


def map_points(graph, segments, lateral):
    positions = marker_grid(segments, graph)
    markers = [{"center_mm": [x, y], "size_mm": [MARKER_MM, MARKER_MM],
                "height_mm": MARKER_HEIGHT_MM, "yaw_deg": 0.0} for x, y in positions]
    seen, rig = measure(graph, markers, {f"poses.{k}": v for k, v in lateral.items()})
    centroids = np.asarray(seen["detect_left/blobs.centroids"], float).reshape(-1, 2)
    if len(centroids) != len(positions):
        raise SystemExit(f"saw {len(centroids)} markers of {len(positions)}: the grid "
                         "leaves the common work space")
    top = rig.table_z_mm + MARKER_HEIGHT_MM
    expected = rig.project(np.array([[x, y, top] for x, y in positions]), "left")
    rows = []
    for (x, y), i in zip(positions, nearest(centroids, expected)):
        rows.append({"segment": int(seen["poses/to_robot.segment"][i]),
                     "u": float(seen["poses/u_table.y"][i]),
                     "v": float(seen["poses/v_table.y"][i]), "x": x, "y": y})
    return rows


def height_points(graph):
    rows = []
    for height, _name in TABLE_1:
        box = [{"center_mm": list(HEIGHT_POINT_MM), "size_mm": [60.0, 30.0],
                "height_mm": height, "yaw_deg": 0.0}]
        seen, rig = measure(graph, box)
        if len(seen["poses/uv.y1"]) != 1:
            raise SystemExit(f"saw {len(seen['poses/uv.y1'])} objects for one box")
        rows.append({"x_left": float(seen["poses/uv.y1"][0]),
                     "x_right": float(seen["poses/x_right.y"][0]),
                     "z": rig.table_z_mm + height})
    return rows


def lateral_model(graph, heights):
    """T0 and F from the height points, as `servolink fit` finds them."""
    from servolink.runtime.app.fit import Point, fit_height
    from servolink.runtime.build.compiler import compile_file
    block = compile_file(graph).by_path["poses/height"]
    values, _report = fit_height(block, [Point(h, "box", i + 1) for i, h in enumerate(heights)])
    return values


def write_points(path, maps, heights):
    columns = ["segment", "u", "v", "x", "y", "x_left", "x_right", "z"]
    with open(path, "w", newline="") as handle:
        out = csv.DictWriter(handle, columns)
        out.writeheader()
        handle.write("# map points: flat markers at known robot X, Y (5 per segment)\n")
        for row in maps:
            out.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in row.items()})
        handle.write("# height points: Table 1's boxes A and B, one at a time, at one place\n")
        for row in heights:
            out.writerow({k: f"{v:.6f}" for k, v in row.items()})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("graph", nargs="?", default=GRAPH)
    ap.add_argument("--out", default=os.path.join("out", "scara_points.csv"))
    ap.add_argument("--write", action="store_true", help="write the fit into the graph")
    args = ap.parse_args(argv)
    from servolink.runtime.app.cli import main as servolink
    from servolink.runtime.build.compiler import compile_file
    segments = compile_file(args.graph).by_path["poses/to_robot"].block.boxes.tolist()
    heights = height_points(args.graph)
    maps = map_points(args.graph, segments, lateral_model(args.graph, heights))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_points(args.out, maps, heights)
    print(f"wrote {len(maps)} map points and {len(heights)} height points to {args.out}")
    return servolink(["fit", args.graph, args.out] + (["--write"] if args.write else []))


if __name__ == "__main__":
    sys.exit(main())
