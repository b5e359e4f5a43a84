"""The servolink command, end to end in-process (and once as a real subprocess)."""
import json
import os
import subprocess
import sys

import numpy as np

from servolink.runtime.app.cli import main
from tests.paths import REPO

PID = os.path.join(REPO, "graphs", "pid_first_order.yaml")


def test_run_logs_npz_with_a_time_vector_per_signal(tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert main(["run", PID, "--duration", "1", "--log", str(out),
                 "--signals", "plant.y,show_rt.out"]) == 0
    data = np.load(out)
    assert sorted(data.files) == ["plant.y", "show_rt.out", "time:plant.y", "time:show_rt.out"]
    assert len(data["plant.y"]) == 101 and data["time:plant.y"][-1] == 1.0
    assert list(data["time:show_rt.out"]) == [0.0, 0.5, 1.0]  # the ZOH's own 0.5 s rate
    assert data["show_rt.out"][2] == data["plant.y"][100]


def test_run_logs_csv_in_long_format(tmp_path, capsys):
    out = tmp_path / "run.csv"
    assert main(["run", PID, "--steps", "3", "--log", str(out), "--signals", "setpoint.y"]) == 0
    lines = out.read_text().splitlines()
    assert lines == ["signal,time,value", "setpoint.y,0.0,0.0", "setpoint.y,0.01,0.0",
                     "setpoint.y,0.02,0.0"]


def test_default_log_is_every_non_image_signal(tmp_path, capsys):
    out = tmp_path / "all.npz"
    assert main(["run", PID, "--steps", "2", "--log", str(out)]) == 0
    names = {n for n in np.load(out).files if not n.startswith("time:")}
    assert names == {"setpoint.y", "error.y", "pid.u", "plant.y", "show_rt.out"}


def test_set_changes_a_run(tmp_path, capsys):
    out = tmp_path / "set.npz"
    assert main(["run", PID, "--steps", "60", "--set", "setpoint.final=2",
                 "--set", "setpoint.step_time=0", "--log", str(out),
                 "--signals", "setpoint.y"]) == 0
    assert np.load(out)["setpoint.y"][0] == 2.0


def test_check_prints_rates_order_transitions_and_tunables(capsys):
    assert main(["check", PID]) == 0
    out = capsys.readouterr().out
    assert "task 0: 0.01 s" in out and "task 1: 0.5 s" in out
    assert "show_rt: plant.y (0.01 s) -> 0.5 s  [ZOH]" in out
    assert "pid.P = 1.2" in out and "tau_s = 0.5  (workspace)" in out
    lines = out.splitlines()
    order = [line.split()[1] for line in lines if line[:5].strip().isdigit()]
    assert order.index("plant") < order.index("error") < order.index("pid")


def test_blocks_and_schema(capsys, tmp_path):
    assert main(["blocks"]) == 0
    listing = capsys.readouterr().out
    for name in ("DiscretePID", "Counter", "RateTransition", "UnitDelay", "Switch"):
        assert name in listing
    assert main(["blocks", "DiscretePID"]) == 0
    assert "anti_windup" in capsys.readouterr().out
    assert main(["blocks", "DiscretPID"]) == 2
    assert "did you mean 'DiscretePID'" in capsys.readouterr().err
    assert main(["schema", "-o", str(tmp_path / "s.json")]) == 0
    schema = json.loads((tmp_path / "s.json").read_text())
    assert "DiscretePID" in schema["$defs"]["block"]["properties"]["type"]["enum"]


def test_draw_writes_dot(tmp_path, capsys):
    out = tmp_path / "pid.dot"
    assert main(["draw", PID, "-o", str(out)]) == 0
    dot = out.read_text()
    assert dot.startswith('digraph "pid_first_order"')
    assert '"error" -> "pid"' in dot


def test_console_script_exit_status_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("servolink: 1\nblocks:\n  g: {type: Gian}\n")
    exe = os.path.join(os.path.dirname(sys.executable), "servolink")
    result = subprocess.run([exe, "check", str(bad)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2
    assert "bad.yaml:3: g: unknown block type 'Gian'" in result.stderr
    assert "did you mean 'Gain'" in result.stderr
    assert "Traceback" not in result.stderr
