"""servolink run --record DIR / --replay DIR on the thesis graph, and install-service."""
import os

import numpy as np
import pytest

from servolink.runtime.app.cli import main
from tests.paths import REPO

THESIS = os.path.join(REPO, "graphs", "red_object_localization.yaml")


def _outputs(tmp_path, tag):
    return ["--set", f"video.file={tmp_path}/{tag}.mp4", "--set", f"snapshot.folder={tmp_path}",
            "--set", f"report.csv={tmp_path}/{tag}.csv"]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rec")
    folder = tmp / "run1"
    assert main(["run", THESIS, "--steps", "20", "--record", str(folder)]
                + _outputs(tmp, "rec")) == 0
    return folder


def test_recording_holds_frames_timestamps_signals_and_manifest(recording):
    import yaml
    manifest = yaml.safe_load((recording / "recording.yaml").read_text())
    assert manifest["ticks"] == 20 and manifest["base_period"] == 0.1
    rig = manifest["sources"]["rig"]
    assert rig["type"] == "SyntheticStereo" and rig["hits"] == 20
    assert [o["name"] for o in rig["outputs"]] == ["left", "right", "truth", "visible"]
    names = sorted(os.listdir(recording / "rig"))
    assert names.count("timestamps.csv") == 1 and "values.npz" in names
    assert len([n for n in names if n.startswith("left_")]) == 20
    rows = (recording / "rig" / "timestamps.csv").read_text().splitlines()
    assert rows[0] == "hit,tick,model_time_s,wall_time_s" and len(rows) == 21
    assert rows[3].split(",")[:3] == ["2", "2", "0.2"]
    signals = np.load(recording / "signals.npz")
    assert "localize.xyz" in signals.files and "rig.left" not in signals.files


def test_replay_is_identical_tick_for_tick(recording, tmp_path):
    log = tmp_path / "replay.npz"
    # no --steps: the replay ends with the recording (EndOfRun), after 20 ticks
    assert main(["run", THESIS, "--replay", str(recording), "--log", str(log)]
                + _outputs(tmp_path, "replay")) == 0
    recorded, replayed = np.load(recording / "signals.npz"), np.load(log)
    for name in ("localize.xyz", "localize.count", "counter.count", "rig.truth"):
        assert np.array_equal(recorded[name], replayed[name], equal_nan=True), name
        assert np.array_equal(recorded[f"time:{name}"], replayed[f"time:{name}"]), name
    assert len(replayed["time:localize.xyz"]) == 20
    assert np.all(replayed["localize.count"] == 5)


def test_replay_with_a_different_parameter_changes_the_result(recording, tmp_path):
    log = tmp_path / "strict.npz"
    assert main(["run", THESIS, "--replay", str(recording), "--log", str(log),
                 "--set", "detect_left.sat=[250, 255]"] + _outputs(tmp_path, "strict")) == 0
    replayed = np.load(log)
    assert len(replayed["time:localize.count"]) == 20
    assert np.all(replayed["detect_left/blobs.count"] == 0)
    assert np.all(replayed["localize.count"] == 0)


def test_a_missing_recording_is_a_clear_error(tmp_path, capsys):
    assert main(["run", THESIS, "--replay", str(tmp_path / "nothing")]
                + _outputs(tmp_path, "x")) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["run", THESIS, "--replay", str(tmp_path / "empty")]) == 2
    assert "no recording.yaml" in capsys.readouterr().err


@pytest.mark.parametrize("damage", ["manifest", "frame", "values"])
def test_a_corrupt_recording_is_a_clear_error(recording, tmp_path, capsys, damage):
    import shutil
    copy = tmp_path / "copy"
    shutil.copytree(recording, copy)
    if damage == "manifest":
        (copy / "recording.yaml").write_text("servolink_recording: [1\n")
        expect = "manifest is corrupt"
    elif damage == "frame":
        os.remove(copy / "rig" / "right_0007.png")
        expect = "no right_0007.png"
    else:
        (copy / "rig" / "values.npz").write_bytes(b"garbage")
        expect = "values.npz"
    assert main(["run", THESIS, "--replay", str(copy)] + _outputs(tmp_path, "c")) == 2
    err = capsys.readouterr().err
    assert "error:" in err and expect in err, err


def test_record_and_replay_together_is_refused(tmp_path, capsys):
    assert main(["run", THESIS, "--record", str(tmp_path / "a"), "--replay",
                 str(tmp_path / "b")]) == 2
    assert "not both" in capsys.readouterr().err


def test_install_service_writes_a_user_unit(tmp_path, capsys):
    import sys
    unit = tmp_path / "thesis.service"
    assert main(["install-service", THESIS, "-o", str(unit), "--run-args=--mode realtime"]) == 0
    text = unit.read_text()
    lines = text.splitlines()
    exec_start = next(line for line in lines if line.startswith("ExecStart="))
    script = os.path.join(os.path.dirname(sys.executable), "servolink")
    runner = script if os.path.isfile(script) else sys.executable
    assert exec_start.startswith(f"ExecStart={runner}")
    assert exec_start.endswith(f"run {THESIS} --mode realtime")
    assert f"WorkingDirectory={os.getcwd()}" in lines  # outputs where it was typed
    assert "Restart=on-failure" in lines and "WantedBy=default.target" in lines
    assert lines[0] == "[Unit]" and "[Service]" in lines and "[Install]" in lines
    out = capsys.readouterr().out
    assert "systemctl --user daemon-reload" in out
    assert "systemctl --user enable --now thesis.service" in out  # named after -o


def test_install_service_makes_the_run_options_paths_absolute(tmp_path, monkeypatch):
    """The unit runs in its output folder: a relative --target would name another file."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "targets").mkdir()
    (tmp_path / "targets" / "pi.yaml").write_text("servolink_target: 1\n")
    unit = tmp_path / "pi.service"
    assert main(["install-service", THESIS, "-o", str(unit), "--run-args",
                 "--target targets/pi.yaml --mode realtime --log=out/run.npz "
                 "--set video.file=out/v.mp4"]) == 0
    exec_start = next(line for line in unit.read_text().splitlines()
                      if line.startswith("ExecStart="))
    assert exec_start.endswith(f"run {THESIS} --target {tmp_path / 'targets' / 'pi.yaml'} "
                               f"--mode realtime --log={tmp_path / 'out' / 'run.npz'} "
                               "--set video.file=out/v.mp4")


def test_install_service_system_unit_and_bad_name(tmp_path, capsys):
    unit = tmp_path / "rig.service"
    assert main(["install-service", THESIS, "-o", str(unit), "--system", "--name", "rig"]) == 0
    text = unit.read_text()
    assert "User=" in text and "WantedBy=multi-user.target" in text
    assert "sudo systemctl enable --now rig.service" in capsys.readouterr().out
    assert main(["install-service", THESIS, "-o", str(unit), "--name", "a b"]) == 2
    assert main(["install-service", str(tmp_path / "none.yaml"), "-o", str(unit)]) == 2
