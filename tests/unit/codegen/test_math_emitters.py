"""Back-to-back tests of the math emitters (blocks/math/): every function and option,
simulated in Python and run as generated C (through ctypes), compared bit for bit at
every tick, on inputs that hit the domain edges. The inputs are two periodic Constants
whose values are staged before every tick (in Python) and set as the C model's inputs;
inside the subsystem a reciprocal and a square root of them give inf, -inf and NaN
inputs too (1/0, 1/-0.0, sqrt(-1)), which a graph parameter cannot hold."""
from __future__ import annotations

import itertools
import math
import struct
import textwrap

import numpy as np
import pytest
import yaml

from servolink.blocks.math.math_function import ONE_INPUT, TWO_INPUTS
from servolink.blocks.math.trigonometric import ANGLE_IN, ANGLE_OUT, HYPERBOLIC
from servolink.codegen.extract import extract
from servolink.codegen.model_c import generate
from servolink.codegen.native import NativeModel
from servolink.runtime.api.errors import GraphError

from .back_to_back import export_graph, python_outputs, top_graph


def same(a: float, b: float) -> bool:
    """Bit-identical doubles; any NaN equals any NaN (its sign bit is not specified)."""
    a, b = float(a), float(b)
    return (math.isnan(a) and math.isnan(b)) or struct.pack("<d", a) == struct.pack("<d", b)


# values of the inputs a and b, tick by tick: the finite domain edges (0, -0.0, +-1, 2
# for asin, pi/2 for tan, the overflow thresholds of exp and cosh, the halves of
# rounding, a subnormal), cycled against each other so the two-input functions see
# pow(0, -1), mod(u, 0), rem(u, 0), atan2(+-0, +-0) and the mixed signs
A_VALUES = [0.0, -0.0, 1.0, -1.0, 2.0, -2.0, 0.5, math.pi / 2, -math.pi / 2, 1000.0,
            -1000.0, 30.0, 90.0, 2.5, -2.5, 0.49999999999999994, 5e-324, 710.0, -745.5,
            3.7, -7.25, 1e308, 0.1, 180.0]
B_VALUES = [0.0, -1.0, 2.0, -0.0, 3.0, 0.5, -2.5, 1.0, 1e-300, 1000.0, -7.25]
# 24 and 11 have no common factor, so cycling both gives every pair (a, b) once
TICKS = len(A_VALUES) * len(B_VALUES)
A_TICKS = list(itertools.islice(itertools.cycle(A_VALUES), TICKS))
B_TICKS = list(itertools.islice(itertools.cycle(B_VALUES), TICKS))


def elementwise_blocks():
    """(name, type, params, arity) of every elementwise configuration."""
    found = []
    for f in ANGLE_IN + ANGLE_OUT + HYPERBOLIC:
        arity = 2 if f == "atan2" else 1
        found.append((f"trig_{f}", "Trigonometric", {"function": f}, arity))
        if f not in HYPERBOLIC:
            found.append((f"trig_{f}_deg", "Trigonometric", {"function": f, "degrees": True},
                          arity))
    for f in ONE_INPUT + TWO_INPUTS:
        found.append((f"fn_{f}", "MathFunction", {"function": f}, 2 if f in TWO_INPUTS else 1))
    for f in ("floor", "ceil", "round", "fix"):
        found.append((f"round_{f}", "Rounding", {"function": f}, 1))
    found += [("abs", "Abs", {}, 1), ("sign", "Sign", {}, 1),
              ("min2", "MinMax", {"function": "min", "count": 2}, 2),
              ("max2", "MinMax", {"function": "max", "count": 2}, 2),
              ("poly", "Polynomial", {"coefficients": [1.0, -3.0, 2.0]}, 1),
              ("poly1", "Polynomial", {"coefficients": [0.5]}, 1),
              ("poly_wide", "Polynomial", {"coefficients": [1e-3, -0.5, 2.0, 1e200, -4.0]}, 1)]
    return found


