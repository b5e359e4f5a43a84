"""Variable communication steps (issue 12, item 3): the exported FMU declares
canHandleVariableCommunicationStepSize, and doStep(t, h) runs the ticks whose grid time
k * T lies in [t, t + h), whatever h is (a grid point within floating-point noise of t + h
counts as t + h). The controller's base period T is 0.01 s; tick k reads the input set
before the step that reaches it, and the outputs after a step are those of the last tick
run, so after n ticks the output equals the Python simulation's u[n - 1] bit for bit."""
from __future__ import annotations


import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.fmi1 import FMICallException  # noqa: E402

from servolink.codegen.fmi import export_fmu  # noqa: E402

from .test_fmu_export import (CONTROLLER, FMI_ERROR, HAVE_CC, LOOP, Slave, unzip_each,  # noqa: E402
                              python_run, same_bits)

pytestmark = pytest.mark.skipif(not HAVE_CC, reason="no C compiler")
T = 0.01


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("fmu_variable_step")
    (root / "pi.yaml").write_text(CONTROLLER)
    (root / "loop.yaml").write_text(LOOP)
    return root


@pytest.fixture(scope="module")
def fmus(folder):
    return {v: export_fmu(str(folder / "loop.yaml"), "controller",
                          str(folder / f"controller_fmi{v}.fmu"), fmi=v) for v in (2, 3)}


@pytest.fixture(scope="module")
def unzipped(fmus, tmp_path_factory):
    return unzip_each(fmus, tmp_path_factory, "variable_step_unzipped")


@pytest.fixture(scope="module")
def reference(folder):
    return python_run(folder / "loop.yaml", steps=140)


def run_points(slave, points, expected, e):
    """doStep from each communication point to the next; before a step the input is the
    one of the next tick to run (expected[i] ticks done before step i), after it the
    output must be the Python output of the last tick run. Returns the outputs."""
    got = []
    for i in range(len(points) - 1):
        slave.set("e", e[expected[i]])
        slave.fmu.doStep(points[i], points[i + 1] - points[i])
        got.append(slave.get("u"))
    return np.array(got)


def check(got, expected, u, initial):
    want = np.array([u[n - 1] if n > 0 else initial for n in expected[1:]])
    assert same_bits(got, want)


@pytest.mark.parametrize("fmi", [2, 3])
def test_stop_time_off_the_grid(fmus, reference, fmi):
    """simulate_fmu to 1.005 s with output_interval T: the last step is 0.004999... s."""
    e, u = reference
    times = np.repeat(np.arange(len(e)) * T, 2)[1:]  # an input event at every grid point
    values = np.repeat(e, 2)[:-1]
    signal = np.array(list(zip(times, values)), dtype=[("time", float), ("e", float)])
    result = fmpy.simulate_fmu(fmus[fmi], stop_time=1.005, output_interval=T, input=signal,
                               output=["u"])
    t = result["time"]
    assert t[-1] == pytest.approx(1.005) and t[-2] == pytest.approx(1.0)
    assert len(t) == 102
    # at (k + 1) T the output is tick k's; at 1.005 that of tick 100 (the tick at 1.0)
    assert same_bits(result["u"][1:], u[:101])


@pytest.mark.parametrize("fmi", [2, 3])
def test_odd_steps_match_native_steps(unzipped, reference, fmi):
    e, u = reference
    slave = Slave(unzipped[fmi], fmi)
    slave.initialize()
    initial = slave.get("u")
    # 0.003, 0.004, 0.003 repeated: the first step of each triple reaches the next tick
    points = [0.0, 0.003, 0.007, 0.01, 0.013, 0.017, 0.02, 0.023, 0.027, 0.03]
    expected = [0, 1, 1, 1, 2, 2, 2, 3, 3, 3]
    check(run_points(slave, points, expected, e), expected, u, initial)
    # an input event at 0.0333 s, back on the grid, ends a hair before or after a grid
    # point (they count as the grid point), then half ticks
    points = [0.03, 0.0333, 0.04, 0.05, 0.0599999999, 0.0700000000001, 0.08, 0.085, 0.09]
    expected = [3, 4, 4, 5, 6, 7, 8, 9, 9]
    got = run_points(slave, points, expected, e)
    check(got, expected, u, initial)
    slave.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_third_of_a_tick_steps_do_not_drift(unzipped, reference, fmi):
    """h = T / 3 with t accumulated (t += h, floating-point noise and all) for 360 steps:
    after step n, ceil((n + 1) / 3) ticks have run."""
    e, u = reference
    slave = Slave(unzipped[fmi], fmi)
    slave.initialize()
    initial = slave.get("u")
    h = T / 3
    points = [0.0]
    for _ in range(360):
        points.append(points[-1] + h)
    expected = [(n + 2) // 3 for n in range(361)]
    assert expected[:7] == [0, 1, 1, 1, 2, 2, 2]
    got = run_points(slave, points, expected, e)
    check(got, expected, u, initial)
    assert expected[-1] == 120
    if fmi == 3:
        assert slave.get("time") == points[-1]
    slave.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_four_tenths_then_six_tenths_reach_one_tick(unzipped, reference, fmi):
    e, u = reference
    slave = Slave(unzipped[fmi], fmi)
    slave.initialize()
    slave.set("e", e[0])
    slave.fmu.doStep(0.0, 0.4 * T)  # [0, 0.4 T) holds the tick at 0
    assert slave.get("u") == u[0]
    state = slave.fmu.getFMUState()
    slave.set("e", e[1])
    slave.fmu.doStep(0.4 * T, 0.6 * T)  # [0.4 T, T): none, outputs unchanged
    assert slave.get("u") == u[0]
    slave.fmu.doStep(0.4 * T + 0.6 * T, T)  # the tick at T
    assert slave.get("u") == u[1]
    # the FMU state carries the communication time: back at 0.4 T, on again from there
    slave.fmu.setFMUState(state)
    slave.set("e", e[1])  # the state holds the inputs too
    slave.fmu.doStep(0.4 * T, 0.6 * T)
    slave.fmu.doStep(T, T)
    assert slave.get("u") == u[1]
    slave.fmu.freeFMUState(state)
    slave.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_bad_steps_are_still_errors(unzipped, fmi):
    slave = Slave(unzipped[fmi], fmi)
    slave.initialize()
    slave.fmu.doStep(0.0, 0.4 * T)
    for t, h in [(0.0, T), (0.5 * T, T), (0.4 * T, 0.0), (0.4 * T, -T),
                 (0.4 * T, float("nan")), (0.4 * T, float("inf"))]:
        with pytest.raises(FMICallException) as info:
            slave.fmu.doStep(t, h)
        assert info.value.status == FMI_ERROR
    assert any("communication point" in line for line in slave.log)
    assert any("not a positive finite step" in line for line in slave.log)
    slave.fmu.doStep(0.4 * T, 0.6 * T)  # nothing was changed by the refused calls
    slave.close()
