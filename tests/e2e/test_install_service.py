"""`servolink install-service`, the real console script in a subprocess: the printed
commands name the unit file -o wrote, --run-args are checked by run's own parser, and the
unit's working folder (where out/ lands) is the folder it was typed in or --output-dir."""
import os
import subprocess
import sys

from tests.paths import GRAPHS

THESIS = os.path.join(GRAPHS, "red_object_localization.yaml")
EXE = os.path.join(os.path.dirname(sys.executable), "servolink")


def _install(*args, cwd):
    # HOME in tmp: the default unit folder (~/.config/systemd/user) is never the real one
    env = {**os.environ, "HOME": str(cwd)}
    return subprocess.run([EXE, "install-service", THESIS, *args], capture_output=True,
                          text=True, cwd=cwd, env=env, stdin=subprocess.DEVNULL, timeout=120)


def _unit_lines(path):
    return path.read_text().splitlines()


def test_the_printed_commands_name_the_file_that_o_wrote(tmp_path):
    unit = tmp_path / "units" / "robot.service"
    result = _install("-o", str(unit), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert unit.is_file()
    home_units = tmp_path / ".config" / "systemd" / "user"
    assert result.stdout.splitlines()[:3] == [
        f"mkdir -p {home_units} && cp {unit} {home_units / 'robot.service'}",
        "systemctl --user daemon-reload",
        "systemctl --user enable --now robot.service"]
    assert "servolink-red_object_localization" not in result.stdout


def test_the_default_unit_file_is_enabled_by_its_own_name(tmp_path):
    result = _install(cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    unit = tmp_path / ".config" / "systemd" / "user" / "servolink-red_object_localization.service"
    assert unit.is_file()
    lines = result.stdout.splitlines()
    assert lines[0] == "systemctl --user daemon-reload"  # already in place: no copy
    assert lines[1] == "systemctl --user enable --now servolink-red_object_localization.service"


def test_o_and_name_that_disagree_are_refused(tmp_path):
    result = _install("-o", str(tmp_path / "a.service"), "--name", "b", cwd=tmp_path)
    assert result.returncode == 2
    assert "--name b and -o" in result.stderr and "two different units" in result.stderr
    result = _install("-o", str(tmp_path / "unit.txt"), cwd=tmp_path)
    assert result.returncode == 2 and "ends in .service" in result.stderr
    assert not list(tmp_path.glob("*.service")) and not (tmp_path / "unit.txt").exists()


def test_bad_run_args_are_refused_naming_the_argument(tmp_path):
    unit = tmp_path / "robot.service"
    cases = [("--mdoe realtime", "unrecognized arguments: --mdoe realtime"),
             ("--steps ten", "argument --steps: invalid int value: 'ten'"),
             ("--mode fast", "argument --mode: invalid choice: 'fast'"),
             ("other.yaml", "unrecognized arguments: other.yaml"),
             ("--target missing.yaml", "--target missing.yaml: no such file"),
             ("--mode 'realtime", "No closing quotation")]
    for run_args, message in cases:
        result = _install("-o", str(unit), f"--run-args={run_args}", cwd=tmp_path)
        assert result.returncode == 2, run_args
        assert message in result.stderr, (run_args, result.stderr)
        assert "Traceback" not in result.stderr
        assert not unit.exists()  # nothing written
    result = _install("-o", str(unit), "--run-args=--mode realtime --duration 3600",
                      cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    exec_start = next(x for x in _unit_lines(unit) if x.startswith("ExecStart="))
    assert exec_start.endswith(f"run {THESIS} --mode realtime --duration 3600")


def test_outputs_go_where_it_was_typed_or_to_output_dir(tmp_path):
    unit = tmp_path / "robot.service"
    result = _install("-o", str(unit), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert f"WorkingDirectory={tmp_path}" in _unit_lines(unit)  # not the graph's folder
    assert f"the service runs in {tmp_path}" in result.stderr
    state = tmp_path / "state" / "robot"
    result = _install("-o", str(unit), "--output-dir", "state/robot",
                      "--run-args=--log run.npz --record rec", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = _unit_lines(unit)
    assert state.is_dir()  # made, so systemd can chdir into it
    assert f"WorkingDirectory={state}" in lines
    exec_start = next(x for x in lines if x.startswith("ExecStart="))
    assert exec_start.endswith(f"run {THESIS} --log {state / 'run.npz'} --record {state / 'rec'}")


def test_a_token_never_goes_on_the_units_command_line(tmp_path):
    """Issue 11, item 3: --token is refused; a --tune off loopback gets a token file."""
    result = _install("--run-args=--tune 0.0.0.0:8080 --token s3cret", cwd=tmp_path)
    assert result.returncode == 2 and "--token" in result.stderr, result.stderr
    assert "s3cret" not in "".join(p.read_text() for p in tmp_path.rglob("*.service"))
    unit = tmp_path / "robot.service"
    result = _install("-o", str(unit), "--run-args=--tune 0.0.0.0:8080", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    token_file = tmp_path / ".config" / "servolink" / "robot.token"
    exec_start = next(line for line in _unit_lines(unit) if line.startswith("ExecStart="))
    assert exec_start.endswith(f"--tune 0.0.0.0:8080 --token-file {token_file}"), exec_start
    assert f"cat {token_file}" in result.stdout
    result = _install("-o", str(unit), "--run-args=--tune 127.0.0.1:8080", cwd=tmp_path)
    assert "--token-file" not in unit.read_text()  # loopback: no token needed
