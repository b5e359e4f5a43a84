"""Target profiles (`--target FILE`, runtime/target.py): the shipped profiles on stand-in
hardware (video files through StereoCamera's VideoCapture path, a loop:// serial port),
and the profile's mistakes reported at its own file and line."""
from __future__ import annotations

import os

import numpy as np
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.app.cli import main
from tests.paths import REPO

THESIS = os.path.join(REPO, "graphs", "red_object_localization.yaml")
PAN_LOOP = os.path.join(REPO, "graphs", "pan_servo_loop.yaml")
PI = os.path.join(REPO, "graphs", "targets", "pi.yaml")
SERVO_BOARD = os.path.join(REPO, "graphs", "targets", "pan_servo_board.yaml")

# two of the thesis's test positions (rig frame: x forward, y left, z up), in metres
BALLS = [(0.30, 0.08, 0.08), (0.75, -0.05, -0.046)]


@pytest.fixture(scope="module")
def stereo_videos(tmp_path_factory):
    """Lossless left/right videos of two red balls, as two webcams would deliver them."""
    folder = tmp_path_factory.mktemp("webcams")
    objects = ", ".join(f"{{color: red, radius_m: 0.02, position_m: [{x}, {y}, {z}]}}"
                        for x, y, z in BALLS)
    graph = folder / "film.yaml"
    graph.write_text(f"""servolink: 1
rate: 0.1
blocks:
  rig: {{type: SyntheticStereo, params: {{resolution: [320, 240], baseline_m: 0.0509,
        hfov_deg: 60, objects: [{objects}]}}}}
  left: {{type: VideoWriter, params: {{file: "{folder / 'left.mkv'}", codec: FFV1}}}}
  right: {{type: VideoWriter, params: {{file: "{folder / 'right.mkv'}", codec: FFV1}}}}
links:
  - rig.left -> left.frame
  - rig.right -> right.frame
""")
    Simulator(compile_file(str(graph))).run(steps=6)
    return folder / "left.mkv", folder / "right.mkv"


def test_pi_profile_runs_the_thesis_graph_from_two_cameras(stereo_videos, tmp_path,
                                                          monkeypatch):
    left, right = stereo_videos
    monkeypatch.chdir(tmp_path)  # the graph's video and snapshot go to out/ here
    model = compile_file(THESIS, {"rig.left_device": str(left),
                                  "rig.right_device": str(right)}, target=PI)
    assert type(model.by_path["rig"].block).__name__ == "StereoCamera"
    assert "report" not in model.by_path  # no ground truth from a camera
    assert model.by_path["rig"].where.file.endswith(os.path.join("targets", "pi.yaml"))
    sim = Simulator(model, log=["localize.xyz", "localize.count"])
    sim.run(steps=3)
    rec = sim.recorded()
    assert list(rec["localize.count"][1]) == [2, 2, 2]
    xyz = np.asarray(rec["localize.xyz"][1][-1])
    found = xyz[np.argsort(xyz[:, 0])]
    assert found == pytest.approx(np.array(BALLS), rel=0.01, abs=0.002)
    assert (tmp_path / "out" / "red_object_localization.mp4").is_file()


def test_servo_board_profile_adds_a_servo_following_the_controller(tmp_path, capsys):
    log = tmp_path / "pan.npz"
    # loop:// stands in for the board; the line protocol, as loop:// answers no handshake
    assert main(["run", PAN_LOOP, "--target", SERVO_BOARD, "--set", "pan.port=loop://",
                 "--set", "pan.protocol=line", "--steps", "40", "--log", str(log),
                 "--signals", "controller/quantize.y,pan.sent_deg"]) == 0
    with np.load(log) as data:
        command = data["controller/quantize.y"]  # the controller's angle_cmd_deg
        sent = data["pan.sent_deg"]
    assert command.shape == sent.shape == (40,)
    assert np.ptp(command) > 1.0  # the loop moved
    assert sent == pytest.approx(np.clip(command + 90.0, 30.0, 150.0))


def profile(tmp_path, text):
    path = tmp_path / "target.yaml"
    path.write_text(text)
    return str(path)


def error_of(tmp_path, text, graph=THESIS):
    with pytest.raises(GraphError) as info:
        compile_file(graph, target=profile(tmp_path, text))
    return info.value


