"""Block-level tests of blocks/control against docs/semantics.md section 8 and hand-worked values.

Every expected number is written out literally (copied from the tables of docs/semantics.md
or worked by hand in the comments); none is computed with the code under test. The last
test cross-checks two realisations of one system (TF and state space) on random inputs.
"""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate


def pid(Ts=0.1, connected=("e",), **params):
    return make_block("DiscretePID", Ts=Ts, connected=connected, **params)


def run_pid(block, rows):
    """Like simulate(), also recording xI, xF (at the output of tick k) and u_presat."""
    block.start()
    xI, xF, u, y = [], [], [], []
    for tick, row in enumerate(rows):
        block._clock.tick = tick
        values = dict(zip(["e", "reset", "track"][:len(row)], row))
        args = [values.get(p.name, p.default) for p in block.input_ports()]
        xI.append(block.xI)
        xF.append(block.xF)
        out = block.output(*args)
        y.append(out)
        u.append(block.u_presat)
        block.update(*args)
    return xI, xF, u, y


def approx(values, abs=1e-9):
    return pytest.approx(values, abs=abs)


# -- PID-A -----------------------------------------------------------------------------
PID_A = {"P": 2, "I": 1, "D": 0.5, "N": 5}


def test_pid_a_unit_step_fe_fe():
    xI, xF, _, u = run_pid(pid(**PID_A), [(1,)] * 5)
    assert xI == approx([0, 0.1, 0.2, 0.3, 0.4])
    assert xF == approx([0, 0.25, 0.375, 0.4375, 0.46875])
    assert u == approx([4.5, 3.35, 2.825, 2.6125, 2.55625])


def test_pid_a_non_constant_input():
    block = pid(**PID_A)
    xI, xF, _, u = run_pid(block, [(1,), (0.5,), (0,), (-0.5,), (-1,)])
    assert xI == approx([0, 0.1, 0.15, 0.15, 0.1])
    assert xF == approx([0, 0.25, 0.25, 0.125, -0.0625])
    assert u == approx([4.5, 1.1, -1.1, -2.725, -4.0875])


@pytest.mark.parametrize("form, integrator, filt, expected", [
    ("parallel", "backward_euler", "backward_euler",
     [3.766667, 3.311111, 3.040741, 2.893827, 2.829218]),
    ("parallel", "trapezoidal", "trapezoidal", [4.05, 3.35, 2.97, 2.782, 2.7092]),
    ("parallel", "forward_euler", "backward_euler",
     [3.666667, 3.211111, 2.940741, 2.793827, 2.729218]),
    ("parallel", "backward_euler", "forward_euler", [4.6, 3.45, 2.925, 2.7125, 2.65625]),
    ("ideal", "forward_euler", "forward_euler", [7.0, 4.7, 3.65, 3.225, 3.1125]),
])
def test_pid_a_other_methods(form, integrator, filt, expected):
    block = pid(form=form, integrator_method=integrator, filter_method=filt, **PID_A)
    u = simulate(block, [(1,)] * 5)
    assert [round(v, 6) for v in u] == approx(expected, abs=1e-12)


# -- PID-B -----------------------------------------------------------------------------
PID_B = {"P": 1, "I": 10, "D": 0, "upper_limit": 1, "lower_limit": -1}
E_B = [(0.5,)] * 5 + [(-0.5,)] * 4


def test_pid_b_no_anti_windup():
    xI, _, u, y = run_pid(pid(anti_windup="none", **PID_B), E_B)
    assert xI == approx([0, 0.5, 1.0, 1.5, 2.0, 2.5, 2.0, 1.5, 1.0])
    assert u == approx([0.5, 1.0, 1.5, 2.0, 2.5, 2.0, 1.5, 1.0, 0.5])
    assert y == approx([0.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5])


CLAMPING_XI = [0, 0.5, 1.0, 1.0, 1.0, 1.0, 0.5, 0.0, -0.5]
CLAMPING_U = [0.5, 1.0, 1.5, 1.5, 1.5, 0.5, 0.0, -0.5, -1.0]
CLAMPING_Y = [0.5, 1.0, 1.0, 1.0, 1.0, 0.5, 0.0, -0.5, -1.0]


