"""Counts in messages take the noun's number: '1 overrun', '2 overruns', '0 ticks'."""
import os

from servolink.runtime.api.text import counted
from servolink.runtime.app.cli import main
from servolink.runtime.app.report import describe
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.pacing import TickStats
from servolink.runtime.run.scheduler import Simulator
from tests.paths import GRAPHS

ONE_SINE = """
servolink: 1
name: one_sine
rate: 0.1
blocks:
  s: {type: Sine}
"""


def test_counted_takes_the_number_of_the_count():
    assert counted(0, "tick") == "0 ticks"
    assert counted(1, "overrun") == "1 overrun"
    assert counted(2, "overrun") == "2 overruns"
    assert counted(1, "stale tick") == "1 stale tick"
    assert counted(3, "stale tick") == "3 stale ticks"
    assert counted(2, "entry", "entries") == "2 entries"
    assert counted(1, "entry", "entries") == "1 entry"


def test_the_real_time_summary_says_1_overrun(write_graph):
    sim = Simulator(compile_file(write_graph(ONE_SINE)))
    stats = TickStats(sim)
    stats.record(0, 0.002)  # one tick of 2 ms (the scheduler's call after tick 0)
    stats.overrun(0, 1)  # it ended after the next release: one overrun, one release skipped
    lines = stats.summary().splitlines()
    assert lines[0] == "real time: 1 tick, 1 release skipped"
    assert lines[1] == "  rate 0.1 s: tick median 2.000 ms, p99 2.000 ms, 1 overrun"
    stats.record(1, 0.002)
    stats.overrun(1, 2)
    lines = stats.summary().splitlines()
    assert lines[0] == "real time: 2 ticks, 3 releases skipped"
    assert lines[1].endswith(", 2 overruns")


def test_check_and_run_say_1_block_1_rate_1_tick(write_graph, capsys):
    text = describe(compile_file(write_graph(ONE_SINE)))
    assert text.splitlines()[0] == "one_sine: 1 block, base tick 0.1 s, 1 rate"
    assert "every 1 tick  (1 block)" in text
    pid = os.path.join(GRAPHS, "pid_first_order.yaml")
    assert main(["run", pid, "--steps", "1"]) == 0
    assert "pid_first_order: ran 1 tick of 0.01 s (t = 0 .. 0 s)" in capsys.readouterr().err
