"""Block-level tests of the discrete family (expected values worked out by hand).

The Counter tables are copied literally from docs/semantics.md section 4 (worked examples
CT-A, CT-B, CT-C); do not compute them with the code under test.
"""
import math

import numpy as np
import pytest
from servolink.runtime.api import registry
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate
from servolink.runtime.app.reference import block_reference
from tests.unit.runtime.app.datasheets import reference_inputs

# -- Counter: docs/semantics.md worked examples ---------------------------------------------

CT_A_LIMITED = [0, 1, 2, 3, 0, 1, 2, 3, 0, 1]       # Counter Limited, uplimit = 3
CT_A_FREE = [0, 1, 2, 3, 0, 1, 2, 3, 0, 1]          # Counter Free-Running, Nbits = 2

CT_B_INC = [0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0]
CT_B_RST = [0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0]
CT_B_CNT = [0, 1, 1, 2, 2, 3, 3, 1, 1, 2, 2, 3, 3, 0, 0]
CT_B_HIT = [0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0]

CT_C_L = [3, 3, 3, 3, 3, 3, 3, 3, 1, 1, 1, 1]
CT_C_R = [0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0]
CT_C_STATE = [0, 1, 2, 0, 1, 2, 3, 0, 1, 0, 1, 0]
CT_C_CLAMPED = [0, 1, 0, 1, 2, 3, 0, 1, 0, 1, 0, 1]


def counts(results):
    return [r[0] for r in results]


def test_ct_a_counter_limited():
    block = make_block("Counter", connected=(), limit=3)
    out = simulate(block, 10)
    assert counts(out) == CT_A_LIMITED
    assert [r[1] for r in out] == [False, False, False, False, True,
                                   False, False, False, True, False]
    assert all(type(r[0]) is int for r in out)


def test_ct_a_counter_free_running():
    block = make_block("Counter", connected=(), mode="free_running", bits=2)
    assert counts(simulate(block, 10)) == CT_A_FREE


@pytest.mark.parametrize("reset_on", ["level", "rising"])
def test_ct_b_dsp_counter_resets_then_counts(reset_on):
    block = make_block("Counter", connected=("reset", "event"), variant="reset_feedthrough",
                       count_on="rising", reset_on=reset_on, limit=3, initial=0,
                       hit_value=2)
    out = simulate(block, list(zip(CT_B_RST, CT_B_INC)))
    assert counts(out) == CT_B_CNT
    assert [int(r[2]) for r in out] == CT_B_HIT


@pytest.mark.parametrize("variant, expected", [("state", CT_C_STATE),
                                               ("clamped", CT_C_CLAMPED)])
def test_ct_c_dynamic_limit_dropping(variant, expected):
    block = make_block("Counter", connected=("limit", "reset"), variant=variant)
    assert counts(simulate(block, list(zip(CT_C_L, CT_C_R)))) == expected


# -- Counter: more hand-worked cases ---------------------------------------------------

def test_counter_reset_feedthrough_free_running_follows_ct5_b():
    # c[k] = R ? 0 : s[k]; s[k+1] = inc(c[k]); L = 3, R at k = 2 shows at k = 2
    block = make_block("Counter", connected=("reset",), variant="reset_feedthrough", limit=3)
    r = [0, 0, 1, 0, 0, 0, 0, 0]
    out = simulate(block, [(x,) for x in r])
    assert counts(out) == [0, 1, 0, 1, 2, 3, 0, 1]
    assert [r[1] for r in out] == [False] * 6 + [True, False]


def test_counter_initial_and_reset_value():
    block = make_block("Counter", connected=("reset",), limit=5, initial=4)
    out = simulate(block, [(0,), (0,), (0,), (1,), (0,)])
    assert counts(out) == [4, 5, 0, 1, 4]  # reset returns to initial, one sample late


def test_counter_clamped_wrap_when_limit_drops_below_the_count():
    block = make_block("Counter", connected=("limit",), variant="clamped")
    out = simulate(block, [(5,), (5,), (5,), (1,), (1,)])
    assert counts(out) == [0, 1, 2, 0, 1]
    assert [r[1] for r in out] == [False, False, False, True, False]


def test_counter_hit_is_a_level():
    block = make_block("Counter", connected=(), limit=7, hit_value=2)
    out = simulate(block, 5)
    assert [r[2] for r in out] == [False, False, True, False, False]