def test_pid_b_clamping():
    # k = 1: u == upper limit exactly, so no clamp; k = 2: clamped.
    xI, _, u, y = run_pid(pid(anti_windup="clamping", **PID_B), E_B)
    assert xI == approx(CLAMPING_XI)
    assert u == approx(CLAMPING_U)
    assert y == approx(CLAMPING_Y)


def test_pid_b_back_calculation_kb1():
    xI, _, u, y = run_pid(pid(anti_windup="back_calculation", Kb=1, **PID_B), E_B)
    assert xI == approx([0, 0.5, 1.0, 1.45, 1.855, 2.2195, 1.64755, 1.13279, 0.63279],
                        abs=1e-5)
    assert u == approx([0.5, 1.0, 1.5, 1.95, 2.355, 1.7195, 1.14755, 0.63279, 0.13279],
                       abs=1e-5)
    assert y == approx([0.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.63279, 0.13279], abs=1e-5)


def test_pid_b_back_calculation_kb10_reproduces_clamping():
    # integrator input at k = 2: 5 + 10*(-0.5) = 0
    xI, _, u, y = run_pid(pid(anti_windup="back_calculation", Kb=10, **PID_B), E_B)
    assert xI == approx(CLAMPING_XI)
    assert u == approx(CLAMPING_U)
    assert y == approx(CLAMPING_Y)


# -- ideal-form anti-windup and tracking (the ENGINE choice, worked by hand) ------------
def test_ideal_clamping_tests_sign_of_p_times_ie():
    # P = -1 (reverse acting), I = 10, e = -0.5, Ts = 0.1, limits +-1:
    # u = -(e + xI); xI falls by 0.5 per sample, which pushes u up, so P*I*e = 5 > 0.
    # k0 u=0.5, k1 u=1.0 (on the limit: no clamp), k2 u=1.5 clamped, k3 u=1.5.
    block = pid(form="ideal", P=-1, I=10, D=0, upper_limit=1, lower_limit=-1,
                anti_windup="clamping")
    xI, _, u, y = run_pid(block, [(-0.5,)] * 4)
    assert xI == approx([0, -0.5, -1.0, -1.0])
    assert u == approx([0.5, 1.0, 1.5, 1.5])
    assert y == approx([0.5, 1.0, 1.0, 1.0])


def test_ideal_back_calculation_divides_by_p():
    # P = 2, I = 5, e = 0.5, Ts = 0.1, Kb = 1, limits +-1: u = 2*(0.5 + xI) = 1 + 2*xI
    # v = I*e + (Kb/P)*(y - u): k0 v = 2.5 -> xI 0.25; k1 u = 1.5, v = 2.5 - 0.25 = 2.25
    # -> xI 0.475; k2 u = 1.95, v = 2.5 - 0.475 = 2.025 -> xI 0.6775.
    block = pid(form="ideal", P=2, I=5, D=0, upper_limit=1, lower_limit=-1,
                anti_windup="back_calculation", Kb=1)
    xI, _, u, y = run_pid(block, [(0.5,)] * 4)
    assert xI == approx([0, 0.25, 0.475, 0.6775])
    assert u == approx([1.0, 1.5, 1.95, 2.355])
    assert y == approx([1.0, 1.0, 1.0, 1.0])


# -- tracking (PID-7) --------------------------------------------------------------------
def test_tracking_parallel():
    # P = 1, I = 1, e = 0, Ts = 1, Kt = 0.5, TR = 4: y = xI, xI += 0.5*(4 - y)
    block = pid(Ts=1, connected=("e", "track"), P=1, I=1, D=0, tracking=True, Kt=0.5)
    _, _, _, y = run_pid(block, [(0, 0, 4)] * 5)
    assert y == approx([0, 2, 3, 3.5, 3.75])


