"""Back-to-back tests of the C emitters: every exportable block type, in its important
configurations, simulated in Python and run as generated C (through ctypes), compared
bit for bit at every tick, with tunable parameters changed mid-run in both."""
from __future__ import annotations

import math
import struct
import textwrap

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from servolink.codegen.build import build_shared
from servolink.codegen.model_c import exportable_types
from servolink.codegen.extract import extract
from servolink.codegen.model_c import generate
from servolink.codegen.native import NativeModel
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api.errors import GraphError
from servolink.runtime.run.scheduler import Simulator


def bits(x) -> bytes:
    return struct.pack("<d", float(x))


def same(a, b) -> bool:
    """Bit-identical doubles (any NaN equals any NaN; the signs of zeros must agree)."""
    a, b = float(a), float(b)
    return (math.isnan(a) and math.isnan(b)) or bits(a) == bits(b)


def write(folder, name, text):
    path = folder / name
    path.write_text(textwrap.dedent(text).lstrip("\n"))
    return str(path)


class Exported:
    """The `dut` subsystem of a graph as a compiled C model, reusable across runs."""

    def __init__(self, folder, top):
        self.top = top
        self.sub = extract(top, "dut")
        self.code = generate(self.sub)
        self.lib = build_shared(self.code, str(folder / "build"))
        self.names = {v.name for v in self.code.variables}
        signals = self.sub.model.signals
        self.inputs = {p.name: signals[p.slot].name for p in self.sub.inputs}
        self.outputs = {p.name: (signals[p.slot].name, p.width) for p in self.sub.outputs}

    def compare(self, steps, changes=None, top=None):
        """Run Python and C side by side for `steps` ticks; changes: {tick: {name: v}}
        with Python names ('dut/pid.P'), staged before that tick in both. Returns the
        number of values compared; fails on the first difference."""
        changes = changes or {}
        model = compile_file(top or self.top)
        assert model.base_period == self.sub.base_period
        log = sorted(set(self.inputs.values()) | {n for n, _ in self.outputs.values()})
        sim = Simulator(model, log=log)
        sim.start()
        for k in range(steps):
            if k in changes:
                sim.stage(changes[k])
            sim.advance(1)
        sim.stop()
        rec = {name: dict(zip(*sim.recorders[name])) for name in log}
        self.last = {port: rec[signal] for port, (signal, _) in self.outputs.items()}
        nm = NativeModel(self.code, self.lib)
        nm.initialize()
        held = {}
        compared = 0
        for k in range(steps):
            for name, value in changes.get(k, {}).items():
                c_name = name.removeprefix("dut/")
                values = value if isinstance(value, list) else [value]
                for j, v in enumerate(values):
                    c_elem = c_name if len(values) == 1 else f"{c_name}[{j + 1}]"
                    assert c_elem in self.names, (c_elem, sorted(self.names))
                    nm.set(c_elem, v)
            for port, source in self.inputs.items():
                if k in rec[source]:
                    held[port] = rec[source][k]
                nm.set(port, float(held[port]))
            nm.step()
            for port, (signal, width) in self.outputs.items():
                if k not in rec[signal]:
                    continue
                py = rec[signal][k]
                values = [py] if width == 1 else list(py)
                assert len(values) == width
                for j, v in enumerate(values):
                    name = port if width == 1 else f"{port}[{j + 1}]"
                    c = nm.get(name)
                    assert same(v, c), (f"{name} at tick {k}: Python {float(v)!r} "
                                        f"C {c!r}")
                    compared += 1
        return compared


def export(tmp_path, dut, top):
    write(tmp_path, "dut.yaml", dut)
    return Exported(tmp_path, write(tmp_path, "top.yaml", top))


