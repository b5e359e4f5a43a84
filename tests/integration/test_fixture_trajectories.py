"""Shipped closed loops against long expected trajectories kept as fixture files.

The fixtures in tests/fixtures/ are computed by plain scripts beside them that import
nothing from servolink: they step the difference equations of docs/semantics.md (PID-3,
PID-5, PID-6, PID-8; ST-6, ST-7) and of the block reference sample by sample, with the
numbers read from the graph files. Each fixture is also checked to be exactly what its
script writes today, so the committed file cannot drift from the script.

Tolerance: rtol 0, atol 1e-12. The scripts write the PID derivative term in PID-3's order,
d = g*N*(D*e - xF); DiscretePID folds the coefficients and computes (g*N*D)*e - (g*N)*xF,
which rounds differently in the last bit. The measured differences are at most 5.6e-16
(pid_first_order) and 1.5e-14 (pan loop, values near 100), confined to the signals
downstream of the PID's output before the plant; every other signal (the quantized servo
command included) is bit-identical.
"""
import csv
import importlib.util
import os

import numpy as np
import pytest

from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator
from tests.paths import GRAPHS, REPO

FIXTURES = os.path.join(REPO, "tests", "fixtures")
ATOL = 1e-12


def _script(name):
    """Load tests/fixtures/<name>.py (not a package: the scripts run on their own)."""
    spec = importlib.util.spec_from_file_location(name, os.path.join(FIXTURES, name + ".py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in row] for row in rows[1:]])


def _compare(sim, header, expected):
    assert header[0] == "time"
    rec = sim.recorded()
    for j, name in enumerate(header[1:], start=1):
        t, values = rec[name]
        assert len(values) == len(expected), name
        np.testing.assert_array_equal(t, expected[:, 0], err_msg=f"{name}: times")
        np.testing.assert_allclose(np.array(values, dtype=float), expected[:, j],
                                   rtol=0, atol=ATOL, err_msg=name)


def test_pid_first_order_matches_its_fixture():
    """graphs/pid_first_order.yaml for 5 s (501 ticks) against
    tests/fixtures/pid_first_order.csv, which tests/fixtures/make_pid_first_order.py made
    without servolink. Regenerate it (only after an intended change of the graph or of
    the semantics) with `.venv/bin/python tests/fixtures/make_pid_first_order.py`."""
    header, expected = _read(os.path.join(FIXTURES, "pid_first_order.csv"))
    assert header[1:] == ["setpoint.y", "error.y", "pid.u", "plant.y"]
    sim = Simulator(compile_file(os.path.join(GRAPHS, "pid_first_order.yaml")),
                    log=header[1:])
    sim.run(duration=5.0)
    _compare(sim, header, expected)
    # The step arrives at tick 50 (t = 0.5 s). The unit step never reaches the +-5 output
    # limits (the peak is P + N*D = 2.2 at the step), so clamping is not exercised here;
    # the pan loop's "limits" scenario below exercises it.
    assert expected[50, 1] == 1.0 and expected[49, 1] == 0.0
    assert np.max(np.abs(expected[:, 3])) < 5.0


def test_pid_first_order_fixture_is_what_its_script_writes(tmp_path):
    """tests/fixtures/pid_first_order.csv is byte for byte the output of
    tests/fixtures/make_pid_first_order.py as it is now."""
    make = _script("make_pid_first_order")
    out = tmp_path / "pid_first_order.csv"
    make.write_csv(str(out), make.trajectory())
    with open(os.path.join(FIXTURES, "pid_first_order.csv")) as f:
        assert out.read_text() == f.read()


@pytest.mark.parametrize("scenario", ["step", "limits"])
def test_pan_servo_loop_matches_its_fixture(scenario):
    """graphs/pan_servo_loop.yaml (with graphs/subsystems/pan_controller.yaml) against
    tests/fixtures/pan_servo_loop_<scenario>.csv, which
    tests/fixtures/make_pan_servo_loop.py made without servolink; the scenario's
    overrides (as --set) and tick count are in that script's SCENARIOS. Regenerate both
    files (only after an intended change) with
    `.venv/bin/python tests/fixtures/make_pan_servo_loop.py`."""
    make = _script("make_pan_servo_loop")
    sets, ticks = make.SCENARIOS[scenario]
    header, expected = _read(make.csv_path(scenario))
    assert header[1:] == list(make.SIGNALS)
    sim = Simulator(compile_file(os.path.join(GRAPHS, "pan_servo_loop.yaml"), sets or None),
                    log=header[1:])
    sim.run(steps=ticks)
    _compare(sim, header, expected)
    col = {name: expected[:, j] for j, name in enumerate(header)}
    if scenario == "limits":  # what the scenario is for: every limit is reached
        assert np.any(np.abs(col["image_edge.y"]) == 320.0)
        assert np.any(np.abs(col["controller/pid.u"]) == 100.0)
        assert np.any(np.abs(col["controller/range.y"]) == 90.0)
        assert np.any(col["controller/windup.y"] == 1.0)


def test_pan_servo_loop_fixtures_are_what_the_script_writes(tmp_path):
    """tests/fixtures/pan_servo_loop_*.csv are byte for byte the output of
    tests/fixtures/make_pan_servo_loop.py as it is now."""
    make = _script("make_pan_servo_loop")
    for scenario in make.SCENARIOS:
        out = tmp_path / f"{scenario}.csv"
        make.write_csv(str(out), make.trajectory(scenario))
        with open(make.csv_path(scenario)) as f:
            assert out.read_text() == f.read(), scenario
