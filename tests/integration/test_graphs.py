"""The shipped example graphs, against results worked out by hand."""
import os

import numpy as np

from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.app.cli import main
from tests.paths import GRAPHS



def test_counter_from_primitives_counts_like_counter_limited():
    # CT-A with uplimit 3 (objects = 4): 0 1 2 3 0 1 2 3 0 1 at the 1 Hz hits.
    sim = Simulator(compile_file(os.path.join(GRAPHS, "counter_primitives.yaml")),
                    log=["count.y", "to_fast.out"])
    sim.run(duration=9.0)
    t, counts = sim.recorded()["count.y"]
    assert list(np.round(t, 9)) == [float(k) for k in range(10)]
    assert [float(c) for c in counts] == [0, 1, 2, 3, 0, 1, 2, 3, 0, 1]
    # Behind the slow -> fast 1/z the fast side sees each count one second late.
    t, fast = sim.recorded()["to_fast.out"]
    assert [float(v) for v in fast[:10]] == [0.0] * 10
    assert [float(v) for v in fast[10:21:10]] == [0.0, 1.0]
    assert float(fast[35]) == 2.0


def test_counter_without_delay_reports_the_loop(capsys):
    assert main(["check", os.path.join(GRAPHS, "counter_primitives_no_delay.yaml")]) == 2
    err = capsys.readouterr().err
    assert "counter_primitives_no_delay.yaml:" in err
    assert "algebraic loop" in err
    for block in ("count", "next", "past_limit", "wrap"):
        assert block in err
    assert "Traceback" not in err


def test_p_controller_loop_matches_the_closed_form(write_graph):
    # Plant y[k+1] = a y[k] + b u[k], controller u = P (r - y): y[k+1] = (a - bP) y + bP r,
    # so y[k] = y_ss (1 - (a - bP)^k) with y_ss = bP / (1 - a + bP). a = 0.9, b = 0.1,
    # P = 4: y_ss = 0.4 / 0.5 = 0.8, pole 0.5.
    path = write_graph("""
        servolink: 1
        rate: 0.1
        blocks:
          r: {type: Constant, params: {value: 1.0}}
          e: {type: Sum, params: {signs: "+-"}}
          pid: {type: DiscretePID, params: {P: 4, I: 0, D: 0}}
          plant: {type: DiscreteTransferFunction, params: {num: [0.1], den: [1, -0.9]}}
        links: [r.y -> e.u1, plant.y -> e.u2, e.y -> pid.e, pid.u -> plant.u]
    """)
    sim = Simulator(compile_file(path), log=["plant.y"])
    sim.run(steps=12)
    y = [float(v) for v in sim.recorded()["plant.y"][1]]
    expected = [0.8 * (1 - 0.5 ** k) for k in range(12)]
    assert np.allclose(y, expected, rtol=0, atol=1e-12)


def test_shipped_pid_example_settles_on_the_setpoint():
    sim = Simulator(compile_file(os.path.join(GRAPHS, "pid_first_order.yaml")),
                    log=["plant.y", "pid.u"])
    sim.run(duration=10.0)
    t, y = sim.recorded()["plant.y"]
    assert abs(float(y[-1]) - 1.0) < 1e-3  # integral action: no steady-state error
    assert max(float(v) for v in y[:50]) == 0.0  # nothing moves before the step at 0.5 s
    u = [float(v) for v in sim.recorded()["pid.u"][1]]
    assert max(u) <= 5.0 and min(u) >= -5.0  # the output limits hold


def test_every_shipped_graph_compiles_or_is_meant_to_fail():
    for name in sorted(os.listdir(GRAPHS)):
        if name.endswith(".yaml") and "no_delay" not in name:
            compile_file(os.path.join(GRAPHS, name))