def test_tracking_ideal_has_the_same_output_trajectory():
    # P = 2: y = 2*xI, xI += (0.5/2)*(4 - y): xI 0, 1, 1.5, 1.75, y 0, 2, 3, 3.5
    block = pid(Ts=1, connected=("e", "track"), form="ideal", P=2, I=1, D=0,
                tracking=True, Kt=0.5)
    xI, _, _, y = run_pid(block, [(0, 0, 4)] * 4)
    assert xI == approx([0, 1, 1.5, 1.75])
    assert y == approx([0, 2, 3, 3.5])


def test_tracking_with_error_and_saturation():
    # P = 1, I = 1, e = 1, Ts = 1, Kt = 1, TR = 0.5, upper 1.2; tracking uses y (limited):
    # k0 u = 1, y = 1, v = 1 + (0.5 - 1) = 0.5 -> xI 0.5
    # k1 u = 1.5, y = 1.2, v = 1 + (0.5 - 1.2) = 0.3 -> xI 0.8
    # k2 u = 1.8, y = 1.2
    block = pid(Ts=1, connected=("e", "track"), P=1, I=1, D=0, tracking=True, Kt=1,
                upper_limit=1.2)
    xI, _, u, y = run_pid(block, [(1, 0, 0.5)] * 3)
    assert xI == approx([0, 0.5, 0.8])
    assert u == approx([1, 1.5, 1.8])
    assert y == approx([1, 1.2, 1.2])


def test_tracking_input_ignored_when_off():
    block = pid(Ts=1, connected=("e", "track"), P=1, I=1, D=0)
    _, _, _, y = run_pid(block, [(0, 0, 4)] * 3)
    assert y == approx([0, 0, 0])


# -- reset (PID-8) ------------------------------------------------------------------------
RESET_ROWS = [(1, r) for r in (0, 0, 1, 1, 0, 0)]


@pytest.mark.parametrize("mode, expected", [
    # P = 0, I = 1, Ts = 1, e = 1, FE: u = xI, xI grows by 1 per sample
    ("level", [0, 1, 0, 0, 0, 1]),    # held at the IC while reset is nonzero
    ("rising", [0, 1, 0, 1, 2, 3]),   # edge 0 -> 1 at k2
    ("falling", [0, 1, 2, 3, 0, 1]),  # edge 1 -> 0 at k4
    ("either", [0, 1, 0, 1, 0, 1]),
    ("none", [0, 1, 2, 3, 4, 5]),
])
def test_reset_modes(mode, expected):
    connected = ("e",) if mode == "none" else ("e", "reset")
    block = pid(Ts=1, connected=connected, P=0, I=1, D=0, reset_on=mode)
    _, _, _, u = run_pid(block, RESET_ROWS)
    assert u == approx(expected)


def test_reset_edges_from_negative_and_first_sample():
    # rising: <0 to >=0 counts (k1: -1 -> 0), 0 -> -1 does not; IC 0.5
    block = pid(Ts=1, connected=("e", "reset"), P=0, I=1, D=0, reset_on="rising",
                initial_integrator=0.5)
    _, _, _, u = run_pid(block, [(1, -1), (1, 0), (1, 0), (1, 1)])
    assert u == approx([0.5, 0.5, 1.5, 0.5])
    # the previous value is taken as 0 at the first sample: reset = 1 at k0 is a rising
    # edge, reset = -1 at k0 a falling one (the state is set away from the IC first)
    for mode, value in (("rising", 1), ("falling", -1), ("either", 1)):
        block = pid(Ts=1, connected=("e", "reset"), P=0, I=1, D=0, reset_on=mode,
                    initial_integrator=0.5)
        block.start()
        block.xI = 7.0
        assert block.output(1, value, 0) == approx(0.5)
    block = pid(Ts=1, connected=("e", "reset"), P=0, I=1, D=0, reset_on="rising",
                initial_integrator=0.5)
    block.start()
    block.xI = 7.0
    assert block.output(1, -1, 0) == approx(7.0)


