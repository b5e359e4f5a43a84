"""graphs/scara_pick_place.yaml (seed paper 004): the simulated cell picks and places
every object, its estimates within the lateral model's quantisation and 2 deg of roll;
the calibration procedure gives the shipped fit back; Eq. 10's 18 deg offset; and the
real cell's profile on stand-in hardware (videos of the cell through StereoCamera, a fake
controller on a pty).

Bounds, worked out apart from the code under test: the true top face of an object of
height h is seen with the pinhole disparity d = f b / (D - h) (f = 176 / tan 25 deg =
377.43 px, b = 234.6 mm, D = 982 mm, the rig's defaults), and one pixel of disparity
there is dZ/dd = F dx / (dx + d)^2 mm of the lateral model's Z (the derivative of
Eq. 7, with the graph's F and dx): about 9.8 mm."""
from __future__ import annotations

import math
import os
import shutil
import sys
import time

import numpy as np
import pytest

from servolink.runtime.app.cli import main
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator
from tests.paths import REPO

GRAPH = os.path.join(REPO, "graphs", "scara_pick_place.yaml")
CELL = os.path.join(REPO, "graphs", "targets", "scara_cell.yaml")
F_PX = 176.0 / math.tan(math.radians(25.0))
BASELINE_MM, HEIGHT_MM, TABLE_Z = 234.6, 982.0, -249.0


def quantum_mm(model, z_top):
    """One pixel of disparity in Z at an object whose top is at z_top."""
    height = model.by_path["poses/height"].block
    d = F_PX * BASELINE_MM / (HEIGHT_MM - (z_top - TABLE_Z))
    return height.f * height.dx_px / (height.dx_px + d) ** 2


def run(objects=None):
    sets = {"report.csv": "", "report.quiet": True}
    if objects is not None:
        sets["world.objects"] = objects
    model = compile_file(GRAPH, sets)
    sim = Simulator(model)
    ticks = sim.run(steps=sim.steps_for(model.stop_time))
    return model, ticks, model.by_path["report"].block.rows()


def check_estimates(model, rows):
    assert rows and all(r["status"] == "placed" for r in rows), rows
    for r in rows:
        assert abs(r["err_z_top_mm"]) <= quantum_mm(model, r["true_z_top_mm"]), r
        assert abs(r["err_roll_deg"]) <= 2.0, r
        assert math.hypot(r["err_x_mm"], r["err_y_mm"]) <= 5.0, r  # half the grasp slack
        assert r["place_err_mm"] <= 5.0, r


