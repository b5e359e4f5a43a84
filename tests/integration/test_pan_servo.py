"""The Quantizer block and the pan-servo controller example (graphs/pan_servo_loop.yaml
with graphs/subsystems/pan_controller.yaml), checked against hand-worked numbers."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api.testing import make_block, simulate
from tests.paths import REPO

ROOT = REPO
LOOP = os.path.join(ROOT, "graphs", "pan_servo_loop.yaml")
FRAME = 0.05
PX_PER_DEG = 554.2562584220407 * math.pi / 180  # f_px * pi / 180


# -- Quantizer ---------------------------------------------------------------------------

def test_quantizer_rounds_to_the_interval():
    block = make_block("Quantizer", interval=0.5)
    got = simulate(block, [(u,) for u in (0.0, 0.1, 0.26, -0.26, 3.7725, 89.9, -1.0)])
    assert got == [0.0, 0.0, 0.5, -0.5, 4.0, 90.0, -1.0]


@pytest.mark.parametrize("u, away, even", [
    (0.25, 0.5, 0.0), (-0.25, -0.5, -0.0), (0.75, 1.0, 1.0), (1.25, 1.5, 1.0),
    (-1.25, -1.5, -1.0), (2.0, 2.0, 2.0)])
def test_quantizer_ties(u, away, even):
    assert simulate(make_block("Quantizer", interval=0.5), [(u,)]) == [away]
    assert simulate(make_block("Quantizer", interval=0.5, rounding="half_even"),
                    [(u,)]) == [even]


def test_quantizer_half_away_is_exact_like_c_round():
    # floor(x + 0.5) would give 1.0 here; C round() gives 0.0
    x = 0.49999999999999994
    assert simulate(make_block("Quantizer", interval=1.0), [(x,)]) == [0.0]
    assert simulate(make_block("Quantizer", interval=1.0), [(2.5,), (-2.5,)]) == [3.0, -3.0]


def test_quantizer_arrays_inf_nan():
    block = make_block("Quantizer", interval=0.5)
    (y,) = simulate(block, [(np.array([0.25, -0.25, 1.1, -1.1]),)])
    assert y.tolist() == [0.5, -0.5, 1.0, -1.0]
    got = simulate(block, [(math.inf,), (-math.inf,), (math.nan,)])
    assert got[0] == math.inf and got[1] == -math.inf and math.isnan(got[2])


def test_quantizer_interval_must_be_positive():
    with pytest.raises(GraphError, match="interval"):
        make_block("Quantizer", interval=0.0)


# -- the closed loop ------------------------------------------------------------------------

def run_loop(steps=200, sets=None, extra_log=()):
    model = compile_file(LOOP, sets)
    log = ["controller/quantize.y", "servo.y", "target.y", "frame_delay.y", *extra_log]
    sim = Simulator(model, log=log)
    sim.run(steps=steps)
    return {name: np.array(values, dtype=float)
            for name, (_, values) in sim.recorded().items()}, model


def test_command_is_always_a_half_degree_step_within_the_range():
    for sets in (None, {"sine_amp_deg": 150.0, "sine_w": 0.5, "target_step_deg": 0.0},
                 {"target_step_deg": 17.3, "sine_amp_deg": 5.0, "sine_w": 2.0}):
        rec, _ = run_loop(400, sets)
        cmd = rec["controller/quantize.y"]
        assert np.all(cmd * 2 == np.round(cmd * 2))
        assert cmd.min() >= -90.0 and cmd.max() <= 90.0


def test_first_frames_after_the_step_by_hand():
    rec, _ = run_loop(20)
    cmd, cam = rec["controller/quantize.y"], rec["servo.y"]
    # The target steps to 20 deg at t = 0.5 s (tick 10); the camera is at 0, so the image
    # shows 20 * px_per_deg = 193.5 px, delivered one frame later (tick 11).
    e = 20.0 * PX_PER_DEG
    assert rec["frame_delay.y"][10] == 0.0 and rec["frame_delay.y"][11] == pytest.approx(e)
    # Tick 11: rate = P e + xI + N (D e - xF) = 0.3 e + 0 + 10 (0.004 e) = 65.78 deg/s;
    # angle = 0 + 0.05 * rate = 3.29 deg -> quantized to 3.5.
    rate = 0.3 * e + 10 * 0.004 * e
    assert FRAME * rate == pytest.approx(3.289, abs=1e-3)
    assert list(cmd[:11]) == [0.0] * 11 and cmd[11] == 3.5
    # The servo (exact ZOH lag, a = exp(-0.05/0.1)) answers one frame later.
    a = math.exp(-FRAME / 0.1)
    assert cam[11] == 0.0 and cam[12] == pytest.approx((1 - a) * 3.5, rel=1e-12)
    assert cam[13] == pytest.approx(a * cam[12] + (1 - a) * cmd[12], rel=1e-12)


def test_step_settles_with_little_overshoot():
    rec, _ = run_loop(200)
    cam, cmd = rec["servo.y"], rec["controller/quantize.y"]
    t = np.arange(len(cam)) * FRAME
    assert cam.max() <= 20.5 + 1e-9  # overshoot at most one servo step
    late = t >= 1.5 + 1e-9  # 1 s after the step
    assert np.all(np.abs(cam[late] - 20.0) <= 0.5 + 1e-9)
    # Integral action against a quantized actuator: the command may hunt between the two
    # servo steps next to the target, never further.
    assert set(cmd[late]) <= {20.0, 20.5}


def test_no_windup_at_the_range_limit():
    """A target swinging to +-150 deg drives the servo into its +-90 deg limit. While the
    angle sits on the limit and the error pushes outward, the PID's level reset holds its
    integrator at 0: the pan rate is just P e + the filtered D term (constant once the
    error is clipped at the image edge), and the camera leaves the limit within two
    frames of the (one frame late) error changing sign. Without the reset
    (reset_on: none) the integrator winds up and the camera sticks to the limit longer."""
    sets = {"sine_amp_deg": 150.0, "sine_w": 0.5, "target_step_deg": 0.0}

    def scenario(extra):
        rec, _ = run_loop(140, {**sets, **extra}, ["controller/pid.u", "controller/windup.y"])
        err, cmd, rate = rec["frame_delay.y"], rec["controller/quantize.y"], rec["controller/pid.u"]
        k_hit = next(k for k in range(len(cmd)) if cmd[k] == 90.0)
        k_sign = next(k for k in range(k_hit, len(err)) if err[k] < 0)
        k_out = next(k for k in range(k_hit, len(cmd)) if cmd[k] < 90)
        return rate, err, rec["controller/windup.y"], k_hit, k_sign, k_out

    rate, err, windup, k_hit, k_sign, k_out = scenario({})
    assert k_sign - k_hit > 40  # held at the limit for over 2 s
    held = slice(k_hit + 1, k_sign)
    assert np.all(windup[held] == 1)
    # Integrator held at 0: rate = P e + d; with e clipped at 320 px and the filter
    # state held at 0 too, d = N D e: rate = (0.3 + 10 * 0.004) * 320 = 108.8 deg/s.
    clipped = err[held] == 320.0
    assert rate[held][clipped] == pytest.approx(0.34 * 320.0, rel=1e-12)
    assert k_out - k_sign <= 1
    rate0, _, _, _, k_sign0, k_out0 = scenario({"controller/pid.reset_on": "none"})
    assert k_sign0 == k_sign
    # wound up: I * integral of 320 px over ~3.5 s = ~8 deg/s more, one second before
    assert rate0[k_sign - 20] > rate[k_sign - 20] + 5.0
    assert k_out0 - k_sign0 >= 3


def test_the_controller_blocks_are_the_exportable_kind():
    _, model = run_loop(1)
    types = {cb.block.type_name for cb in model.blocks if cb.path.startswith("controller/")}
    assert types == {"DiscretePID", "Gain", "Sum", "Saturation", "UnitDelay", "Quantizer",
                     "Constant", "Relational", "Product"}
    assert model.instance_ports["controller"]["inputs"].keys() == {"err_px"}
    assert model.instance_ports["controller"]["outputs"].keys() == {"angle_cmd_deg"}
