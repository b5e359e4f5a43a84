"""The blocks the vergence graph adds: ServoPlant (blocks/sim/servo_plant.py), FlickerFilter
and BackgroundSuppression (blocks/vision/). Expected values are worked out by hand in the
comments, or computed here with numpy from the definition."""
import math

import numpy as np
import pytest
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate


def test_servo_plant_quantizes_delays_and_rate_limits_by_hand():
    # Ts 0.05 s, delay 0.1 s = 2 ticks, 100 deg/s = 5 deg a tick, step 0.5 deg, from 90.
    # Commands 100.3 (-> 100.5 on the grid) at ticks 0..5. The shaft is the output of the
    # state: ticks 0-2 read 90 (the delay line holds two 90s, then update 2 starts the
    # move), then 95, 100, 100.5, 100.5.
    plant = make_block("ServoPlant", Ts=0.05, step_deg=0.5, max_rate_deg_s=100.0,
                       delay_s=0.1, initial_deg=90.0)
    got = simulate(plant, [(100.3,)] * 7)
    assert got == [90.0, 90.0, 90.0, 95.0, 100.0, 100.5, 100.5]


def test_servo_plant_clamps_to_travel_and_rounds_ties_away_from_zero():
    # no delay, no rate limit: the shaft shows each command one tick later.
    plant = make_block("ServoPlant", Ts=0.05, step_deg=0.5, max_rate_deg_s=math.inf,
                       delay_s=0.0, min_deg=10.0, max_deg=170.0, initial_deg=90.0)
    got = simulate(plant, [(45.25,), (200.0,), (-5.0,), (33.74,), (33.74,)])
    # 45.25 / 0.5 = 90.5 -> 91 steps = 45.5; 200 -> 170; -5 -> 10; 33.74 -> 67.48 -> 33.5
    assert got == [90.0, 45.5, 170.0, 10.0, 33.5]


def test_servo_plant_output_does_not_feed_through():
    plant = make_block("ServoPlant", Ts=0.05)
    assert plant.inputs[0].feedthrough is False  # the camera loop needs no UnitDelay


def test_servo_plant_bad_travel_names_the_parameter():
    with pytest.raises(GraphError) as err:
        make_block("ServoPlant", Ts=0.05, min_deg=120.0, max_deg=60.0)
    assert err.value.param == "min_deg"


def banded(image, gain):
    return np.clip(image.astype(np.float64) * gain[:, None, None] + 0.5, 0, 255).astype(np.uint8)


def test_flicker_filter_undoes_a_row_gain():
    # A grey frame with a green square, multiplied row by row by 1 + 0.3 sin(...): after
    # the filter every row's grey level is the median of the row medians again, and the
    # square's pixels are back within rounding of their unbanded values.
    clean = np.full((60, 80, 3), (70, 125, 80), np.uint8)
    clean[20:35, 30:45] = (40, 170, 40)
    rows = np.arange(60)
    gain = 1.0 + 0.3 * np.sin(2 * math.pi * rows / 23.0)
    filt = make_block("FlickerFilter", Ts=0.05)
    out = filt.output(banded(clean, gain))
    grey = out[:, 0].astype(float)  # column 0 is background in every row
    assert np.ptp(grey[:, 1]) <= 2.0  # green channel: 125 x (0.7 .. 1.3) before
    # the level it restores is the median gain's: scale the clean frame by it
    level = np.median(np.round(125 * gain)) / 125
    expect = clean.astype(float) * level
    assert np.abs(out.astype(float) - expect).max() <= 2.5
    assert np.ptp(banded(clean, gain)[:, 0, 1].astype(float)) > 60  # it was banded


def test_background_suppression_blacks_out_the_median_colour_only():
    img = np.full((40, 50, 3), (70, 125, 80), np.uint8)
    rng = np.random.default_rng(1)
    img = np.clip(img + rng.normal(0, 4, img.shape), 0, 255).astype(np.uint8)
    img[10:20, 10:20] = (40, 170, 40)  # the object: 45 DN from the background in green
    block = make_block("BackgroundSuppression", Ts=0.05, tolerance=30.0)
    out = block.output(img)
    assert (out[10:20, 10:20] == (40, 170, 40)).all()
    background = np.ones((40, 50), bool)
    background[10:20, 10:20] = False
    # noise of 4 DN stays within 30 of the median everywhere but in a few far tails
    assert (out[background] == 0).all(axis=1).mean() > 0.999


def test_background_suppression_rejects_a_grey_image():
    block = make_block("BackgroundSuppression", Ts=0.05)
    with pytest.raises(GraphError, match="uint8 BGR"):
        block.output(np.zeros((4, 4), np.uint8))