def test_reset_restores_filter_state():
    # P = I = 0, D = 1, N = 1, Ts = 0.5, FE filter, IC xF = 0.5, e = 1:
    # d = 1 - xF, xF += 0.5*d: k0 d = 0.5 (xF -> 0.75), k1 d = 0.25 (xF -> 0.875),
    # k2 rising reset: xF = 0.5, d = 0.5 (xF -> 0.75), k3 d = 0.25
    block = pid(Ts=0.5, connected=("e", "reset"), P=0, I=0, D=1, N=1,
                initial_filter=0.5, reset_on="rising")
    _, xF, _, u = run_pid(block, [(1, 0), (1, 0), (1, 1), (1, 1)])
    assert u == approx([0.5, 0.25, 0.5, 0.25])
    assert xF == approx([0.5, 0.75, 0.875, 0.75])


def test_level_reset_with_backward_euler_feeds_through_e():
    # BE, P = 0, I = 1, Ts = 1, e = 1: Iout = xI + 1; reset at k2 sets xI = 0 first,
    # so u[2] = 1, and the level reset holds xI = 0, so u[3] = 1 again.
    block = pid(Ts=1, connected=("e", "reset"), P=0, I=1, D=0, reset_on="level",
                integrator_method="backward_euler")
    _, _, _, u = run_pid(block, [(1, 0), (1, 0), (1, 1), (1, 0), (1, 0)])
    assert u == approx([1, 2, 1, 1, 2])


# -- tuning (params_changed) ----------------------------------------------------------------
def test_tuning_i_in_parallel_form_is_bumpless():
    # P = 0, I = 1, Ts = 1, e = 1, BE: u = xI + I*e. After 2 samples xI = 2, then I = 3:
    # k2 u = 2 + 3 = 5 (the stored integral is kept), k3 u = 5 + 3 = 8.
    block = pid(Ts=1, P=0, I=1, D=0, integrator_method="backward_euler")
    block.start()
    u = []
    for k in range(4):
        if k == 2:
            block.I = 3.0
            block.params_changed({"I"})
        u.append(block.output(1, 0, 0))
        block.update(1, 0, 0)
    assert u == approx([1, 2, 5, 8])


def test_tuning_p_in_ideal_form_rescales_integral():
    # ideal, P = 1, I = 1, Ts = 1, e = 1, FE: u = P*(1 + xI); xI = 2 at k2, then P = 2
    block = pid(Ts=1, form="ideal", P=1, I=1, D=0)
    block.start()
    u = []
    for k in range(3):
        if k == 2:
            block.P = 2.0
            block.params_changed({"P"})
        u.append(block.output(1, 0, 0))
        block.update(1, 0, 0)
    assert u == approx([1, 2, 6])


def test_tuning_rejects_unstable_filter_and_bad_limits(write_graph):
    from servolink.runtime.run.scheduler import Simulator
    from servolink.runtime.build.compiler import compile_file
    path = write_graph("""
        servolink: 1
        rate: 0.1
        blocks:
          e: {type: Constant, params: {value: 1}}
          pid: {type: DiscretePID, params: {D: 1, N: 5}}
        links: [e.y -> pid.e]
    """)
    sim = Simulator(compile_file(path))
    with pytest.raises(GraphError, match="parameter 'N'"):
        sim.stage({"pid.N": 25.0})  # N*Ts = 2.5: the forward Euler filter diverges
    with pytest.raises(GraphError, match="parameter 'lower_limit'"):
        sim.stage({"pid.lower_limit": 3.0, "pid.upper_limit": 2.0})
    block = sim.model.by_path["pid"].block
    assert (block.N, block.lower_limit, block.upper_limit) == (5.0, -math.inf, math.inf)
    sim.stage({"pid.N": 15.0})  # N*Ts = 1.5 is fine


# -- PID configuration, feedthrough and errors ------------------------------------------------
def test_pid_defaults_and_tunability():
    cls = make_block("DiscretePID").__class__
    p = cls.params
    assert (p["P"].default, p["I"].default, p["D"].default, p["N"].default) == (1, 1, 0, 100)
    assert p["upper_limit"].default == math.inf and p["lower_limit"].default == -math.inf
    assert p["Kb"].default == 1 and p["Kt"].default == 1 and p["tracking"].default is False
    tunable = {name for name, decl in p.items() if decl.tunable}
    assert tunable == {"P", "I", "D", "N", "upper_limit", "lower_limit", "Kb", "Kt"}