def dut_graph() -> str:
    """Each elementwise block three times: on (a, b), on (1/a, b) and on (sqrt(a), b);
    the reductions and matrix blocks on vectors made of those."""
    blocks = {"inv": {"type": "MathFunction", "params": {"function": "reciprocal"}},
              "root": {"type": "MathFunction", "params": {"function": "sqrt"}},
              "vec": {"type": "Mux", "params": {"count": 4}},
              "vec2": {"type": "Mux", "params": {"count": 4}},
              "six": {"type": "Mux", "params": {"count": 6}},
              "vabs": {"type": "Abs"},
              "vtrig": {"type": "Trigonometric", "params": {"function": "atan2"}},
              "vmin": {"type": "MinMax", "params": {"function": "min", "count": 2}},
              "min_el": {"type": "MinMax", "params": {"function": "min", "count": 1}},
              "max_el": {"type": "MinMax", "params": {"function": "max", "count": 1}},
              "dot": {"type": "DotProduct"},
              "t23": {"type": "Transpose", "params": {"rows": 2, "cols": 3}},
              "mm_vec": {"type": "MatrixMultiply", "params": {"rows": 3, "inner": 2,
                                                              "cols": 1}},
              "mm": {"type": "MatrixMultiply", "params": {"rows": 2, "inner": 3, "cols": 2}},
              "mm_t": {"type": "MatrixMultiply", "params": {"rows": 3, "inner": 2,
                                                            "cols": 3}},
              "pair": {"type": "Mux", "params": {"count": 2}}}
    links = ["a -> inv.u, root.u, vec.u1, vec2.u2, six.u1, pair.u2",
             "b -> vec.u2, vec2.u1, six.u2, vtrig.x, pair.u1",
             "inv.y -> vec.u3, vec2.u4, six.u3", "root.y -> vec.u4, vec2.u3, six.u4",
             "vec.y -> vabs.u, vtrig.y, vmin.u1, min_el.u, max_el.u, dot.a",
             "vec2.y -> vmin.u2, dot.b", "dot.y -> six.u5", "min_el.y -> six.u6",
             "six.y -> t23.u, mm.A",
             "t23.y -> mm_vec.A, mm.B, mm_t.A", "six.y -> mm_t.B", "pair.y -> mm_vec.B"]
    outputs = ["y_vabs", "y_vtrig", "y_vmin", "y_min_el", "y_max_el", "y_dot", "y_t23",
               "y_mm_vec", "y_mm", "y_mm_t"]
    for name in ("vabs", "vtrig", "vmin", "min_el", "max_el", "dot", "t23", "mm_vec",
                 "mm", "mm_t"):
        links.append(f"{name}.y -> y_{name}")
    for name, type_, params, arity in elementwise_blocks():
        for source, first in (("", "a"), ("_inv", "inv.y"), ("_root", "root.y")):
            block = f"{name}{source}"
            blocks[block] = {"type": type_, "params": dict(params)}
            ports = ("y", "x") if params.get("function") == "atan2" else \
                ("u1", "u2") if type_ == "MinMax" else ("u", "v")
            links.append(f"{first} -> {block}.{ports[0]}")
            if arity == 2:
                links.append(f"b -> {block}.{ports[1]}")
            links.append(f"{block}.y -> y_{block}")
            outputs.append(f"y_{block}")
    return yaml.safe_dump({"servolink": 1, "inputs": ["a", "b"], "outputs": outputs,
                           "blocks": blocks, "links": links}, sort_keys=False)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    return export_graph(tmp_path_factory.mktemp("math_emitters"), dut_graph(), ("a", "b"))


POLY_DUT = """
servolink: 1
inputs: [a, b]
outputs: [y_poly]
blocks:
  poly: {type: Polynomial, params: {coefficients: [1.0, -3.0, 2.0]}}
links:
  - a -> poly.u
  - poly.y -> y_poly
"""


def staged_inputs(changes=None):
    """What is staged before each tick: a and b, and changes {tick: {name: value}}."""
    return [{"ka.value": A_TICKS[k], "kb.value": B_TICKS[k]} | (changes or {}).get(k, {})
            for k in range(TICKS)]


