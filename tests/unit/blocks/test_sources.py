"""Block-level tests of the sources family: Step, Sine, Clock (Constant lives with it)."""
import math

import pytest
from servolink.runtime.api import registry
from servolink.runtime.api.testing import make_block, simulate


def test_step_before_at_and_after_the_step_time():
    step = make_block("Step", Ts=0.1, step_time=0.3, initial=-1.0, final=5.0)
    # t = 0.0, 0.1, 0.2 are before; t = 0.3 is at the step (switches); 0.4, 0.5 after
    assert simulate(step, 6) == [-1.0, -1.0, -1.0, 5.0, 5.0, 5.0]


def test_step_defaults_switch_at_one_second():
    step = make_block("Step", Ts=0.5)
    assert simulate(step, 4) == [0.0, 0.0, 1.0, 1.0]


def test_step_tuned_final_value():
    step = make_block("Step", Ts=1.0, step_time=0.0, final=2.0)
    assert simulate(step, 1) == [2.0]
    step.final = 7.0
    step.params_changed({"final"})
    assert step.output() == 7.0


def test_sine_at_known_times():
    # y = 2 sin(pi t) + 1 at t = 0, 0.5, 1.0, 1.5: 1, 3, 1, -1
    sine = make_block("Sine", Ts=0.5, amplitude=2.0, frequency=math.pi, bias=1.0)
    assert simulate(sine, 4) == pytest.approx([1.0, 3.0, 1.0, -1.0], abs=1e-12)


def test_sine_phase():
    # phase pi/2 turns the sine into a cosine: cos(0) = 1, cos(pi/2) = 0
    sine = make_block("Sine", Ts=0.25, frequency=2 * math.pi, phase=math.pi / 2)
    assert simulate(sine, 2) == pytest.approx([1.0, 0.0], abs=1e-12)


def test_clock_is_exact_time():
    clock = make_block("Clock", Ts=0.1)
    assert simulate(clock, 4) == [0.0, 0.1, 0.2, 0.3]


def test_clock_far_into_a_run_does_not_drift():
    clock = make_block("Clock", Ts=0.1)
    clock.start()
    clock._clock.tick = 10**9
    assert clock.output() == 1e8


@pytest.mark.parametrize("name", ["Step", "Sine", "Clock"])
def test_datasheet(name):
    cls = registry.get(name)
    assert f"type: {name}" in cls.doc()
    assert cls.family == "sources" and cls.inputs == ()