@pytest.mark.parametrize("params, expected", [
    ({}, {"e": True, "reset": False, "track": False}),
    ({"reset_on": "rising"}, {"e": True, "reset": True, "track": False}),
    ({"reset_on": "level", "tracking": True}, {"e": True, "reset": True, "track": False}),
])
def test_pid_feedthrough(params, expected):
    assert pid(connected=("e", "reset", "track"), **params).feedthrough() == expected


@pytest.mark.parametrize("params, name", [
    ({"N": 0}, "N"),
    ({"N": -1}, "N"),
    ({"lower_limit": 1, "upper_limit": 0}, "lower_limit"),
    ({"form": "serial"}, "form"),
    ({"integrator_method": "euler"}, "integrator_method"),
    ({"anti_windup": "clamp"}, "anti_windup"),
    ({"reset_on": "edge"}, "reset_on"),
    ({"Kb": -1}, "Kb"),
    ({"P": "two"}, "P"),
])
def test_pid_parameter_errors(params, name):
    with pytest.raises(GraphError, match=f"parameter '{name}'"):
        pid(**params)


def test_pid_forward_euler_filter_stability_checked_at_build():
    with pytest.raises(GraphError, match="parameter 'N'") as info:
        pid(Ts=0.1, D=0.5, N=20)  # N*Ts = 2
    assert "backward_euler" in info.value.hint
    pid(Ts=0.1, D=0.5, N=20, filter_method="backward_euler").start()
    pid(Ts=0.1, D=0, N=100).start()  # no derivative: the filter stays at 0


def test_pid_needs_its_optional_inputs_connected_when_used():
    with pytest.raises(GraphError, match="parameter 'tracking'"):
        pid(tracking=True)
    with pytest.raises(GraphError, match="parameter 'reset_on'"):
        pid(reset_on="level")


# -- DiscreteIntegrator ---------------------------------------------------------------------
def integ(Ts=0.5, connected=("u",), **params):
    return make_block("DiscreteIntegrator", Ts=Ts, connected=connected, **params)


@pytest.mark.parametrize("method, expected", [
    ("forward_euler", [0, 0.5, 1.0, 1.5]),
    ("backward_euler", [0.5, 1.0, 1.5, 2.0]),
    ("trapezoidal", [0.25, 0.75, 1.25, 1.75]),
])
def test_integrator_methods_constant_input(method, expected):
    assert simulate(integ(method=method), [(1,)] * 4) == approx(expected)


def test_integrator_gain_and_initial():
    # K = 2, Ts = 0.5, initial 1, FE: 1, 2, 3
    assert simulate(integ(K=2, initial=1), [(1,)] * 3) == approx([1, 2, 3])


def test_integrator_limits_saturate_the_state():
    # BE, upper 1.2: 0.5, 1.0, 1.2, 1.2, then u = -1 leaves at once: 0.7
    block = integ(method="backward_euler", upper_limit=1.2)
    assert simulate(block, [(1,)] * 4 + [(-1,)]) == approx([0.5, 1.0, 1.2, 1.2, 0.7])
    # TR, upper 1: 0.25, 0.75, 1.0 (state clipped to 1), 1.0, then u = -1: 0.75
    block = integ(method="trapezoidal", upper_limit=1)
    assert simulate(block, [(1,)] * 4 + [(-1,)]) == approx([0.25, 0.75, 1.0, 1.0, 0.75])
    # FE, lower -0.6: 0, -0.5, -0.6, -0.6, then u = +1 at k3: -0.1 at k4
    block = integ(lower_limit=-0.6)
    rows = [(-1,)] * 3 + [(1,)] * 2
    assert simulate(block, rows) == approx([0, -0.5, -0.6, -0.6, -0.1])