@pytest.mark.parametrize("count_on, expected", [
    # event:        0, 1, 1, 0, -1, 0, 2, -2
    ("rising", [0, 1, 1, 1, 1, 2, 3, 3]),     # 0->1, -1->0, 0->2
    ("falling", [0, 0, 0, 1, 2, 2, 2, 3]),    # 1->0, 0->-1, 2->-2
    ("either", [0, 1, 1, 2, 3, 4, 5, 6]),
    ("nonzero", [0, 1, 2, 2, 3, 3, 4, 5]),
])
def test_counter_event_kinds(count_on, expected):
    block = make_block("Counter", connected=("event",), variant="reset_feedthrough",
                       count_on=count_on, limit=100)
    events = [0, 1, 1, 0, -1, 0, 2, -2]
    assert counts(simulate(block, [(e,) for e in events])) == expected


def test_counter_first_sample_edge_uses_previous_zero():
    block = make_block("Counter", connected=("event",), variant="reset_feedthrough",
                       count_on="rising")
    assert counts(simulate(block, [(1,), (1,)])) == [1, 1]


def test_counter_state_variant_counts_events_one_sample_late():
    block = make_block("Counter", connected=("event",), count_on="rising")
    assert counts(simulate(block, [(1,), (0,), (1,), (1,)])) == [0, 1, 1, 2]


def test_counter_falling_reset():
    block = make_block("Counter", connected=("reset",), variant="reset_feedthrough",
                       reset_on="falling", limit=9)
    out = simulate(block, [(1,), (1,), (0,), (0,)])
    assert counts(out) == [0, 1, 0, 1]


def test_counter_tuned_limit():
    block = make_block("Counter", connected=(), limit=7)
    assert counts(simulate(block, 3)) == [0, 1, 2]
    block.limit = 2
    block.params_changed({"limit"})
    outs = []
    for _ in range(3):
        outs.append(block.output(None, None, None)[0])
        block.update(None, None, None)
    assert outs == [3, 0, 1]


def test_counter_feedthrough_follows_the_variant():
    def ft(**params):
        event = ("event",) if params.get("count_on", "free_running") != "free_running" else ()
        return make_block("Counter", connected=("limit", "reset") + event,
                          **params).feedthrough()
    assert ft() == {"limit": False, "reset": False, "event": False}
    assert ft(variant="reset_feedthrough") == {"limit": False, "reset": True, "event": False}
    assert ft(variant="reset_feedthrough", count_on="rising") == {
        "limit": True, "reset": True, "event": True}
    assert ft(variant="clamped") == {"limit": True, "reset": True, "event": False}


def test_counter_free_running_rejects_a_limit_input():
    with pytest.raises(GraphError, match="mode"):
        make_block("Counter", connected=("limit",), mode="free_running")


def test_counter_event_input_must_match_count_on():
    with pytest.raises(GraphError, match="count_on"):
        make_block("Counter", connected=(), count_on="rising")
    with pytest.raises(GraphError, match="count_on"):
        make_block("Counter", connected=("event",))


def test_counter_rejects_initial_above_limit():
    with pytest.raises(GraphError, match="initial"):
        make_block("Counter", connected=(), limit=3, initial=4)


def test_counter_rejects_bad_bits():
    with pytest.raises(GraphError, match="bits"):
        make_block("Counter", bits=33)


# -- Sum, Product ------------------------------------------------------------------------

@pytest.mark.parametrize("signs, inputs, expected", [
    ("+-", (5, 3), 2),
    ("++", (5, 3), 8),
    ("-+", (5, 3), -2),
    ("--", (5, 3), -8),
    ("-", (5,), -5),
    ("+", (5,), 5),
    ("++-", (1, 2, 4), -1),
    ("-+-+", (1, 2, 4, 8), 5),
])
def test_sum(signs, inputs, expected):
    block = make_block("Sum", signs=signs)
    assert [p.name for p in block.input_ports()] == [f"u{i + 1}" for i in range(len(signs))]
    assert simulate(block, [inputs]) == [expected]


def test_sum_vectors_do_not_modify_inputs():
    a, b, c = np.array([1.0, 2.0]), np.array([10.0, 20.0]), np.array([0.5, 0.5])
    y = simulate(make_block("Sum", signs="+-+"), [(a, b, c)])[0]
    assert y.tolist() == [-8.5, -17.5]
    assert a.tolist() == [1.0, 2.0] and b.tolist() == [10.0, 20.0]


@pytest.mark.parametrize("signs", ["+x", "", "+ -", "*"])
def test_sum_rejects_bad_signs(signs):
    with pytest.raises(GraphError) as info:
        make_block("Sum", signs=signs)
    text = str(info.value)
    assert "signs" in text and "'+' or '-'" in text