def test_binding_a_block_the_graph_does_not_have_names_the_line_and_suggests(tmp_path):
    err = error_of(tmp_path, "servolink_target: 1\nbind:\n  rgi: {type: StereoCamera}\n")
    assert err.file.endswith("target.yaml") and err.line == 3
    assert "has no block 'rgi'" in str(err) and "rig" in (err.hint or "")


def test_a_bound_blocks_own_mistakes_are_at_the_profiles_line(tmp_path):
    err = error_of(tmp_path, "servolink_target: 1\nbind:\n  rig:\n    type: StereoCamra\n")
    assert err.file.endswith("target.yaml") and err.line == 4
    assert "StereoCamera" in (err.hint or "")
    err = error_of(tmp_path, "servolink_target: 1\nremove: [report]\nbind:\n  rig:\n"
                             "    type: StereoCamera\n    params: {left_device: a, "
                             "right_device: b, fps: -3}\n")
    assert err.file.endswith("target.yaml") and err.line == 6 and "fps" in str(err)


def test_a_bound_block_whose_ports_do_not_fit_the_graphs_links(tmp_path):
    # a single camera has `image`, not `left`/`right`: the graph's link says so
    err = error_of(tmp_path, "servolink_target: 1\nremove: [report]\nbind:\n"
                             "  rig: {type: CameraSource, params: {device: 0}}\n")
    assert err.file.endswith("red_object_localization.yaml") and err.line > 1
    assert "CameraSource 'rig' has no output 'left'" in str(err)
    assert "bound by the target profile" in str(err) and "target.yaml:4" in str(err)
    assert "image" in (err.hint or "")


def test_added_block_names_and_links_are_checked(tmp_path):
    err = error_of(tmp_path, "servolink_target: 1\nadd:\n  rig: {type: Constant}\n")
    assert err.line == 3 and "already has a block 'rig'" in str(err)
    assert "bind:" in (err.hint or "")
    err = error_of(tmp_path, "servolink_target: 1\nadd:\n  c: {type: Constant}\n"
                             "links:\n  - c.y -> nowhere.u\n")
    assert err.file.endswith("target.yaml") and err.line == 5 and "nowhere" in str(err)


def test_the_profiles_shape_is_checked(tmp_path):
    err = error_of(tmp_path, "bind: {}\n")
    assert "servolink_target: 1" in str(err) and err.line == 1
    err = error_of(tmp_path, "servolink_target: 2\n")
    assert "format 2 is not supported" in str(err)
    err = error_of(tmp_path, "servolink_target: 1\nbinds: {}\n")
    assert err.line == 2 and "bind" in (err.hint or "")
    err = error_of(tmp_path, "servolink_target: 1\nremove: report\n")
    assert "'remove' must be a list" in str(err)
    err = error_of(tmp_path, "servolink_target: 1\nremove: [reprot]\n")
    assert err.line == 2 and "report" in (err.hint or "")


def test_cli_target_errors_exit_2_without_a_traceback(tmp_path, capsys):
    assert main(["check", THESIS, "--target", str(tmp_path / "none.yaml")]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "Traceback" not in err
    bad = profile(tmp_path, "servolink_target: 1\nbind:\n  rgi: {type: StereoCamera}\n")
    assert main(["run", THESIS, "--target", bad, "--steps", "1"]) == 2
    err = capsys.readouterr().err
    assert "target.yaml:3" in err and "Traceback" not in err


def test_recorded_on_the_pi_replays_on_the_desktop_with_the_same_profile(
        stereo_videos, tmp_path, monkeypatch, capsys):
    left, right = stereo_videos
    monkeypatch.chdir(tmp_path)
    rec = tmp_path / "rec"
    assert main(["run", THESIS, "--target", PI, "--set", f"rig.left_device={left}",
                 "--set", f"rig.right_device={right}", "--steps", "4",
                 "--record", str(rec)]) == 0
    # the desktop has no such cameras: the profile's device paths are never opened
    assert main(["run", THESIS, "--target", PI, "--replay", str(rec),
                 "--log", str(tmp_path / "replayed.npz")]) == 0
    with np.load(rec / "signals.npz") as pi, np.load(tmp_path / "replayed.npz") as desk:
        assert pi["localize.count"].tolist() == [2, 2, 2, 2]
        assert np.array_equal(pi["localize.xyz"], desk["localize.xyz"])