@pytest.mark.parametrize("method, expected", [
    # Ts = 1, u = 1, initial 0.5, level reset at k2
    ("forward_euler", [0.5, 1.5, 0.5, 0.5, 1.5]),
    ("backward_euler", [1.5, 2.5, 0.5, 1.5, 2.5]),
])
def test_integrator_level_reset(method, expected):
    block = integ(Ts=1, connected=("u", "reset"), method=method, initial=0.5)
    rows = [(1, 0), (1, 0), (1, 1), (1, 0), (1, 0)]
    assert simulate(block, rows) == approx(expected)


def test_integrator_vector_input():
    out = simulate(integ(method="backward_euler"), [(np.array([1.0, -2.0]),)] * 2)
    assert out[1] == approx([1.0, -2.0])


@pytest.mark.parametrize("method, expected", [
    ("forward_euler", {"u": False, "reset": True}),
    ("backward_euler", {"u": True, "reset": True}),
    ("trapezoidal", {"u": True, "reset": True}),
])
def test_integrator_feedthrough(method, expected):
    assert integ(method=method).feedthrough() == expected


def test_integrator_errors():
    with pytest.raises(GraphError, match="parameter 'lower_limit'"):
        integ(lower_limit=2, upper_limit=1)
    with pytest.raises(GraphError, match="parameter 'method'"):
        integ(method="rk4")


# -- DiscreteTransferFunction ---------------------------------------------------------------
def tf(**params):
    return make_block("DiscreteTransferFunction", Ts=0.1, **params)


def test_tf_first_order_delay():
    # 0.5/(z - 0.5): y[k] = 0.5*y[k-1] + 0.5*u[k-1]; step: 0, 0.5, 0.75, 0.875, 0.9375
    out = simulate(tf(num=[0.5], den=[1, -0.5]), [(1,)] * 5)
    assert out == approx([0, 0.5, 0.75, 0.875, 0.9375])


def test_tf_normalises_by_den0_and_feeds_through():
    # (2z + 1)/(2z - 1) = (1 + 0.5 z^-1)/(1 - 0.5 z^-1):
    # y[k] = 0.5*y[k-1] + u[k] + 0.5*u[k-1]; step: 1, 2, 2.5, 2.75
    block = tf(num=[2, 1], den=[2, -1])
    assert block.feedthrough() == {"u": True}
    assert simulate(block, [(1,)] * 4) == approx([1, 2, 2.5, 2.75])


def test_tf_second_order():
    # 1/(z^2 - z + 0.25): y[k] = y[k-1] - 0.25*y[k-2] + u[k-2]
    # step: 0, 0, 1, 2, 2.75, 3.25
    out = simulate(tf(num=[1], den=[1, -1, 0.25]), [(1,)] * 6)
    assert out == approx([0, 0, 1, 2, 2.75, 3.25])


def test_tf_pure_gain():
    block = tf(num=[3], den=[2])
    assert block.feedthrough() == {"u": True}
    assert simulate(block, [(1,), (2,)]) == approx([1.5, 3.0])


@pytest.mark.parametrize("num, den, expected", [
    ([0.5], [1, -0.5], False),
    ([1, 0], [1, -0.5], True),
    ([0, 1], [1, -0.5], False),   # leading zero: strictly proper
    ([1, 2, 3], [4, 5, 6], True),
])
def test_tf_feedthrough(num, den, expected):
    assert tf(num=num, den=den).feedthrough() == {"u": expected}


@pytest.mark.parametrize("num, den, name", [
    ([1], [0, 1], "den"),
    ([1, 2, 3], [1, 2], "num"),
    ([1], [], "den"),
    ([1], [[1, 2]], "den"),
])
def test_tf_errors(num, den, name):
    with pytest.raises(GraphError, match=f"parameter '{name}'"):
        tf(num=num, den=den)


def test_tf_tuning_keeps_order():
    block = tf(num=[0.5], den=[1, -0.5])
    block.start()
    block.den = np.array([1.0, -0.5, 0.1])
    with pytest.raises(GraphError, match="parameter 'den'"):
        block.params_changed({"den"})


# -- DiscreteStateSpace -----------------------------------------------------------------------
def ss(**params):
    return make_block("DiscreteStateSpace", Ts=0.1, **params)