def test_the_default_scene_is_picked_and_placed_and_the_run_stops_itself(tmp_path,
                                                                        monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", GRAPH]) == 0
    printed = capsys.readouterr()
    assert "picked and placed 4 of 4" in printed.out
    ran = next(line for line in printed.err.splitlines() if "ran " in line)
    ticks = int(ran.split("ran ")[1].split()[0])
    assert ticks < 3001  # the Stop block ended it, before the 300 s stop_time
    assert (tmp_path / "out" / "scara_pick_place.csv").read_text().count("\n") == 5
    model, _, rows = run()
    check_estimates(model, rows)


def random_scene(seed, n):
    """n boxes the arm can reach (242-600 mm from its base: the elbow's 145 deg limit
    keeps it out of the inner 242 mm), apart, of several heights and orientations."""
    rng = np.random.default_rng(seed)
    boxes = []
    while len(boxes) < n:
        x, y = rng.uniform(250, 560), rng.uniform(-260, 260)
        if not 260 <= math.hypot(x, y) <= 600 or \
                any(math.hypot(x - b["center_mm"][0], y - b["center_mm"][1]) < 80 for b in boxes):
            continue
        boxes.append({"center_mm": [float(x), float(y)],
                      "size_mm": [float(rng.uniform(50, 80)), float(rng.uniform(25, 40))],
                      "height_mm": float(rng.uniform(40, 110)),
                      "yaw_deg": float(rng.uniform(-90, 90))})
    return boxes


@pytest.mark.parametrize("seed", [pytest.param(3, marks=pytest.mark.slow),
                                  pytest.param(8, marks=pytest.mark.slow)])
def test_other_scenes_are_picked_and_placed(seed):
    model, _, rows = run(random_scene(seed, 6))
    assert len(rows) == 6
    check_estimates(model, rows)


def test_an_object_out_of_reach_stops_the_sequence_with_a_warning(capsys):
    boxes = random_scene(1, 2)
    boxes[0]["center_mm"] = [560.0, 0.0]  # first in tag order (largest X: smallest u)
    boxes.append({"center_mm": [200.0, 0.0], "size_mm": [60.0, 30.0], "height_mm": 50.0,
                  "yaw_deg": 0.0})  # 200 mm from the base: inside the elbow's limit
    model, _, rows = run(boxes)
    assert "outside the joint limits" in capsys.readouterr().err
    by_x = {round(r["true_x_mm"]): r["status"] for r in rows}
    assert by_x[200] == "not picked"


def test_eq10_the_roll_is_minus_the_image_angle_plus_18_deg(write_graph):
    # contour angles (deg, the short side's direction): r = -theta + 18 folded into
    # (-90, 90]: 30 -> -12, -80 -> 98 -> -82, 0 -> 18, -72 -> 90
    path = write_graph(f"""
        servolink: 1
        rate: 0.1
        blocks:
          centroids: {{type: Constant, params: {{value: [[200, 100], [210, 120], [150, 40],
                                                       [160, 60]]}}}}
          disparity: {{type: Constant, params: {{value: [95, 95, 95, 95]}}}}
          angles: {{type: Constant, params: {{value: [30, -80, 0, -72]}}}}
          poses:
            subsystem: {os.path.join(REPO, "graphs", "subsystems", "table_poses.yaml")}
            params: {{short_axis_deg: 0, angle_unit_deg: 1}}
        links:
          - centroids.y -> poses.centroids
          - disparity.y -> poses.disparity
          - angles.y -> poses.angles
        """)
    sim = Simulator(compile_file(path), log=["poses/pose.y"])
    sim.run(steps=1)
    roll = np.asarray(sim.recorded()["poses/pose.y"][1][0])[:, 3]
    assert roll.tolist() == pytest.approx([-12.0, -82.0, 18.0, 90.0], abs=1e-12)


def test_the_calibration_procedure_gives_the_shipped_fit_back(tmp_path):
    graphs = tmp_path / "graphs"
    shutil.copytree(os.path.join(REPO, "graphs", "subsystems"), graphs / "subsystems")
    copy = graphs / "scara_pick_place.yaml"
    shutil.copy(GRAPH, copy)
    text = copy.read_text()
    for name in ("t0", "f", "x_segment0", "y_segment1"):  # spoil what the fit writes
        line = next(row for row in text.splitlines() if row.startswith(f"  {name}:"))
        text = text.replace(line, f"  {name}: " + ("[1.0, 2.0]" if "segment" in name else "7.0"))
    copy.write_text(text)
    sys.path.insert(0, os.path.join(REPO, "benchmarks"))
    try:
        import scara_calibrate
    finally:
        sys.path.pop(0)
    assert scara_calibrate.main([str(copy), "--out", str(tmp_path / "points.csv"),
                                 "--write"]) == 0
    fitted, shipped = compile_file(str(copy)).workspace, compile_file(GRAPH).workspace
    for name in ("t0", "f", "x_segment0", "x_segment1", "y_segment0", "y_segment1"):
        assert np.allclose(fitted[name].value, shipped[name].value, rtol=1e-12, atol=0), name
    # the paper's Table 1 from the rig's boxes A and B: its T0 and F to its rounding
    assert round(fitted["t0"].value, 1) == -1946.6 and round(fitted["f"].value, 1) == 3640.9


@pytest.fixture(scope="module")
def cell_videos(tmp_path_factory):
    """Lossless left/right videos of the default scene as the cell's two web cameras
    would deliver them (the arm parked out of the view)."""
    import yaml
    folder = tmp_path_factory.mktemp("cell")
    shipped = yaml.safe_load(open(GRAPH))
    objects = shipped["blocks"]["world"]["params"]["objects"]
    rig = shipped["blocks"]["rig"]["params"]
    film = folder / "film.yaml"
    film.write_text(yaml.safe_dump({
        "servolink": 1, "rate": 0.1,
        "blocks": {
            "world": {"type": "TableWorld", "params": {"objects": objects}},
            "park": {"type": "Constant", "params": {"value": [0.0, 430.0, 0.0, 0.0]}},
            "open": {"type": "Constant", "params": {"value": 0.0}},
            "rig": {"type": "TableStereo", "params": rig},
            "left": {"type": "VideoWriter", "params": {"file": str(folder / "left.mkv"),
                                                      "codec": "FFV1"}},
            "right": {"type": "VideoWriter", "params": {"file": str(folder / "right.mkv"),
                                                       "codec": "FFV1"}}},
        "links": ["park.y -> world.pose", "open.y -> world.gripper",
                  "world.objects -> rig.objects", "rig.left -> left.frame",
                  "rig.right -> right.frame"]}))
    Simulator(compile_file(str(film))).run(steps=200)
    return folder / "left.mkv", folder / "right.mkv", objects


def test_the_cell_profile_drives_a_serial_robot_from_two_cameras(cell_videos, peers,
                                                                  capsys):
    from tests.unit.blocks.test_scara_serial import Controller, always_ok
    left, right, objects = cell_videos
    controller = Controller(always_ok)
    robot_side = peers(respond=controller)
    model = compile_file(GRAPH, {"rig.left_device": str(left), "rig.right_device": str(right),
                                 "robot.port": robot_side.name}, target=CELL)
    assert {type(model.by_path[n].block).__name__ for n in ("rig", "robot")} == \
        {"StereoCamera", "ScaraSerial"}
    assert "world" not in model.by_path and "report" not in model.by_path
    sim = Simulator(model)
    sim.start()
    deadline = time.monotonic() + 120.0  # only against a hang: the loop ends on the lines
    while len(controller.lines) < 14 and time.monotonic() < deadline and sim.advance(1):
        time.sleep(0.002)
    sim.stop()
    lines = controller.lines
    assert len(lines) >= 14, lines
    # the first object in tag order is the one of largest X (the image's u runs along -X):
    # the default scene's box at (520, 170), top at -249 + 90, long side at 70 deg, so
    # the roll that grasps it is 18 - (70 + 90) = -142 = 38 (mod 180)
    first = max(objects, key=lambda o: o["center_mm"][0])
    x, y = first["center_mm"]
    top = TABLE_Z + first["height_mm"]
    moves = [list(map(float, line.split()[1:])) for line in lines[0:14:2]]
    assert all(line.startswith("MOVE ") for line in lines[0:14:2])
    assert lines[1:14:2] == ["GRIP OPEN"] * 2 + ["GRIP CLOSE"] * 4 + ["GRIP OPEN"]
    above, down, grip, up, over_tray, lower, release = moves
    assert above[:2] == pytest.approx([x, y], abs=3.0) and above[2] == -60.0
    assert above[3] == pytest.approx(38.0, abs=2.0)
    assert down[:2] == above[:2] and down[2] == pytest.approx(top - 20.0, abs=10.0)
    assert grip == down and up == above
    assert over_tray[:3] == [100.0, 420.0, -60.0] and lower[:3] == [100.0, 420.0, down[2]]
    assert release == lower
    assert robot_side.wait_for(b"HOME\n").endswith(b"HOME\n")  # the safe command on stop