# -- Gain, Sum, Product, Saturation, Constant, UnitDelay -----------------------------------
ARITH_DUT = """
servolink: 1
inputs: [a, b]
outputs: [g, s3, s4, p1, p2, p3, p4, p5, p6, p7, y_sat, y_sat2, c, ud]
blocks:
  gain: {type: Gain, params: {k: 2.5}}
  sum3: {type: Sum, params: {signs: "-+-"}}
  sum4: {type: Sum, params: {signs: "+--+"}}
  k: {type: Constant, params: {value: 0.1}}
  p_mul: {type: Product, params: {ops: "**"}}
  p_div: {type: Product, params: {ops: "*/"}}
  p_inv: {type: Product, params: {ops: "/*"}}
  p_dd: {type: Product, params: {ops: "//"}}
  p_one: {type: Product, params: {ops: "/"}}
  p_three: {type: Product, params: {ops: "*/*"}}
  p_many: {type: Product, params: {ops: "/**/"}}
  sat: {type: Saturation, params: {lower: -0.5, upper: 0.75}}
  sat2: {type: Saturation, params: {lower: 0.0, upper: 0.0}}
  delay: {type: UnitDelay, params: {initial: 1.5}}
links:
  - a -> gain.u, sum3.u1, sum4.u1, p_mul.u1, p_div.u1, p_inv.u1, p_dd.u1, p_one.u1, sat.u
  - a -> p_three.u1, p_many.u1, sat2.u, delay.u
  - b -> sum3.u2, sum4.u2, p_mul.u2, p_div.u2, p_inv.u2, p_dd.u2, p_three.u2, p_many.u2
  - k.y -> sum3.u3, sum4.u3, p_three.u3, p_many.u3, c
  - gain.y -> sum4.u4, p_many.u4
  - gain.y -> g
  - sum3.y -> s3
  - sum4.y -> s4
  - p_mul.y -> p1
  - p_div.y -> p2
  - p_inv.y -> p3
  - p_dd.y -> p4
  - p_one.y -> p5
  - p_three.y -> p6
  - p_many.y -> p7
  - sat.y -> y_sat
  - sat2.y -> y_sat2
  - delay.y -> ud
"""

ARITH_TOP = """
servolink: 1
rate: 0.1
blocks:
  wave: {type: Sine, params: {amplitude: 1.3, frequency: 2.0}}
  ramp: {type: Clock}
  shift: {type: Sum, params: {signs: "+-"}}
  one: {type: Constant, params: {value: 1.0}}
  dut: {subsystem: dut.yaml}
links:
  - wave.y -> dut.a
  - ramp.y -> shift.u1
  - one.y -> shift.u2
  - shift.y -> dut.b
"""


def test_gain_sum_product_saturation_constant_delay(tmp_path):
    ex = export(tmp_path, ARITH_DUT, ARITH_TOP)
    assert {"gain.k", "sat.lower", "sat.upper", "k.value", "delay.initial"} <= ex.names
    variability = {v.name: v.variability for v in ex.code.variables}
    assert variability["gain.k"] == "tunable" and variability["delay.initial"] == "fixed"
    # b = t - 1 crosses 0 exactly at tick 10 (division by zero: inf, -inf, nan)
    n = ex.compare(40, changes={15: {"dut/gain.k": -3.0, "dut/sat.upper": 0.25},
                                25: {"dut/k.value": -2.0, "dut/sat.lower": 0.25}})
    assert n == 13 * 40 + 3  # the constant output is logged at start and at each commit


# -- Relational and Switch ---------------------------------------------------------------
REL_DUT = """
servolink: 1
inputs: [a, b]
outputs: [y_eq, y_ne, y_lt, y_le, y_gt, y_ge, y_sw_ge, y_sw_gt, y_sw_nz]
blocks:
  eq: {type: Relational, params: {op: "=="}}
  ne: {type: Relational, params: {op: "!="}}
  lt: {type: Relational, params: {op: "<"}}
  le: {type: Relational, params: {op: "<="}}
  gt: {type: Relational, params: {op: ">"}}
  ge: {type: Relational, params: {op: ">="}}
  sw_ge: {type: Switch, params: {criterion: ">=", threshold: 0.5}}
  sw_gt: {type: Switch, params: {criterion: ">", threshold: 0.5}}
  sw_nz: {type: Switch, params: {criterion: nonzero}}
links:
  - a -> eq.a, ne.a, lt.a, le.a, gt.a, ge.a
  - b -> eq.b, ne.b, lt.b, le.b, gt.b, ge.b
  - a -> sw_ge.on_true, sw_gt.on_true, sw_nz.on_true
  - b -> sw_ge.ctrl, sw_gt.ctrl, sw_nz.ctrl
  - lt.y -> sw_ge.on_false, sw_gt.on_false, sw_nz.on_false
  - eq.y -> y_eq
  - ne.y -> y_ne
  - lt.y -> y_lt
  - le.y -> y_le
  - gt.y -> y_gt
  - ge.y -> y_ge
  - sw_ge.y -> y_sw_ge
  - sw_gt.y -> y_sw_gt
  - sw_nz.y -> y_sw_nz
"""

