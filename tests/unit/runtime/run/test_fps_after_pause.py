"""TickStats.fps right after a pause: the rate of the ticks since the resume.

On the virtual clock of test_pacing: 30 ticks 0.1 s apart, a 3 s pause, then ticks 0.1 s
apart again. Before the fix the 50-stamp window spanned the pause (49 intervals over
4.9 + 3 s: about 6 ticks a second for the next 5 s of running at 10).
"""
import pytest

from servolink.runtime.run import pacing
from servolink.runtime.run.pacing import TickStats

from .test_pacing import VirtualTime, _sim


def test_fps_after_a_resume_is_the_running_rate(write_graph, monkeypatch):
    clock = VirtualTime()
    monkeypatch.setattr(pacing, "time", clock)
    stats = TickStats(_sim(write_graph, 0.1, block="Gain"))
    for k in range(30):
        clock.advance(0.1)
        stats.record(k, 0.001)
    assert stats.fps() == pytest.approx(10.0, rel=1e-12)
    clock.advance(3.0)  # paused
    for k in range(30, 33):  # three ticks after the resume: two intervals of 0.1 s
        stats.record(k, 0.001)
        clock.advance(0.1)
    assert stats.fps() == pytest.approx(10.0, rel=1e-12)
    # a single step while paused (one tick between two gaps) has no rate of its own
    clock.advance(3.0)
    stats.record(33, 0.001)
    assert stats.fps() == 0.0