@pytest.mark.parametrize("ops, inputs, expected", [
    ("**", (3, 4), 12),
    ("*/", (6, 3), 2.0),
    ("/*", (2, 6), 3.0),
    ("//", (2, 4), 0.125),
    ("/", (4,), 0.25),
    ("***", (2, 3, 4), 24),
    ("*/*", (8, 2, 3), 12.0),
    ("/**/", (2, 3, 4, 6), 1.0),
])
def test_product(ops, inputs, expected):
    assert simulate(make_block("Product", ops=ops), [inputs]) == [expected]


def test_product_divide_by_zero_is_ieee():
    block = make_block("Product", ops="*/")
    assert simulate(block, [(1.0, 0.0)]) == [math.inf]
    assert math.isnan(simulate(block, [(0.0, 0.0)])[0])


def test_product_elementwise():
    y = simulate(make_block("Product", ops="**"), [(np.array([1.0, 2.0]), np.array([3.0, 4.0]))])
    assert y[0].tolist() == [3.0, 8.0]


def test_product_rejects_bad_ops():
    with pytest.raises(GraphError, match="ops"):
        make_block("Product", ops="*+")


# -- Saturation ------------------------------------------------------------------------

def test_saturation_scalars():
    block = make_block("Saturation", lower=-1.0, upper=2.0)
    assert simulate(block, [(-3,), (0.5,), (5,), (-1.0,), (2.0,)]) == [-1.0, 0.5, 2.0, -1.0, 2.0]


def test_saturation_arrays_and_open_sides():
    block = make_block("Saturation", lower=0.0, upper=math.inf)
    y = simulate(block, [(np.array([-1.0, 3.0, 1e300]),)])[0]
    assert y.tolist() == [0.0, 3.0, 1e300]


def test_saturation_rejects_lower_above_upper():
    with pytest.raises(GraphError) as info:
        make_block("Saturation", lower=2.0, upper=1.0)
    assert "parameter 'lower'" in str(info.value) and "upper" in str(info.value)


def test_saturation_tuned_limits():
    block = make_block("Saturation", lower=-1.0, upper=1.0)
    assert simulate(block, [(5.0,)]) == [1.0]
    block.upper = 3.0
    block.params_changed({"upper"})
    assert block.output(5.0) == 3.0


# -- MovingAverage ---------------------------------------------------------------------

def test_moving_average_window_3():
    block = make_block("MovingAverage", window=3)
    assert simulate(block, [(3,), (6,), (9,), (12,)]) == [3, 4.5, 6, 9]


def test_moving_average_keeps_sliding():
    block = make_block("MovingAverage", window=2)
    assert simulate(block, [(2,), (4,), (8,), (16,), (0,)]) == [2, 3, 6, 12, 8]


def test_moving_average_window_1_is_identity():
    assert simulate(make_block("MovingAverage", window=1), [(5,), (7,)]) == [5, 7]


def test_moving_average_vectors_are_copied():
    block = make_block("MovingAverage", window=2)
    buf = np.array([2.0, 4.0])
    block.start()
    first = block.output(buf)
    block.update(buf)
    buf[:] = [6.0, 8.0]  # the producer reuses its array
    assert first.tolist() == [2.0, 4.0]
    assert block.output(buf).tolist() == [4.0, 6.0]


def test_moving_average_no_drift_over_a_long_run():
    block = make_block("MovingAverage", window=3)
    rows = [(0.1,), (0.2,), (0.3,)] * 2000 + [(1.0,), (1.0,), (1.0,)]
    assert simulate(block, rows)[-1] == 1.0


def test_moving_average_rejects_window_zero():
    with pytest.raises(GraphError, match="window"):
        make_block("MovingAverage", window=0)


# -- Relational, Switch ----------------------------------------------------------------

@pytest.mark.parametrize("op, expected", [
    # (a, b) rows: (1, 2), (2, 2), (3, 2)
    ("==", [False, True, False]),
    ("!=", [True, False, True]),
    ("<", [True, False, False]),
    ("<=", [True, True, False]),
    (">", [False, False, True]),
    (">=", [False, True, True]),
])
def test_relational(op, expected):
    out = simulate(make_block("Relational", op=op), [(1, 2), (2, 2), (3, 2)])
    assert out == expected
    assert all(type(y) is bool for y in out)


def test_relational_rejects_unknown_op():
    with pytest.raises(GraphError, match="op"):
        make_block("Relational", op="=<")


@pytest.mark.parametrize("criterion, threshold, expected", [
    # ctrl rows: 0.4, 0.5, 0.6, 0, -1
    (">=", 0.5, ["F", "T", "T", "F", "F"]),
    (">", 0.5, ["F", "F", "T", "F", "F"]),
    ("nonzero", 0.5, ["T", "T", "T", "F", "T"]),
])
def test_switch_criterion(criterion, threshold, expected):
    block = make_block("Switch", criterion=criterion, threshold=threshold)
    rows = [("T", c, "F") for c in (0.4, 0.5, 0.6, 0, -1)]
    assert simulate(block, rows) == expected