# a steps 0 -> 0.5 -> 1 (exact), b is a quantised ramp hitting 0, 0.5 and 1 exactly
REL_TOP = """
servolink: 1
rate: 0.25
blocks:
  s1: {type: Step, params: {step_time: 1.0, initial: 0.0, final: 0.5}}
  s2: {type: Step, params: {step_time: 2.0, initial: 0.0, final: 0.5}}
  a: {type: Sum}
  ramp: {type: Clock}
  half: {type: Gain, params: {k: 0.5}}
  dut: {subsystem: dut.yaml}
links:
  - s1.y -> a.u1
  - s2.y -> a.u2
  - a.y -> dut.a
  - ramp.y -> half.u
  - half.y -> dut.b
"""


def test_relational_ops_and_switch_criteria(tmp_path):
    ex = export(tmp_path, REL_DUT, REL_TOP)
    assert "sw_ge.threshold" in ex.names
    assert "sw_nz.threshold" not in ex.names  # criterion nonzero never reads it
    ex.compare(16, changes={9: {"dut/sw_ge.threshold": 1.0, "dut/sw_gt.threshold": 0.0}})


# -- Counter -----------------------------------------------------------------------------
COUNTER_CASES = {
    # name: params, connected inputs among (limit, reset, event)
    "st_free": ({"limit": 3}, ()),
    "st_rst": ({"limit": 4, "reset_on": "rising"}, ("reset",)),
    "st_lvl_ev": ({"limit": 2, "reset_on": "level", "count_on": "rising"}, ("reset", "event")),
    "st_dyn": ({"limit": 9, "count_on": "either", "initial": 1}, ("limit", "event")),
    "fr_bits": ({"mode": "free_running", "bits": 2, "reset_on": "falling"}, ("reset",)),
    "rf_free": ({"limit": 3, "variant": "reset_feedthrough", "reset_on": "either"},
                ("reset",)),
    "rf_ev": ({"limit": 2, "variant": "reset_feedthrough", "reset_on": "rising",
               "count_on": "falling", "hit_value": 2}, ("reset", "event")),
    "rf_nz": ({"limit": 9, "variant": "reset_feedthrough", "count_on": "nonzero"},
              ("limit", "event")),
    "cl_free": ({"limit": 4, "variant": "clamped", "reset_on": "level", "initial": 2},
                ("reset",)),
    "cl_dyn": ({"limit": 9, "variant": "clamped", "count_on": "rising", "hit_value": 1},
               ("limit", "reset", "event")),
}


def _counter_dut():
    blocks, links, outs = [], [], []
    for name, (params, connected) in COUNTER_CASES.items():
        blocks.append(f"  {name}: {{type: Counter, params: {params!r}}}".replace("'", '"'))
        for port in connected:
            links.append(f"  - {port} -> {name}.{port}")
        for port in ("count", "wrap", "hit"):
            outs.append(f"{name}_{port}")
            links.append(f"  - {name}.{port} -> {name}_{port}")
    return ("servolink: 1\ninputs: [limit, reset, event]\noutputs: [" + ", ".join(outs) +
            "]\nblocks:\n" + "\n".join(blocks) + "\nlinks:\n" + "\n".join(links) + "\n")


# limit: 3 then 1 (dropping below the count), reset: a signed pulse train crossing and
# touching zero, event: a sine with exact zeros
COUNTER_TOP = """
servolink: 1
rate: 0.5
blocks:
  lim_hi: {type: Step, params: {step_time: 6.0, initial: 3.0, final: 1.0}}
  rs1: {type: Step, params: {step_time: 2.0, initial: 0.0, final: 1.0}}
  rs2: {type: Step, params: {step_time: 3.0, initial: 0.0, final: -2.0}}
  rs3: {type: Step, params: {step_time: 4.5, initial: 0.0, final: 1.0}}
  rs4: {type: Step, params: {step_time: 8.0, initial: 0.0, final: 1.0}}
  reset: {type: Sum, params: {signs: "++++"}}
  ev: {type: Sine, params: {frequency: 3.0}}
  dut: {subsystem: dut.yaml}
links:
  - lim_hi.y -> dut.limit
  - rs1.y -> reset.u1
  - rs2.y -> reset.u2
  - rs3.y -> reset.u3
  - rs4.y -> reset.u4
  - reset.y -> dut.reset
  - ev.y -> dut.event
"""


