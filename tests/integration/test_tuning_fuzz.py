"""Issue 11, item 2: no tuning request may end or stall a run. Hypothesis draws values for
every tunable parameter of the thesis graph from its own declaration (its kind; values
inside, at and beyond its bounds; huge numbers, NaN/inf, empty lists, wrong shapes,
strings): Simulator.stage either refuses the value (GraphError) or commits it, and the
run then goes on for three more ticks with no failure and nothing rolled back."""
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.params import Param
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator
from tests.paths import GRAPHS

THESIS = os.path.join(GRAPHS, "red_object_localization.yaml")
SMALL = [64, 48]  # the graph's resolution, kept small so each example is a few ms
JUNK = [None, [], {}, "", "x", [[]], [[1, 2], [3]], [1, [2]], {"a": 1}, True, 1e308, -1e308,
        math.nan, math.inf, -math.inf, 10 ** 30, -1, 0]


def _sets(folder):
    return {"video.file": os.path.join(folder, "o.mp4"), "snapshot.folder": folder,
            "report.csv": os.path.join(folder, "o.csv"), "report.quiet": True,
            "resolution": SMALL}


def _numbers(decl: Param, owner=None):
    """Numbers inside, at and beyond the declared bounds, and extreme ones."""
    lo, hi = decl.bounds(owner)
    edges = [0, 1, -1, 0.5, 1e6, -1e6, 1e308, -1e308, math.nan, math.inf, -math.inf,
             2 ** 31, 2 ** 63, 10 ** 30]
    for bound in (lo, hi):
        if bound is not None and math.isfinite(bound):
            edges += [bound, bound - 1, bound + 1, bound - 1e-9, bound + 1e-9, bound * 10,
                      -bound]
    inside = st.floats(allow_nan=False, allow_infinity=False, width=64,
                       min_value=lo if lo is not None and math.isfinite(lo) else -1e9,
                       max_value=hi if hi is not None and math.isfinite(hi) else 1e9)
    whole = st.integers(math.ceil(lo) if lo is not None and math.isfinite(lo) else -1000,
                        math.floor(hi) if hi is not None and math.isfinite(hi) else 1000)
    return st.one_of(st.sampled_from(edges), inside, whole, whole, st.integers(0, 10),
                     st.integers(-10 ** 6, 10 ** 6))


def values_for(decl: Param, owner=None, depth=0):
    """A strategy for a parameter's values, derived from its declaration."""
    kind = decl.kind
    num = _numbers(decl, owner)
    junk = st.sampled_from(JUNK)
    if kind in ("float", "int"):
        base = num
    elif kind == "bool":
        base = st.one_of(st.booleans(), num)
    elif kind == "str":
        safe = st.text(alphabet="XYZ m:.{}0123456789fdxyzuvi_c ", max_size=24)
        base = st.one_of(safe, st.sampled_from(["{x:.2f}", "{i} {u:.1f} {v:.1f}", "{z_cm:.0f}",
                                                "{", "}", "{q}", "{0}", "{x:d}"]))
    elif kind == "choice":
        base = st.one_of(st.sampled_from(list(decl.choices)), st.text(max_size=8))
    elif kind in ("vector", "numeric"):
        size = decl.length
        exact = st.lists(num, min_size=size, max_size=size) if size else \
            st.lists(num, min_size=1, max_size=4)
        base = st.one_of(exact, st.lists(num, max_size=5), num,
                         st.lists(st.lists(num, min_size=2, max_size=2), max_size=3))
    elif kind == "matrix":
        base = st.one_of(st.lists(st.lists(num, min_size=1, max_size=3), min_size=1,
                                  max_size=3), num)
    elif kind == "pair":
        base = st.one_of(st.lists(num, min_size=2, max_size=2),
                         st.lists(num, max_size=4))
    elif kind == "pairs":
        pair = st.lists(num, min_size=2, max_size=2)
        base = st.one_of(st.lists(pair, min_size=1, max_size=4), pair,
                         st.lists(st.lists(num, max_size=3), max_size=3))
    elif kind == "list":
        base = st.lists(values_for(decl.items, owner, depth + 1), max_size=4)
    elif kind in ("record", "mapping"):
        fields = decl.fields or {"a": decl.items}
        base = st.fixed_dictionaries({}, optional={
            k: values_for(p, owner, depth + 1) for k, p in fields.items()})
    else:  # union
        base = st.one_of(*(values_for(o, owner, depth + 1) for o in decl.options))
    return st.one_of(base, base, base, junk)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    sim = Simulator(compile_file(THESIS, _sets(str(tmp_path_factory.mktemp("fuzz")))))
    sim.start()
    assert sim.advance(11) == 11  # every rate has run: the trial has inputs to work with
    yield sim
    sim.stop()


def _declaration(model, name, found):
    """The declaration a tunable name's values are drawn from: its own, or for a
    workspace parameter, that of the first block parameter that uses it."""
    if isinstance(found, Param):
        block = model.by_path[name.rsplit(".", 1)[0]].block
        return found, block
    cb, pname = model.workspace_dependents(found)[0]
    return cb.block.params[pname], cb.block


def _tunable_names():
    model = compile_file(THESIS, _sets("/tmp"))
    return [name for name, _decl, _value in model.tunable_parameters()]


NAMES = _tunable_names()



def test_the_fuzz_covers_every_tunable_parameter_of_the_thesis_graph():
    assert len(NAMES) > 60
    assert {"rig.baseline_m", "baseline_m", "rig.blur_sigma_px", "one.value",
            "detect_left/clean.kernel", "detect_right.kernel", "overlay.label"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_no_tuning_value_ends_or_stalls_the_run(sim, name):
    model = sim.model
    found = {n: d for n, d, _v in model.tunable_parameters()}[name]
    decl, owner = _declaration(model, name, found)
    if isinstance(found, Param):
        original = decl.to_plain(getattr(owner, name.rsplit(".", 1)[1]))
    else:
        original = found.raw

    @settings(max_examples=15, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(value=values_for(decl, owner))
    def run(value):
        before = len(sim.rolled_back)
        try:
            sim.stage({name: value})
        except GraphError:
            return  # refused, with its reason: the run is unchanged
        tick = sim.next_tick
        assert sim.advance(3) == 3
        assert sim.next_tick == tick + 3
        assert sim.rolled_back[before:] == [], "accepted, but a block failed with it"
        sim.stage({name: original})  # the next example starts from the graph's values
        assert sim.advance(1) == 1

    run()
    assert np.all(np.isfinite(sim.model.by_path["localize"].block.baseline_m))