def test_every_math_function_bit_identical_in_c_at_the_domain_edges(exported):
    python = python_outputs(exported, staged_inputs())
    sub, code = exported["sub"], exported["code"]
    nm = NativeModel(code, exported["lib"])
    nm.initialize()
    compared, non_finite = 0, 0
    for k in range(TICKS):
        nm.set("a", A_TICKS[k])
        nm.set("b", B_TICKS[k])
        nm.step()
        for port in sub.outputs:
            values = np.ravel(np.asarray(python[port.name][k], dtype=float))  # row-major
            assert len(values) == port.width, port.name
            for j, v in enumerate(values.tolist()):
                name = port.name if port.width == 1 else f"{port.name}[{j + 1}]"
                c = nm.get(name)
                assert same(v, c), (f"{name} at tick {k} (a={A_TICKS[k]!r}, "
                                    f"b={B_TICKS[k]!r}): Python {v!r} C {c!r}")
                compared += 1
                non_finite += not math.isfinite(v)
    # not vacuous: every outport at every tick, and the edges give NaN and inf often
    assert compared == TICKS * sum(p.width for p in sub.outputs)
    assert non_finite > TICKS * 10
    widths = {p.name: p.width for p in sub.outputs}
    assert widths["y_t23"] == 6 and widths["y_mm"] == 4 and widths["y_mm_vec"] == 3
    assert widths["y_dot"] == widths["y_min_el"] == 1 and widths["y_vabs"] == 4


def test_mod_rem_sign_helpers_written_once(exported):
    source = exported["code"].source
    for helper in ("sl_mod", "sl_rem", "sl_sign", "sl_min", "sl_max"):
        assert source.count(f"static double {helper}(") == 1, helper


def test_polynomial_coefficients_tuned_mid_run_in_both(tmp_path):
    """The coefficients are C parameters (element by element); a change at tick 30 gives
    the same values in both from there on."""
    exported = export_graph(tmp_path, textwrap.dedent(POLY_DUT).lstrip("\n"), ("a", "b"))
    new = [2.0, 0.25, -1.0]
    python = python_outputs(exported, staged_inputs({30: {"dut/poly.coefficients": new}}))
    nm = NativeModel(exported["code"], exported["lib"])
    nm.initialize()
    changed = 0
    for k in range(TICKS):
        if k == 30:
            for j, c in enumerate(new):
                nm.set(f"poly.coefficients[{j + 1}]", c)
        nm.set("a", A_TICKS[k])
        nm.set("b", B_TICKS[k])
        nm.step()
        v = python["y_poly"][k]
        assert same(v, nm.get("y_poly")), k
        if k >= 30 and math.isfinite(v):
            a = A_TICKS[k]
            assert v == (2.0 * a + 0.25) * a + -1.0  # Horner, the new coefficients
            changed += 1
    assert changed > 100


def export_single(tmp_path, block, inputs=("a", "b"), muxes=None):
    """Export a dut holding `block` (its graph entry) fed from Mux'es of the inputs."""
    dut = {"servolink": 1, "inputs": list(inputs), "outputs": ["y"],
           "blocks": {"blk": block}, "links": ["blk.y -> y"]}
    for port, count in (muxes or {}).items():
        dut["blocks"][f"mux_{port}"] = {"type": "Mux", "params": {"count": count}}
        dut["links"].append(f"mux_{port}.y -> blk.{port}")
        dut["links"] += [f"a -> mux_{port}.u{i}" for i in range(1, count + 1)]
    (tmp_path / "dut.yaml").write_text(yaml.safe_dump(dut, sort_keys=False))
    (tmp_path / "top.yaml").write_text(top_graph(("a", "b")))
    return generate(extract(str(tmp_path / "top.yaml"), "dut"))


@pytest.mark.parametrize("block, muxes, words", [
    ({"type": "DotProduct"}, {"a": 3, "b": 2}, "a and b of one width"),
    ({"type": "MatrixMultiply", "params": {"rows": 2, "inner": 2, "cols": 2}},
     {"A": 4, "B": 3}, "B of 4 elements (inner = 2 x cols = 2, row-major)"),
    ({"type": "MatrixMultiply", "params": {"rows": 2, "inner": 3, "cols": 1}},
     {"A": 4, "B": 3}, "A of 6 elements (rows = 2 x inner = 3, row-major)"),
    ({"type": "Transpose", "params": {"rows": 2, "cols": 2}}, {"u": 3},
     "u of 4 elements (rows = 2 x cols = 2, row-major)"),
    ({"type": "MathFunction", "params": {"function": "pow"}}, {"u": 3, "v": 2},
     "inputs of one width"),
])
def test_mismatched_widths_refused_at_export(tmp_path, block, muxes, words):
    with pytest.raises(GraphError) as err:
        export_single(tmp_path, block, muxes=muxes)
    assert "dut/blk" in str(err.value) and words in str(err.value)