def test_counter_variants_modes_events_and_tuning(tmp_path):
    ex = export(tmp_path, _counter_dut(), COUNTER_TOP)
    assert "fr_bits.limit" not in ex.names and "st_free.limit" in ex.names
    assert "st_dyn.limit" not in ex.names  # the limit input is connected: never read
    ex.compare(30, changes={12: {"dut/st_free.limit": 1, "dut/rf_ev.hit_value": 0,
                                 "dut/cl_free.limit": 2}})


# -- DiscretePID ---------------------------------------------------------------------------
METHODS = ("forward_euler", "backward_euler", "trapezoidal")
PID_CASES = {}
for _form in ("parallel", "ideal"):
    for _im in METHODS:
        for _fm in METHODS:
            PID_CASES[f"{_form[0]}_{_im[0]}{_fm[0]}"] = (
                {"P": 1.5, "I": 2.0, "D": 0.3, "N": 8.0, "form": _form,
                 "integrator_method": _im, "filter_method": _fm,
                 "upper_limit": 1.2, "lower_limit": -0.8, "initial_integrator": 0.1,
                 "initial_filter": -0.2}, ())
for _form in ("parallel", "ideal"):
    f = _form[0]
    PID_CASES[f"{f}_clamp"] = ({"P": 2.0, "I": 5.0, "form": _form, "anti_windup": "clamping",
                                "integrator_method": "backward_euler",
                                "upper_limit": 0.5, "lower_limit": -0.5}, ())
    PID_CASES[f"{f}_clampneg"] = ({"P": -2.0, "I": -5.0, "form": _form,
                                   "anti_windup": "clamping",
                                   "upper_limit": 0.5, "lower_limit": -0.5}, ())
    PID_CASES[f"{f}_back"] = ({"P": 2.0, "I": 4.0, "D": 0.1, "N": 5.0, "form": _form,
                               "anti_windup": "back_calculation", "Kb": 3.0,
                               "integrator_method": "trapezoidal",
                               "upper_limit": 0.6, "lower_limit": -0.4}, ())
    PID_CASES[f"{f}_track"] = ({"P": 1.0, "I": 3.0, "form": _form, "tracking": True,
                                "Kt": 2.0, "anti_windup": "back_calculation",
                                "upper_limit": 0.7}, ("track",))
    PID_CASES[f"{f}_p0"] = ({"P": 0.0, "I": 3.0, "form": _form, "tracking": True,
                             "anti_windup": "back_calculation", "upper_limit": 0.7},
                            ("track",))
for _mode in ("rising", "falling", "either", "level"):
    PID_CASES[f"rst_{_mode}"] = ({"P": 1.0, "I": 2.0, "D": 0.2, "N": 4.0,
                                  "reset_on": _mode, "integrator_method": "trapezoidal",
                                  "filter_method": "backward_euler",
                                  "initial_integrator": 0.25, "initial_filter": 0.5},
                                 ("reset",))


def _pid_dut():
    blocks, links, outs = [], [], []
    for name, (params, connected) in PID_CASES.items():
        text = ", ".join(f"{k}: {v!r}" if not isinstance(v, bool) else f"{k}: {str(v).lower()}"
                         for k, v in params.items())
        blocks.append(f"  {name}: {{type: DiscretePID, params: {{{text}}}}}".replace("'", '"'))
        links.append(f"  - e -> {name}.e")
        for port in connected:
            links.append(f"  - {port} -> {name}.{port}")
        outs.append(f"{name}_u")
        links.append(f"  - {name}.u -> {name}_u")
    return ("servolink: 1\ninputs: [e, reset, track]\noutputs: [" + ", ".join(outs) +
            "]\nblocks:\n" + "\n".join(blocks) + "\nlinks:\n" + "\n".join(links) + "\n")


