"""`servolink check --target` shows the bound graph without opening a device; `run` is
where a camera that cannot be opened is reported (the real console script, subprocesses)."""
import os
import subprocess
import sys

from tests.paths import GRAPHS

THESIS = os.path.join(GRAPHS, "red_object_localization.yaml")
PI = os.path.join(GRAPHS, "targets", "pi.yaml")
EXE = os.path.join(os.path.dirname(sys.executable), "servolink")


def _servolink(*args, cwd):
    return subprocess.run([EXE, *args], capture_output=True, text=True, cwd=cwd,
                          stdin=subprocess.DEVNULL, timeout=300)


def _no_cameras(tmp_path):
    left, right = tmp_path / "no-left-camera", tmp_path / "no-right-camera"
    return ["--set", f"rig.left_device={left}", "--set", f"rig.right_device={right}"], left


def test_check_with_the_pi_profile_opens_no_camera(tmp_path):
    # the profile as shipped: its by-id names are placeholders no machine has
    result = _servolink("check", THESIS, "--target", PI, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "cannot open" not in result.stderr
    order = {line.split()[1]: line.split()[2] for line in result.stdout.splitlines()
             if line[:5].strip().isdigit()}
    assert order["rig"] == "StereoCamera"  # bound by the profile
    assert "report" not in order  # removed by the profile
    assert "localize" in order and "overlay" in order
    # devices that certainly do not exist: still shown, not opened
    sets, _ = _no_cameras(tmp_path)
    result = _servolink("check", THESIS, "--target", PI, *sets, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "StereoCamera" in result.stdout


def test_run_with_the_same_missing_cameras_says_it_cannot_open_them(tmp_path):
    sets, left = _no_cameras(tmp_path)
    result = _servolink("run", THESIS, "--target", PI, *sets, "--steps", "1", cwd=tmp_path)
    assert result.returncode == 2
    assert f"rig: parameter 'left_device': cannot open camera '{left}': does not exist" \
        in result.stderr
    assert "Traceback" not in result.stderr