def test_switch_tuned_threshold():
    block = make_block("Switch", threshold=1.0)
    assert simulate(block, [(1, 0.5, 2)]) == [2]
    block.threshold = 0.0
    block.params_changed({"threshold"})
    assert block.output(1, 0.5, 2) == 1


def test_switch_feedthrough_all():
    assert make_block("Switch").feedthrough() == {"on_true": True, "ctrl": True,
                                                  "on_false": True}


# -- Selector, Mux, Demux --------------------------------------------------------------

def test_selector_several_and_one():
    u = np.array([10.0, 20.0, 30.0])
    y = simulate(make_block("Selector", indices=[2, 0, 2]), [(u,)])[0]
    assert isinstance(y, np.ndarray) and y.tolist() == [30.0, 10.0, 30.0]
    assert simulate(make_block("Selector", indices=[1]), [(u,)]) == [20.0]
    assert simulate(make_block("Selector", indices=[1]), [([7, 8],)]) == [8]


def test_selector_index_out_of_range_at_run_time():
    with pytest.raises(GraphError, match="out of range"):
        simulate(make_block("Selector", indices=[0, 3]), [(np.array([1.0, 2.0]),)])


@pytest.mark.parametrize("indices", [[], [-1], [0.5], "0", [True]])
def test_selector_rejects_bad_indices(indices):
    with pytest.raises(GraphError, match="indices"):
        make_block("Selector", indices=indices)


def test_mux_scalars_and_vectors():
    y = simulate(make_block("Mux", count=3), [(1, 2.5, -3)])[0]
    assert y.dtype == float and y.tolist() == [1.0, 2.5, -3.0]
    y = simulate(make_block("Mux", count=2), [(1.0, np.array([2.0, 3.0]))])[0]
    assert y.tolist() == [1.0, 2.0, 3.0]
    y = simulate(make_block("Mux", count=2), [(np.array([1.0, 2.0]), np.array([3.0, 4.0]))])[0]
    assert y.tolist() == [1.0, 2.0, 3.0, 4.0]


def test_mux_rejects_a_matrix_input():
    with pytest.raises(GraphError, match="u2"):
        simulate(make_block("Mux", count=2), [(1.0, np.zeros((2, 2)))])


def test_mux_demux_round_trip():
    mux = make_block("Mux", count=3)
    demux = make_block("Demux", count=3)
    assert [p.name for p in demux.output_ports()] == ["y1", "y2", "y3"]
    vec = simulate(mux, [(1, 2.5, -3)])[0]
    out = simulate(demux, [(vec,)])[0]
    assert out == (1.0, 2.5, -3.0)
    assert all(type(y) is float for y in out)


def test_demux_count_one_is_a_single_output():
    assert simulate(make_block("Demux", count=1), [([4],), (5,)]) == [4.0, 5.0]


def test_demux_length_mismatch_is_a_clear_error():
    with pytest.raises(GraphError) as info:
        simulate(make_block("Demux", count=3), [(np.array([1.0, 2.0]),)])
    assert "expected 3 elements" in str(info.value) and "test_demux" in str(info.value)


# -- Datasheets --------------------------------------------------------------------------

MINE = ["Sum", "Product", "Saturation", "Counter", "MovingAverage", "Relational", "Switch",
        "Selector", "Mux", "Demux"]


@pytest.mark.parametrize("name", MINE)
def test_datasheet(name):
    cls = registry.get(name)
    assert cls.family == "discrete" and f"type: {name}" in cls.doc()


def test_reference_feedthrough_by_hand():
    for name, ins in [
            ("Gain", {"u": "yes"}),
            ("UnitDelay", {"u": "no"}),
            ("Sum", {"u1": "yes", "u2": "yes"}),  # the default signs "++"
            ("Switch", {"on_true": "yes", "ctrl": "yes", "on_false": "yes"}),
            ("Counter", dict.fromkeys(("limit", "reset", "event"),
                                      "depends on parameters: see doc")),
            ("RateTransition", {"in": "depends on parameters and rates: see doc"})]:
        text = block_reference(registry.get(name))
        assert "Default sample time: `inherit`." in text, name
        assert {port: cells[1] for port, cells in reference_inputs(registry.get(name)).items()} \
            == ins, name
    assert reference_inputs(registry.get("Counter"))["reset"][0] == \
        "`reset` (optional, default none)"