PID_TOP = """
servolink: 1
rate: 0.05
blocks:
  wave: {type: Sine, params: {amplitude: 1.5, frequency: 4.0, bias: 0.2}}
  kick: {type: Step, params: {step_time: 1.0, initial: 0.0, final: -1.0}}
  e: {type: Sum}
  r1: {type: Step, params: {step_time: 0.5, initial: 0.0, final: 1.0}}
  r2: {type: Step, params: {step_time: 0.7, initial: 0.0, final: -1.5}}
  r3: {type: Step, params: {step_time: 1.2, initial: 0.0, final: 0.5}}
  r4: {type: Step, params: {step_time: 1.6, initial: 0.0, final: 1.0}}
  reset: {type: Sum, params: {signs: "++++"}}
  track: {type: Sine, params: {amplitude: 0.3, frequency: 1.0}}
  dut: {subsystem: dut.yaml}
links:
  - wave.y -> e.u1
  - kick.y -> e.u2
  - e.y -> dut.e
  - r1.y -> reset.u1
  - r2.y -> reset.u2
  - r3.y -> reset.u3
  - r4.y -> reset.u4
  - reset.y -> dut.reset
  - track.y -> dut.track
"""


@pytest.fixture(scope="module")
def pid_export(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pid")
    return export(folder, _pid_dut(), PID_TOP)


def test_pid_every_form_method_antiwindup_tracking_reset(pid_export):
    assert pid_export.compare(60) == 60 * len(PID_CASES)
    clamp = set(pid_export.last["p_clamp_u"].values())
    assert {0.5, -0.5} <= clamp and len(clamp) > 5  # saturated both ways, and not only


def test_pid_tuning_mid_run(pid_export):
    names = pid_export.names
    assert {"i_tt.P", "i_tt.N", "p_back.Kb", "i_track.Kt", "p_ff.upper_limit"} <= names
    fixed = {v.name for v in pid_export.code.variables if v.variability == "fixed"}
    assert "p_ff.initial_integrator" in fixed and "p_ff.P" not in fixed
    changes = {20: {"dut/i_tt.P": 3.0, "dut/p_ff.I": -1.0, "dut/i_bb.D": 0.6,
                    "dut/p_tb.N": 20.0, "dut/i_back.Kb": 0.5, "dut/p_track.Kt": 6.0},
               35: {"dut/p_ff.upper_limit": 0.3, "dut/i_clamp.lower_limit": -0.1,
                    "dut/i_p0.P": 2.0, "dut/p_ft.P": 0.0}}
    pid_export.compare(60, changes=changes)


# -- RateTransition inside a multi-rate subsystem --------------------------------------------
RT_DUT = """
servolink: 1
inputs: [u]
outputs: [o_fast, o_zoh, o_slow, o_back, o_latest, o_cnt]
blocks:
  pre: {type: Gain, params: {k: 2.0}}
  down: {type: RateTransition, rate: 0.3}
  slow_gain: {type: Gain, params: {k: -1.0}}
  slow_delay: {type: UnitDelay, params: {initial: 0.5}}
  slow_sum: {type: Sum}
  up: {type: RateTransition, rate: 0.1, params: {initial: 7.0}}
  fast_sum: {type: Sum}
  down_latest: {type: RateTransition, rate: [0.2, 0.1], params: {transfer: latest}}
  cnt: {type: Counter, rate: 0.2, params: {limit: 3}}
  cnt_up: {type: RateTransition, rate: 0.1, params: {initial: -1.0}}
links:
  - u -> pre.u
  - pre.y -> down.in, fast_sum.u1, down_latest.in
  - down.out -> slow_gain.u, slow_delay.u, o_zoh
  - slow_gain.y -> slow_sum.u1
  - slow_delay.y -> slow_sum.u2
  - slow_sum.y -> up.in, o_slow
  - up.out -> fast_sum.u2, o_back
  - fast_sum.y -> o_fast
  - down_latest.out -> o_latest
  - cnt.count -> cnt_up.in
  - cnt_up.out -> o_cnt
"""

RT_TOP = """
servolink: 1
rate: 0.1
blocks:
  wave: {type: Sine, params: {amplitude: 1.0, frequency: 2.5}}
  dut: {subsystem: dut.yaml}
links:
  - wave.y -> dut.u
"""


def test_rate_transitions_fast_slow_and_slow_fast(tmp_path):
    ex = export(tmp_path, RT_DUT, RT_TOP)
    assert len(ex.sub.tasks) >= 3
    assert "up.initial" in ex.names and "down.initial" not in ex.names
    n = ex.compare(40, changes={17: {"dut/slow_gain.k": 4.0}})
    assert n > 40 * 3


# -- MovingAverage, Mux, Demux, Selector ----------------------------------------------------
VEC_DUT = """
servolink: 1
inputs: [a, b]
outputs: [o_ma1, o_ma3, o_vec, o_pick, o_first, o_d1, o_d2, o_d3, o_vma, o_vsat, o_vrel,
          o_vprod, o_vsw]
blocks:
  ma1: {type: MovingAverage, params: {window: 1}}
  ma3: {type: MovingAverage, params: {window: 3}}
  mux: {type: Mux, params: {count: 3}}
  mux2: {type: Mux, params: {count: 2}}
  pick: {type: Selector, params: {indices: [3, 0, 0]}}
  first: {type: Selector, params: {indices: [1]}}
  split: {type: Demux, params: {count: 3}}
  vma: {type: MovingAverage, params: {window: 2}}
  vsat: {type: Saturation, params: {lower: -0.25, upper: 0.25}}
  vrel: {type: Relational, params: {op: "<"}}
  vprod: {type: Product, params: {ops: "*/"}}
  vsw: {type: Switch, params: {threshold: 0.0}}
  pg: {type: Gain, params: {k: 3.0}}
links:
  - a -> ma1.u, ma3.u, mux.u1, mux2.u1, vrel.b, vprod.u2, vsw.ctrl
  - b -> mux.u3, mux2.u2
  - ma3.y -> mux.u2
  - mux.y -> pick.u, split.u, vma.u, vsat.u, vrel.a, vprod.u1, vsw.on_true
  - mux2.y -> first.u
  - split.y1 -> o_d1
  - split.y2 -> o_d2
  - split.y3 -> o_d3
  - first.y -> o_first
  - pick.y -> pg.u
  - pg.y -> vsw.on_false
  - ma1.y -> o_ma1
  - ma3.y -> o_ma3
  - mux.y -> o_vec
  - pick.y -> o_pick
  - vma.y -> o_vma
  - vsat.y -> o_vsat
  - vrel.y -> o_vrel
  - vprod.y -> o_vprod
  - vsw.y -> o_vsw
"""

VEC_TOP = """
servolink: 1
rate: 0.1
blocks:
  wave: {type: Sine, params: {amplitude: 0.7, frequency: 3.1, bias: 0.05}}
  t: {type: Clock}
  dut: {subsystem: dut.yaml}
links:
  - wave.y -> dut.a
  - t.y -> dut.b
"""


def test_moving_average_mux_demux_selector_and_vectors(tmp_path):
    write(tmp_path, "dut.yaml", VEC_DUT)
    text = VEC_DUT.replace("indices: [3, 0, 0]", "indices: [2, 0, 0]")
    ex = export(tmp_path, text, VEC_TOP)
    widths = {p.name: p.width for p in ex.sub.outputs}
    assert widths["o_vec"] == 3 and widths["o_pick"] == 3 and widths["o_first"] == 1
    ex.compare(25)


def test_selector_index_out_of_range_is_reported(tmp_path):
    with pytest.raises(GraphError, match="index 3 is out of range"):
        export(tmp_path, VEC_DUT, VEC_TOP)


# -- DiscreteIntegrator, DiscreteTransferFunction -------------------------------------------
PLANT_DUT = """
servolink: 1
inputs: [u, reset]
outputs: [o_fe, o_be, o_tr, o_lim, o_vec, o_tf1, o_tf2, o_tf0]
blocks:
  fe: {type: DiscreteIntegrator, params: {K: 2.0, initial: 0.5}}
  be: {type: DiscreteIntegrator, params: {method: backward_euler, upper_limit: 0.4,
                                          lower_limit: -0.3, initial: 1.0}}
  tr: {type: DiscreteIntegrator, params: {method: trapezoidal, K: -1.5, initial: -0.1}}
  lim: {type: DiscreteIntegrator, params: {method: trapezoidal, upper_limit: 0.2}}
  mux: {type: Mux}
  vec: {type: DiscreteIntegrator, params: {initial: [0.1, 0.2], upper_limit: 0.3}}
  tf1: {type: DiscreteTransferFunction, params: {num: [0.5], den: [1, -0.5]}}
  tf2: {type: DiscreteTransferFunction, params: {num: [1, 0.2, 0.3], den: [-2, 0.4, 0.1]}}
  tf0: {type: DiscreteTransferFunction, params: {num: [3], den: [2]}}
links:
  - u -> fe.u, be.u, tr.u, lim.u, mux.u1, tf1.u, tf2.u, tf0.u
  - reset -> be.reset, tr.reset, mux.u2, vec.reset
  - mux.y -> vec.u
  - fe.y -> o_fe
  - be.y -> o_be
  - tr.y -> o_tr
  - lim.y -> o_lim
  - vec.y -> o_vec
  - tf1.y -> o_tf1
  - tf2.y -> o_tf2
  - tf0.y -> o_tf0
"""

PLANT_TOP = """
servolink: 1
rate: 0.1
blocks:
  wave: {type: Sine, params: {amplitude: 1.0, frequency: 1.7}}
  r1: {type: Step, params: {step_time: 1.0, initial: 0.0, final: 1.0}}
  r2: {type: Step, params: {step_time: 1.4, initial: 0.0, final: -1.0}}
  reset: {type: Sum}
  dut: {subsystem: dut.yaml}
links:
  - wave.y -> dut.u
  - r1.y -> reset.u1
  - r2.y -> reset.u2
  - reset.y -> dut.reset
"""


def test_discrete_integrator_and_transfer_function(tmp_path):
    ex = export(tmp_path, PLANT_DUT, PLANT_TOP)
    assert {"tf2.num[2]", "tf2.den[1]", "be.K", "vec.initial[2]"} <= ex.names
    ex.compare(30, changes={12: {"dut/be.K": 3.0, "dut/lim.upper_limit": 0.05,
                                 "dut/tf2.den": [-1.0, 0.3, 0.2]}})


# -- random input trajectories: PID + Saturation + Counter ----------------------------------
MIX_DUT = """
servolink: 1
inputs: [e, reset, track]
outputs: [o_u, o_sat, o_count, o_wrap]
blocks:
  pid: {type: DiscretePID, params: {P: 1.3, I: 2.5, D: 0.2, N: 6.0, form: ideal,
                                    integrator_method: trapezoidal,
                                    filter_method: backward_euler, upper_limit: 1.0,
                                    lower_limit: -1.0, anti_windup: back_calculation,
                                    tracking: true, reset_on: either}}
  sat: {type: Saturation, params: {lower: -0.4, upper: 0.6}}
  cnt: {type: Counter, params: {limit: 4, variant: reset_feedthrough, count_on: rising,
                                reset_on: rising}}
links:
  - e -> pid.e, cnt.event
  - reset -> pid.reset, cnt.reset
  - track -> pid.track
  - pid.u -> sat.u
  - sat.y -> o_sat
  - pid.u -> o_u
  - cnt.count -> o_count
  - cnt.wrap -> o_wrap
"""


def _mix_top(steps_e, steps_r, amplitude, frequency):
    blocks = [f"  wave: {{type: Sine, params: {{amplitude: {amplitude!r}, "
              f"frequency: {frequency!r}}}}}",
              f"  e: {{type: Sum, params: {{signs: \"{'+' * (len(steps_e) + 1)}\"}}}}",
              f"  r: {{type: Sum, params: {{signs: \"{'+' * (len(steps_r) + 1)}\"}}}}",
              "  zero: {type: Step, params: {step_time: 100.0, initial: 0.0, final: 0.0}}",
              "  dut: {subsystem: dut.yaml}"]
    links = ["  - wave.y -> e.u1, dut.track", "  - zero.y -> r.u1", "  - e.y -> dut.e",
             "  - r.y -> dut.reset"]
    for group, steps in (("e", steps_e), ("r", steps_r)):
        for i, (tick, value) in enumerate(steps):
            blocks.append(f"  {group}{i}: {{type: Step, params: {{step_time: {tick * 0.1!r}, "
                          f"initial: 0.0, final: {value!r}}}}}")
            links.append(f"  - {group}{i}.y -> {group}.u{i + 2}")
    return ("servolink: 1\nrate: 0.1\nblocks:\n" + "\n".join(blocks) + "\nlinks:\n" +
            "\n".join(links) + "\n")


@pytest.fixture(scope="module")
def mix_export(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mix")
    top = _mix_top([(3, 1.0)], [(5, 1.0)], 1.0, 1.0)
    return export(folder, MIX_DUT, top), folder


values = st.floats(-3.0, 3.0, allow_nan=False).map(lambda x: round(x, 2))
step_lists = st.lists(st.tuples(st.integers(0, 40), values), min_size=1, max_size=5)


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(steps_e=step_lists, steps_r=step_lists, amplitude=values,
       frequency=st.floats(0.1, 8.0).map(lambda x: round(x, 3)), tune=st.integers(0, 40))
def test_random_trajectories_pid_saturation_counter(mix_export, steps_e, steps_r, amplitude,
                                                     frequency, tune):
    ex, folder = mix_export
    top = folder / "random_top.yaml"
    top.write_text(_mix_top(steps_e, steps_r, amplitude, frequency))
    # the C model depends on the subsystem only: the one built for the fixture serves
    ex.compare(45, changes={tune: {"dut/pid.P": 0.7, "dut/sat.upper": 0.2}}, top=str(top))


# -- what cannot be exported ------------------------------------------------------------------
def test_unsupported_block_lists_the_exportable_types(tmp_path):
    dut = """
    servolink: 1
    inputs: [u]
    outputs: [y]
    blocks:
      gain: {type: Gain}
      show: {type: Print}
    links:
      - u -> gain.u, show.u
      - gain.y -> y
    """
    top = """
    servolink: 1
    rate: 0.1
    blocks:
      t: {type: Clock}
      dut: {subsystem: dut.yaml}
    links:
      - t.y -> dut.u
    """
    write(tmp_path, "dut.yaml", dut)
    sub = extract(write(tmp_path, "top.yaml", top), "dut")
    with pytest.raises(GraphError) as info:
        generate(sub)
    text = str(info.value)
    assert "Print has no C emitter" in text and "dut/show" in text
    for name in ("DiscretePID", "Counter", "RateTransition", "MovingAverage", "Switch"):
        assert name in text
    assert set(exportable_types()) >= {"Constant", "Gain", "Sum", "Product", "Saturation",
                                       "UnitDelay",
                             "RateTransition", "Counter", "DiscretePID", "MovingAverage",
                             "Relational", "Switch", "Selector", "Mux", "Demux"}


def test_unsupported_configuration_names_the_block(tmp_path):
    dut = """
    servolink: 1
    inputs: [u]
    outputs: [y]
    blocks:
      mux: {type: Mux}
      gain: {type: Gain, params: {k: [1.0, 2.0]}}
    links:
      - u -> mux.u1, mux.u2
      - mux.y -> gain.u
      - gain.y -> y
    """
    top = """
    servolink: 1
    rate: 0.1
    blocks:
      t: {type: Clock}
      dut: {subsystem: dut.yaml}
    links:
      - t.y -> dut.u
    """
    write(tmp_path, "dut.yaml", dut)
    sub = extract(write(tmp_path, "top.yaml", top), "dut")
    with pytest.raises(GraphError, match="cannot export Gain with k") as info:
        generate(sub)
    assert "dut/gain" in str(info.value) and "a scalar gain" in str(info.value)


def test_algebraic_loop_inside_the_subsystem_is_reported(tmp_path):
    dut = """
    servolink: 1
    inputs: [u]
    outputs: [y]
    blocks:
      add: {type: Sum}
      gain: {type: Gain, params: {k: 0.5}}
    links:
      - u -> add.u1
      - gain.y -> add.u2
      - add.y -> gain.u, y
    """
    top = """
    servolink: 1
    rate: 0.1
    blocks:
      t: {type: Clock}
      dut: {subsystem: dut.yaml}
    links:
      - t.y -> dut.u
    """
    write(tmp_path, "dut.yaml", dut)
    with pytest.raises(GraphError, match="(?i)algebraic loop") as info:
        extract(write(tmp_path, "top.yaml", top), "dut")
    assert "dut/add" in str(info.value) and "dut/gain" in str(info.value)
