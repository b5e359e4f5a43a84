"""graphs/vergence_ranging.yaml (Seed 000, issue 15): the run with no hardware, the angle
ranging against the paper's formula, the target profile on fake boards over
pseudo-terminals (exact bytes), the self-calibration and its saving, and the study.

Expected distances come from z = L_c / (cot t1 + cot t2) evaluated here with numpy, and
their tolerance from the 0.5 deg step propagated through it by hand (dz = z^2 / L_c
(s / sin^2 t1 + s / sin^2 t2))."""
from __future__ import annotations

import importlib.util
import math
import os
import re
import shutil
import sys
import time

import numpy as np
import pytest

from servolink.runtime.app.cli import main
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator
from tests.paths import REPO
from tests.unit.blocks.test_io_serial import FakePeer, firmata_board

GRAPH = os.path.join(REPO, "graphs", "vergence_ranging.yaml")
BOARD = os.path.join(REPO, "graphs", "targets", "vergence_board.yaml")
LC = 0.2  # the simulated rig's true camera distance (vergence_rig_sim.yaml)
STEP = math.radians(0.5)


def step_bound(z, lc=LC):
    """|dz| for both angles one 0.5 deg step off, the ball on the midline at z."""
    t = math.atan2(z, lc / 2)
    return z * z / lc * 2 * STEP / math.sin(t) ** 2