def test_ss_equals_first_order_tf():
    # x[k+1] = 0.5 x + u, y = 0.5 x  ==  0.5/(z - 0.5): 0, 0.5, 0.75, 0.875, 0.9375
    block = ss(A=[[0.5]], B=[[1]], C=[[0.5]])
    out = simulate(block, [(1,)] * 5)
    assert out == approx([0, 0.5, 0.75, 0.875, 0.9375])
    assert all(isinstance(v, float) for v in out)
    assert block.feedthrough() == {"u": False}


def test_ss_with_d_equals_tf_with_feedthrough():
    # 0.5/(z - 0.5) + 1 = z/(z - 0.5): y[k] = 0.5*y[k-1] + u[k]: 1, 1.5, 1.75, 1.875
    block = ss(A=[[0.5]], B=[[1]], C=[[0.5]], D=[[1]])
    assert block.feedthrough() == {"u": True}
    assert simulate(block, [(1,)] * 4) == approx([1, 1.5, 1.75, 1.875])
    same = simulate(tf(num=[1, 0], den=[1, -0.5]), [(1,)] * 4)
    assert same == approx([1, 1.5, 1.75, 1.875])


def test_ss_double_integrator_vector_output():
    # x = [position, velocity], y = x: x 0,0 -> 0,1 -> 1,2 -> 3,3
    block = ss(A=[[1, 1], [0, 1]], B=[[0], [1]], C=[[1, 0], [0, 1]], D=[[0], [0]])
    out = simulate(block, [(1,)] * 4)
    assert [list(v) for v in out] == [[0, 0], [0, 1], [1, 2], [3, 3]]
    assert isinstance(out[0], np.ndarray)


def test_ss_vector_input_and_initial_state():
    # one state, two inputs: x[k+1] = x + u1 + 2*u2, y = x, x0 = 1: 1, 4, 7
    block = ss(A=[[1]], B=[[1, 2]], C=[[1]], x0=1)
    assert simulate(block, [(np.array([1.0, 1.0]),)] * 3) == approx([1, 4, 7])
    with pytest.raises(GraphError, match="3 elements"):
        simulate(block, [(np.array([1.0, 1.0, 1.0]),)])


@pytest.mark.parametrize("params, name", [
    ({"A": [[1, 2]], "B": [[1]], "C": [[1]]}, "A"),
    ({"A": [[1, 0], [0, 1]], "B": [[1, 2]], "C": [[1, 0]]}, "B"),
    ({"A": [[1, 0], [0, 1]], "B": [[1], [2]], "C": [[1]]}, "C"),
    ({"A": [[1]], "B": [[1]], "C": [[1]], "D": [[1, 2]]}, "D"),
    ({"A": [[1, 0], [0, 1]], "B": [[1], [2]], "C": [[1, 0]], "x0": [1, 2, 3]}, "x0"),
    ({"B": [[1]], "C": [[1]]}, "A"),
])
def test_ss_errors(params, name):
    with pytest.raises(GraphError, match=f"parameter '{name}'"):
        ss(**params)


def test_ss_tuning_may_not_gain_feedthrough():
    block = ss(A=[[0.5]], B=[[1]], C=[[0.5]], D=[[0]])
    block.start()
    block.D = np.array([[1.0]])
    with pytest.raises(GraphError, match="parameter 'D'"):
        block.params_changed({"D"})


@given(a=st.floats(-0.99, 0.99), b=st.floats(-10, 10),
       u=st.lists(st.floats(-100, 100), min_size=1, max_size=20))
def test_ss_and_tf_realise_the_same_first_order_system(a, b, u):
    # b/(z - a) as a transfer function and as x[k+1] = a x + u, y = b x
    rows = [(v,) for v in u]
    y_tf = simulate(tf(num=[b], den=[1, -a]), rows)
    y_ss = simulate(ss(A=[[a]], B=[[1]], C=[[b]]), rows)
    assert y_tf == pytest.approx(y_ss, rel=1e-9, abs=1e-9)
