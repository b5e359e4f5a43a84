"""graphs/stepper_ranging.yaml (issue 15, seed 002): the simulated rig ranges the ball,
loses it when it jumps out of view and finds it again; the steps-alone readings lie
within the bound that centring to half a step leaves (benchmarks/stepper_study.py's,
from intersecting the lines of sight); the board profile passes `servolink check`
without devices and drives a fake board over a pseudo-terminal with the exact bytes of
the paper's protocol; the study writes its CSV and PNG."""
from __future__ import annotations

import csv
import importlib.util
import math
import os

import numpy as np
import pytest
import yaml

from servolink.runtime.api.errors import GraphError
from servolink.runtime.app.cli import main
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator
from tests.paths import REPO
from tests.unit.blocks.test_io_serial import FakePeer

GRAPH = os.path.join(REPO, "graphs", "stepper_ranging.yaml")
BOARD = os.path.join(REPO, "graphs", "targets", "stepper_board.yaml")
STUDY_PATH = os.path.join(REPO, "benchmarks", "stepper_study.py")
with open(GRAPH) as _f:
    _WAYPOINTS = yaml.safe_load(_f)["blocks"]["rig"]["params"]["objects"][0][
        "trajectory"]["waypoints"]
# the graph's ball jumps (moves within 0.05 s) out of view at 2.5 s and back at 4.5 s
JUMPS_S = tuple(a[0] for a, b in zip(_WAYPOINTS, _WAYPOINTS[1:]) if b[0] - a[0] <= 0.05
                and a[1:] != b[1:] and a[0] > 0)


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("stepper_study", STUDY_PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_graph_ranges_loses_and_finds_the_ball_again(study, capsys):
    assert JUMPS_S == (2.5, 4.5)
    names = ["distance.y", "distance_steps.y", "locked.y", "rig.truth",
             "eye_left/mode.state", "eye_right/mode.state"]
    sim = Simulator(compile_file(GRAPH), log=names)
    sim.run(steps=101)
    rec = {name: sim.recorded()[name][1] for name in names}
    t = np.arange(101) * 0.1
    locked = np.array(rec["locked.y"], bool)
    searching = (np.array(rec["eye_left/mode.state"]) == 1) | \
        (np.array(rec["eye_right/mode.state"]) == 1)  # leaf 1: SEARCH
    # each stretch between jumps: searched, then locked on (both cameras centred)
    for start, end in zip((0.0, *JUMPS_S), (*JUMPS_S, 10.01)):
        here = (t > start) & (t < end)
        first_lock = np.argmax(locked & here)
        assert locked[first_lock] and searching[here & (t < t[first_lock])].any()
    assert not locked[(t > JUMPS_S[0]) & (t < JUMPS_S[0] + 0.3)].any()  # lost after a jump
    for k in np.flatnonzero(locked):
        x, y, _ = rec["rig.truth"][k][0]
        lo, hi = study.bound(x, y)
        assert lo <= rec["distance_steps.y"][k] <= hi, t[k]
        # from steps and pixels: the linear P1/P * D's under-reading of the residual and
        # the centroid's error (the study: at most 1.2 %, at 2 m)
        assert rec["distance.y"][k] == pytest.approx(math.hypot(x, y), rel=0.03), t[k]
    assert all(math.isnan(d) for d in np.array(rec["distance.y"])[~locked])
    capsys.readouterr()


def test_servolink_run_prints_estimated_against_true_distance(capsys):
    assert main(["run", GRAPH, "--duration", "1"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "distance m" in line]
    assert [line.split()[0] for line in lines] == ["t=0.0", "t=0.5", "t=1.0"]
    steps_pixels, steps, true, buzzer = (float(v) for v in
                                         lines[1].split("= [")[1].rstrip("]").split())
    assert buzzer == 1.0 and abs(steps_pixels - true) < 0.01 and abs(steps - true) < 0.03


def test_the_board_profile_checks_without_devices(capsys):
    assert main(["check", GRAPH, "--target", BOARD]) == 0
    out = capsys.readouterr().out
    assert "StepperSerial" in out and "StereoCamera" in out and "SyntheticStereo" not in out


def film(folder, position, frames):
    """Lossless left/right videos of the ball at `position`, as the rig's webcams at
    their home position (straight ahead) would deliver them."""
    graph = folder / "film.yaml"
    graph.write_text(f"""servolink: 1
rate: 0.1
blocks:
  rig: {{type: SyntheticStereo, params: {{resolution: [320, 240], baseline_m: 0.2,
        hfov_deg: 60, objects: [{{color: red, radius_m: 0.03, position_m: {position}}}]}}}}
  left: {{type: VideoWriter, params: {{file: "{folder / 'left.mkv'}", codec: FFV1}}}}
  right: {{type: VideoWriter, params: {{file: "{folder / 'right.mkv'}", codec: FFV1}}}}
links:
  - rig.left -> left.frame
  - rig.right -> right.frame
""")
    Simulator(compile_file(str(graph))).run(steps=frames)
    return folder / "left.mkv", folder / "right.mkv"


def test_the_board_profile_drives_the_papers_board_with_its_bytes(tmp_path):
    # The ball 0.5 m ahead, at azimuth -2 deg from the left camera (y = 0.1 + 0.5 tan(-2
    # deg)): in the middle of the left view for the reference, and 20.06 deg to the left
    # of the right camera (atan2(y + 0.1, 0.5)). The angle from pixels is P1/P * D =
    # (f tan(phi) / W) * 60 with f = (W / 2) / tan(30 deg), i.e. 30 tan(phi) / tan(30):
    # left -1.81 deg, right +18.97 deg. The frames do not move (a video), so every tick
    # after the first sends the same: the left camera is in the right half, so it centres
    # by -round(-1.81 / 0.9) = 2 steps clockwise ("c2"); the right one's object is in the
    # left half, so it searches 20 steps anticlockwise ("b20"). At tick 0 the charts
    # enter SEARCH (no move) and both find the ball: buzzer on ("x"); "y" at the end.
    y = 0.1 + 0.5 * math.tan(math.radians(-2.0))
    left, right = film(tmp_path, [0.5, y, 0.0], frames=4)
    expected = {}
    for name, (phi, cy) in {"left": (-2.0, 0.1), "right": (None, -0.1)}.items():
        phi = math.degrees(math.atan2(y - cy, 0.5)) if phi is None else phi
        expected[name] = 30 * math.tan(math.radians(phi)) / math.tan(math.radians(30))
    assert expected["left"] == pytest.approx(-1.81, abs=0.01)
    assert expected["right"] == pytest.approx(18.97, abs=0.01)
    board = FakePeer()
    try:
        model = compile_file(GRAPH, {"rig.left_device": str(left),
                                     "rig.right_device": str(right),
                                     "motors.port": board.name}, target=BOARD)
        sim = Simulator(model)
        motors = model.by_path["motors"].block
        sim.start()
        for _ in range(3):
            sim.advance(1)
            assert motors._link.flush(2.0)  # one tick's bytes at a time: none summed
        sim.stop()
        assert board.wait_for(b"c2\ny\n") == b"x\n" + b"b20\nc2\n" * 2 + b"y\n"
    finally:
        board.disappear()


def test_the_study_writes_its_csv_and_png_and_its_readings_lie_in_the_bound(
        study, tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="the study draws its PNG with matplotlib "
                                             "(the study extra)")
    assert study.main(["--out", str(tmp_path), "--distances", "0.2,2.0",
                       "--offsets", "0.02,0.15"]) == 0
    with open(tmp_path / "distance.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(float(r["x_m"]), float(r["y_m"])) for r in rows] == [
        (0.2, 0.02), (0.2, 0.15), (2.0, 0.02), (2.0, 0.15)]
    for r in rows:
        assert float(r["rig_true_m"]) == pytest.approx(float(r["true_m"]), abs=1e-9)
        assert float(r["bound_lower_m"]) <= float(r["steps_m"]) <= float(r["bound_upper_m"])
        assert r["within_bound"] == "True"
    assert (tmp_path / "distance.png").stat().st_size > 10_000
    capsys.readouterr()


def test_the_bound_widens_with_distance_as_the_step_implies(study):
    # Centred: P1/P * D = tan(a) * 30 / tan(30 deg) within half a step, 0.45 deg, so the
    # true angle a is within atan(tan(30 deg) * 0.45 / 30) = atan(0.57735 * 0.015) =
    # atan(0.0086603) = 0.49618 deg. Symmetric case, A on the midline at distance z:
    # D1 = D2 = D = atan(z / 0.1) and AE = 0.1 tan(D); the box's extremes are both
    # angles smaller (nearer) and both larger (farther): AE = 0.1 tan(D -+ 0.49618 deg).
    assert study.CENTRED_DEG == pytest.approx(0.49618, abs=1e-5)
    for z in (0.2, 1.0, 2.0):
        d = math.degrees(math.atan2(z, 0.1))
        lo, hi = study.bound(z, 0.0)
        assert lo == pytest.approx(0.1 * math.tan(math.radians(d - 0.49618)), rel=1e-4)
        assert hi == pytest.approx(0.1 * math.tan(math.radians(d + 0.49618)), rel=1e-4)


def test_a_bad_value_names_the_block_the_parameter_and_what_is_accepted():
    with pytest.raises(GraphError, match=r"motors.*step_deg.*accepted: a number in \(0, 90\]"):
        compile_file(GRAPH, {"motors.step_deg": 0})
    # a subsystem's workspace value: the error is at the line of the block using it
    with pytest.raises(GraphError, match=r"stepper_eye.yaml:\d+: eye_left/match: "
                                         r"parameter 'threshold'.*accepted"):
        compile_file(GRAPH, {"eye_left.threshold": 2})


@pytest.mark.slow
def test_the_whole_study_every_placement_within_its_bound(study, tmp_path, capsys):
    # the documented run: 10 distances x 3 offsets (about 10 s); exit 0 says every
    # placement locked and its steps-alone reading lies inside its bound
    assert study.main(["--out", str(tmp_path)]) == 0
    with open(tmp_path / "distance.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 30 and all(r["within_bound"] == "True" for r in rows)
    worst = max(abs(float(r["steps_pixels_error_m"])) / float(r["true_m"]) for r in rows)
    assert worst < 0.02  # from steps and pixels (docs/stepper-ranging.md: 1.2 %)
    capsys.readouterr()