def load(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(REPO, "benchmarks",
                                                                     f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return module


def test_run_prints_estimate_against_truth_and_tracks_again_after_the_object_left(capsys):
    assert main(["run", GRAPH]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "z_est_m" in line]
    rows = []
    for line in lines:
        t = float(re.match(r"t=([\d.]+) ", line).group(1))
        z, true_z, valid, mode = (float(v) for v in
                                  line.split("[")[1].rstrip("]").split())
        rows.append((t, z, true_z, valid, mode))
    assert len(rows) == 21  # every half second of the 10 s run
    valid = [r for r in rows if r[3] == 1.0]
    for _t, z, true_z, _v, _m in valid:
        # the path is off the midline at 0.6 m and 0.9 m: the bound of the midline is a
        # close stand-in there (the angles are within 5 deg of it)
        assert abs(z - true_z) <= step_bound(true_z)
    assert all(math.isnan(r[1]) for r in rows if r[3] == 0.0)  # refused, not guessed
    modes = [r[4] for r in rows]
    left = next(i for i, r in enumerate(rows) if r[0] >= 5.5)
    assert 5.0 in modes[left:] and 1.0 in modes[left:]  # LOST, then SEARCH
    back = [r for r in valid if r[0] >= 7.0]
    assert back and back[-1][0] == 10.0 and back[-1][2] == 0.5  # found and ranged again


def angle_graph(write_graph, left_deg, right_deg, locked=1.0):
    return write_graph(f"""
        servolink: 1
        rate: 0.05
        blocks:
          l: {{type: Constant, rate: 0.05, params: {{value: {left_deg}}}}}
          r: {{type: Constant, rate: 0.05, params: {{value: {right_deg}}}}}
          lock: {{type: Constant, rate: 0.05, params: {{value: {locked}}}}}
          ranging:
            subsystem: {os.path.join(REPO, "graphs", "subsystems",
                                     "vergence_angle_ranging.yaml")}
            params: {{Lc_m: 0.2, max_range_m: 3.0}}
        links:
          - l.y -> ranging.left_deg
          - r.y -> ranging.right_deg
          - lock.y -> ranging.locked
        """)


@pytest.mark.parametrize("left_deg, right_deg", [(80.0, 100.0), (84.5, 97.0), (60.0, 100.0)])
def test_angle_ranging_is_the_papers_formula(write_graph, left_deg, right_deg):
    # t2 = left servo angle, t1 = 180 - right servo angle (Eq. 5)
    expect = 0.2 / (1 / np.tan(np.radians(left_deg)) + 1 / np.tan(np.radians(180 - right_deg)))
    sim = Simulator(compile_file(angle_graph(write_graph, left_deg, right_deg)),
                    log=["ranging/range.y", "ranging/ok.y"])
    sim.run(steps=3)
    rec = sim.recorded()
    assert rec["ranging/range.y"][1][-1] == pytest.approx(expect, rel=1e-12)
    assert rec["ranging/ok.y"][1][-1] == 1.0


@pytest.mark.parametrize("left_deg, right_deg, locked", [
    (90.0, 90.0, 1.0),     # parallel lines of sight: cot sum exactly 0
    (89.9, 90.1, 1.0),     # 0.0035: farther than 3 m (the sum must exceed 0.2 / 3)
    (95.0, 85.0, 1.0),     # diverging: a negative sum
    (80.0, 100.0, 0.0)])   # a good geometry, but the cameras are not locked
def test_angle_ranging_refuses_the_singular_geometry(write_graph, left_deg, right_deg,
                                                      locked):
    sim = Simulator(compile_file(angle_graph(write_graph, left_deg, right_deg, locked)),
                    log=["ranging/range.y", "ranging/ok.y"])
    sim.run(steps=2)
    rec = sim.recorded()
    assert rec["ranging/ok.y"][1][-1] == 0.0
    assert math.isnan(rec["ranging/range.y"][1][-1])


def test_target_profile_passes_check_without_devices(capsys):
    assert main(["check", GRAPH, "--target", BOARD]) == 0
    out = capsys.readouterr().out
    for name in ("cameras", "servos", "sonar"):
        assert re.search(rf"\b{name}\b", out)
    assert "plant/" not in out  # the simulated rig is gone


@pytest.fixture(scope="module")
def webcam_videos(tmp_path_factory):
    """Lossless videos of the green ball 0.6 m ahead on the midline, as two fixed webcams
    0.2 m apart see it (the rig of vergence_rig_sim.yaml, pans 0)."""
    folder = tmp_path_factory.mktemp("vergence_webcams")
    graph = folder / "film.yaml"
    graph.write_text(f"""servolink: 1
rate: 0.05
blocks:
  rig: {{type: SyntheticStereo, params: {{resolution: [320, 240], baseline_m: 0.2,
        hfov_deg: 60, background_color: [70, 125, 80], noise_std: 0,
        objects: [{{color: green, radius_m: 0.03, position_m: [0.6, 0.0, 0.0]}}]}}}}
  left: {{type: VideoWriter, params: {{file: "{folder / 'left.mkv'}", codec: FFV1}}}}
  right: {{type: VideoWriter, params: {{file: "{folder / 'right.mkv'}", codec: FFV1}}}}
links:
  - rig.left -> left.frame
  - rig.right -> right.frame
""")
    Simulator(compile_file(str(graph))).run(steps=12)
    return folder / "left.mkv", folder / "right.mkv"


def firmata_angles(previous, sent):
    """StandardFirmata ANALOG_MESSAGE bytes for the channels (pins 9, 10) that changed."""
    out = b""
    for pin, old, new in zip((9, 10), previous, sent):
        if old != new:
            value = int(new)
            out += bytes([0xE0 | pin, value & 0x7F, value >> 7])
    return out


def test_target_profile_drives_a_firmata_board_and_reads_the_ranger(webcam_videos):
    left, right = webcam_videos
    servo_board = FakePeer(respond=firmata_board)
    ranger = FakePeer(respond=lambda chunk: b"D450\r\n" * chunk.count(b"?"))
    try:
        model = compile_file(GRAPH, {
            "cameras.left_device": str(left), "cameras.right_device": str(right),
            "servos.port": servo_board.name, "sonar.port": ranger.name,
            "sonar.request": "?", "sonar.max_age_s": 5.0}, target=BOARD)
        sim = Simulator(model, log=["servos.sent_deg", "sonar.distance_m", "sonar.valid",
                                    "det_l/smooth.y"])
        servos = model.by_path["servos"].block
        sim.start()
        deadline = time.monotonic() + 60.0  # a hang guard, not a bound on the result
        while time.monotonic() < deadline:
            sim.advance(1)
            assert servos._link.flush(2.0)  # each tick's command written, none coalesced
            if sim.next_tick >= 4 and sim.recorded()["sonar.valid"][1][-1]:
                break
            time.sleep(0.01)
        sim.stop()
        rec = sim.recorded()
        sent = [tuple(v) for v in rec["servos.sent_deg"][1]]
        # tick 0: the chart enters SEARCH, tick 1: SEARCH -> TRACK, both still at 90;
        # tick 2: Eq. 7 with P = 0.05 deg/px on the ball 0.1 m off each camera's axis at
        # 0.6 m: f 0.1 / 0.6 x 0.36 / (0.36 - 0.03^2) = 277.13 x 0.16708 = 46.30 px, so
        # 90 -/+ 2.315 deg, sent in whole degrees (StandardFirmata's Servo.write)
        err = 277.128 * 0.1 / 0.6 * 0.36 / (0.36 - 0.0009)
        assert rec["det_l/smooth.y"][1][1] == pytest.approx(err, abs=0.1)
        assert sent[:2] == [(90.0, 90.0)] * 2
        assert sent[2] == (round(90 - 0.05 * err), round(90 + 0.05 * err)) == (88.0, 92.0)
        expected = bytes([0xF9,
                          0xF4, 9, 0x04, 0xF0, 0x70, 9, 0x20, 0x04, 0x60, 0x12, 0xF7,
                          0xF4, 10, 0x04, 0xF0, 0x70, 10, 0x20, 0x04, 0x60, 0x12, 0xF7])
        previous = (None, None)
        for angles in sent:
            expected += firmata_angles(previous, angles)
            previous = angles
        expected += firmata_angles(previous, (90.0, 90.0))  # safe_angle_deg at stop
        assert servo_board.wait_for(expected).hex(" ") == expected.hex(" ")
        assert rec["sonar.distance_m"][1][-1] == pytest.approx(0.45)
        assert ranger.received().count(b"?") >= len(sent) - 1  # asked every tick
    finally:
        servo_board.disappear()
        ranger.disappear()


def test_self_calibration_recovers_lc_within_one_percent_and_saves_it(tmp_path):
    # five placements on the midline, 1.5 s each; the graph's Lc_m (what the ranging
    # uses) plays no part in Eq. 6, so the recovery is against the rig's true 0.2 m
    folder = tmp_path / "graphs"
    (folder / "subsystems").mkdir(parents=True)
    shutil.copy(GRAPH, folder)
    for name in os.listdir(os.path.join(REPO, "graphs", "subsystems")):
        if name.startswith("vergence_"):
            shutil.copy(os.path.join(REPO, "graphs", "subsystems", name),
                        folder / "subsystems")
    graph = str(folder / "vergence_ranging.yaml")
    text = open(graph).read()
    text = text.replace(re.search(r"\n  Lc_m: [\d.]+", text).group(0), "\n  Lc_m: 0.19")
    open(graph, "w").write(text)
    cal = load("vergence_calibrate")
    result = cal.calibrate(graph, (0.3, 0.4, 0.5, 0.6, 0.7), hold_s=1.5)
    assert len(result["placements"]) == 5
    assert all(p["samples"] > 0 for p in result["placements"])
    assert result["lc_m"] == pytest.approx(LC, rel=0.01)
    done = cal.save(graph, result["lc_m"])
    assert done["changed"] == ["Lc_m"] and os.path.exists(done["backup"])
    saved = open(graph).read()
    # only that value's text changed: every other line, comments included, is the same
    old_lines, new_lines = text.splitlines(), saved.splitlines()
    assert len(old_lines) == len(new_lines)
    changed = [(a, b) for a, b in zip(old_lines, new_lines) if a != b]
    assert len(changed) == 1 and changed[0][0].startswith("  Lc_m: 0.19 ")
    assert changed[0][1] == changed[0][0].replace("0.19", str(round(result["lc_m"], 6)), 1)
    model = compile_file(graph)
    assert model.workspace_value(model.workspace["Lc_m"]) == pytest.approx(result["lc_m"],
                                                                           abs=1e-6)


@pytest.mark.slow
def test_study_writes_csv_and_png_and_errors_lie_within_the_step_bound(tmp_path):
    study = load("vergence_study")
    result = study.run_study(str(tmp_path), quick=False)
    for path in result["files"].values():
        assert os.path.getsize(path) > 0
    for row in result["ranging"]:
        assert row["valid_frames"] > 0
        assert abs(row["error_m"]) <= step_bound(row["actual_m"])
        assert row["bound_step_m"] == pytest.approx(step_bound(row["actual_m"]))
    smooth, raw = result["stability"]
    assert smooth["std_m"] < raw["std_m"]
    assert result["calibration"][-1]["lc_m"] == pytest.approx(LC, rel=0.01)
    assert all(math.isfinite(r["pid_s"]) and math.isfinite(r["fixed_step_s"])
               for r in result["recentre"])


DETECTION = os.path.join(REPO, "graphs", "subsystems", "vergence_detection.yaml")


def detect(write_graph, subsystem, flicker_amplitude, tolerance_dn=30.0):
    """The left camera's detection of the ball 0.8 m ahead on the midline of the
    simulated rig (its greenish background, 100 Hz flicker with banding): the last of 4
    frames' blob areas and smoothed error."""
    graph = write_graph(f"""
        servolink: 1
        rate: 0.05
        blocks:
          rig:
            type: SyntheticStereo
            params: {{resolution: [320, 240], baseline_m: 0.2, hfov_deg: 60,
                      background_color: [70, 125, 80],
                      flicker: {{amplitude: {flicker_amplitude}, frequency_hz: 100}},
                      objects: [{{color: green, radius_m: 0.03, position_m: [0.8, 0.0, 0.0]}}]}}
          det: {{subsystem: {subsystem}, params: {{tolerance_dn: {tolerance_dn}}}}}
        links:
          - rig.left -> det.image
        """)
    sim = Simulator(compile_file(graph), log=["det/blobs.areas", "det/smooth.y"])
    sim.run(steps=4)
    rec = sim.recorded()
    return list(rec["det/blobs.areas"][1][-1]), rec["det/smooth.y"][1][-1]


def test_detection_needs_its_flicker_filter_and_background_suppression(write_graph,
                                                                        tmp_path):
    # The left camera at y = +0.1 m sees the ball at u - cx = f 0.1 / 0.8 x 0.64 / (0.64 -
    # 0.03^2) = 34.69 px; its silhouette covers pi (f 0.03 / 0.8)^2 ~ 170 px.
    expect = 277.128 * 0.1 / 0.8 * 0.64 / (0.64 - 0.0009)
    areas, err = detect(write_graph, DETECTION, 0.3)
    assert err == pytest.approx(expect, abs=0.1) and areas == [pytest.approx(170, rel=0.05)]
    # Without suppression the greenish background passes the HSV band: one blob of the
    # whole frame, above the contour size limit, so nothing is found.
    areas, _err = detect(write_graph, DETECTION, 0.3, tolerance_dn=0.0)
    assert areas == []
    # Without the flicker filter the bright bands are farther than the tolerance from the
    # median colour, survive the suppression and win as the largest blob.
    text = open(DETECTION).read()
    unfiltered = tmp_path / "no_flicker_filter.yaml"
    unfiltered.write_text(text.replace("  deflicker: {type: FlickerFilter}\n", "")
                          .replace("  - image -> deflicker.image\n  - deflicker.image ->",
                                   "  - image ->"))
    areas, err = detect(write_graph, str(unfiltered), 0.3)
    assert areas[0] > 1000 and abs(err - expect) > 20
    areas, err = detect(write_graph, str(unfiltered), 0.0)  # no flicker: not needed
    assert err == pytest.approx(expect, abs=0.1)
