"""Settling: the first tick from which |u| stays within the bound, worked out by hand on
short sequences (Ts = 0.1 s: tick k is at t = k / 10)."""
import math

import numpy as np
import pytest

from servolink.runtime.api.testing import make_block


def feed(block, values):
    out = []
    for k, u in enumerate(values):
        block._clock.tick = k
        out.append(block.output(u))
    return out


def test_the_settling_time_is_where_u_enters_the_bound_for_good(capsys):
    # relative 0.1 of the first |u| = 1: within at ticks 2, 4, 5, 6 -> settled at 0.4 s
    block = make_block("Settling", threshold=0.1, hold_s=0.2, label="|e|")
    block.start()
    out = feed(block, [1.0, 0.5, 0.05, 0.2, 0.09, -0.08, 0.01])
    assert [o[0] for o in out[:4]] == [pytest.approx(x, nan_ok=True) for x in
                                       (math.nan, math.nan, 0.2, math.nan)]
    assert [o[0] for o in out[4:]] == pytest.approx([0.4, 0.4, 0.4])
    assert [o[1] for o in out] == [False] * 6 + [True]  # 0.6 - 0.4 >= hold_s 0.2
    block.stop()
    assert capsys.readouterr().out == "|e|: settled at t = 0.4 s (|e| from 1 to 0.01)\n"


def test_a_vector_counts_by_its_norm_and_an_absolute_bound():
    block = make_block("Settling", threshold=0.5, relative=False, quiet=True)
    block.start()
    out = feed(block, [np.array([3.0, 4.0]), np.array([0.3, 0.4])])  # norms 5 and 0.5
    assert math.isnan(out[0][0]) and out[1][0] == pytest.approx(0.1)


def test_divergence_and_not_settling_are_said():
    block = make_block("Settling", divergence=10.0, quiet=True)
    block.start()
    out = feed(block, [1.0, 5.0, 20.0, 0.001])
    assert [o[2] for o in out] == [False, False, True, True]  # 20 > 10 x 1, and it stays said
    assert block.summary().startswith("test_settling: diverged at t = 0.2 s")
    block = make_block("Settling", quiet=True)
    block.start()
    feed(block, [1.0, 0.5, float("nan")])
    assert "diverged at t = 0.2 s" in block.summary()  # not finite
    block = make_block("Settling", quiet=True)
    block.start()
    feed(block, [1.0, 0.5, 0.2])
    assert block.summary() == ("test_settling: not settled by t = 0.2 s "
                               "(test_settling from 1 to 0.2)")
