"""Back-to-back tests of the SCARA mapping emitters (PiecewiseMap, LateralStereo): the
Python simulation and the generated C (built with codegen.build.build_shared, run through
ctypes) compared bit for bit at every tick, on random inputs mixed with the boundaries
(box edges, one ulp past them, dx + d = 0 and just above, the clamp points) and NaN, as
scalars and as vectors, with tunable coefficients and limits changed mid-run in both; and
the setters' refusal of crossed boxes and limits.

The inputs are periodic Constants whose values are staged before every tick (in Python)
and set as the C model's inputs. A Constant cannot hold NaN, so the subsystem makes it:
sqrt(w) is 0 for w = 0 (a + 0 is a) and NaN for w = -1 (as tests/unit/codegen/
test_math_emitters.py makes its edges)."""
from __future__ import annotations

import ctypes
import math
import textwrap

import numpy as np
import pytest

from servolink.codegen.native import NativeModel

from .back_to_back import export_graph, python_outputs
from .test_emitters import same

# Three segments: two halves of the image with their own degrees (the second's Y in the
# row v), then a catch-all box, bounds infinite, below them (first box wins).
DUT = """
servolink: 1
inputs: [a, b, c, d, w]
outputs: [x1, y1, s1, x3, y3, s3, xv, yv, sv, z_rl, d_rl, l_rl, z_lr, d_lr, l_lr,
          zv, dv, lv]
blocks:
  nan: {type: MathFunction, params: {function: sqrt}}
  ua: {type: Sum}
  vb: {type: Sum}
  xc: {type: Sum}
  map1: {type: PiecewiseMap}
  map3: {type: PiecewiseMap, params: {
      boxes: [[0, 175, 0, 287], [176, 351, 0, 287], [-.inf, .inf, -.inf, .inf]],
      x_coefficients: [[-2.8282904, 676.89183], [1.5e-4, -2.83, 677.2], [0.5]],
      y_coefficients: [[5.203e-4, -0.5636046, 604.126309], [0.98, 101.5],
                       [2.0e-6, -1.0e-3, 0.25, 3.0]],
      y_variable: [x, v, x]}}
  uvec: {type: Mux, params: {count: 3}}
  mapv: {type: PiecewiseMap}
  st_rl: {type: LateralStereo}
  st_lr: {type: LateralStereo, params: {disparity: left_minus_right, z_min: -230.0,
                                        z_max: -100.0}}
  lvec: {type: Mux, params: {count: 3}}
  stv: {type: LateralStereo}
links:
  - w -> nan.u
  - a -> ua.u1
  - nan.y -> ua.u2, vb.u2, xc.u2
  - b -> vb.u1
  - c -> xc.u1
  - ua.y -> map1.u
  - b -> map1.v
  - a -> map3.u
  - vb.y -> map3.v
  - ua.y -> uvec.u1
  - a -> uvec.u2
  - c -> uvec.u3
  - uvec.y -> mapv.u
  - b -> mapv.v
  - xc.y -> st_rl.x_left
  - d -> st_rl.x_right, st_lr.x_left
  - c -> st_lr.x_right, lvec.u2
  - xc.y -> lvec.u1
  - a -> lvec.u3
  - lvec.y -> stv.x_left
  - d -> stv.x_right
  - map1.x -> x1
  - map1.y -> y1
  - map1.segment -> s1
  - map3.x -> x3
  - map3.y -> y3
  - map3.segment -> s3
  - mapv.x -> xv
  - mapv.y -> yv
  - mapv.segment -> sv
  - st_rl.z -> z_rl
  - st_rl.disparity -> d_rl
  - st_rl.limited -> l_rl
  - st_lr.z -> z_lr
  - st_lr.disparity -> d_lr
  - st_lr.limited -> l_lr
  - stv.z -> zv
  - stv.disparity -> dv
  - stv.limited -> lv
"""

INPORTS = ("a", "b", "c", "d", "w")
TICKS = 600
CHANGE_AT = 300
# Python names -> values (a nested list per segment); the C side sets them flat
CHANGES = {"dut/map3.x_coefficients": [[-2.5, 650.0], [2.0e-4, -2.9, 680.0], [-0.75]],
           "dut/map1.y_coefficients": [[4.0e-4, -0.5, 600.0]],
           "dut/st_rl.t0": -1900.0, "dut/st_rl.z_min": -200.0, "dut/stv.f": 3500.0,
           "dut/st_lr.dx_px": 90.0}


def up(x: float) -> float:
    return math.nextafter(x, math.inf)


def down(x: float) -> float:
    return math.nextafter(x, -math.inf)


# the box edges of map1 and map3 and one ulp either side of each, -0.0
U_EDGES = [0.0, -0.0, down(0.0), 175.0, up(175.0), 175.5, 176.0, down(176.0), 351.0,
           up(351.0), down(351.0), 352.0, -1.0]
V_EDGES = [0.0, down(0.0), 287.0, up(287.0), 143.5, -0.0, 288.0]
# disparities d = x_right - x_left: dx + d = 0 (d = -103), just above and below it, the
# paper's two points and the heights that clamp at -220 and at 0
D_EDGES = [-103.0, up(-103.0), down(-103.0), -102.0, 93.0, 102.0, 0.0, 50.0, 93.1, 500.0,
           -500.0, 88.0]


def inputs(seed: int = 4):
    """{name: [value per tick]}: random values, every third tick an edge."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(-20.0, 372.0, TICKS)
    b = rng.uniform(-15.0, 300.0, TICKS)
    c = rng.uniform(0.0, 352.0, TICKS)
    d = c + rng.uniform(-120.0, 150.0, TICKS)
    w = np.where(rng.uniform(size=TICKS) < 0.1, -1.0, 0.0)
    for k in range(0, TICKS, 3):
        a[k] = U_EDGES[(k // 3) % len(U_EDGES)]
        b[k] = V_EDGES[(k // 3) % len(V_EDGES)]
        d[k] = c[k] + D_EDGES[(k // 3) % len(D_EDGES)]
    return {"a": a.tolist(), "b": b.tolist(), "c": c.tolist(), "d": d.tolist(),
            "w": w.tolist()}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    return export_graph(tmp_path_factory.mktemp("scara_maps"),
                        textwrap.dedent(DUT).lstrip("\n"), INPORTS)


def staged_inputs(values, changes=None):
    """What is staged before each tick: the inputs' values, and changes at CHANGE_AT."""
    return [{f"k{name}.value": values[name][k] for name in values}
            | (changes if changes and k == CHANGE_AT else {}) for k in range(TICKS)]


def c_outputs(exported, values, changes=None):
    """The same ticks through the C model: {outport element name: [value per tick]}."""
    nm = NativeModel(exported["code"], exported["lib"])
    nm.initialize()
    ports = exported["sub"].outputs
    got = {}
    for k in range(TICKS):
        if changes and k == CHANGE_AT:
            for name, value in changes.items():
                base = name.removeprefix("dut/")
                if isinstance(value, list):
                    flat = [c for segment in value for c in segment]
                    for j, c in enumerate(flat):
                        nm.set(f"{base}[{j + 1}]", c)
                else:
                    nm.set(base, value)
        for name in values:
            nm.set(name, values[name][k])
        nm.step()
        for port in ports:
            for j in range(port.width):
                name = port.name if port.width == 1 else f"{port.name}[{j + 1}]"
                got.setdefault(name, []).append(nm.get(name))
    return got


def compare(exported, python, c):
    compared = 0
    for port in exported["sub"].outputs:
        for k in range(TICKS):
            values = np.ravel(np.asarray(python[port.name][k], dtype=float)).tolist()
            assert len(values) == port.width, port.name
            for j, v in enumerate(values):
                name = port.name if port.width == 1 else f"{port.name}[{j + 1}]"
                assert same(v, c[name][k]), f"{name} at tick {k}: Python {v!r} C {c[name][k]!r}"
                compared += 1
    return compared


@pytest.mark.parametrize("tuned", [False, True], ids=["fixed", "tuned_mid_run"])
def test_python_and_c_bit_identical(exported, tuned):
    values = inputs()
    changes = CHANGES if tuned else None
    python = python_outputs(exported, staged_inputs(values, changes))
    c = c_outputs(exported, values, changes)
    widths = {p.name: p.width for p in exported["sub"].outputs}
    assert widths["xv"] == widths["sv"] == widths["zv"] == widths["lv"] == 3
    assert compare(exported, python, c) == TICKS * sum(widths.values())
    # not vacuous: every segment and none were used, NaN came through, and the stereo
    # blocks clamped at both ends and found no height
    # (map3's catch-all box holds every point but one with a NaN coordinate)
    assert {-1, 0, 1, 2} == set(python["s3"]) and {-1, 0} == set(python["s1"])
    assert sum(math.isnan(x) for x in python["x1"]) > 50
    assert sum(math.isnan(x) for x in python["y3"]) > 20  # v is NaN: no box holds it
    z_rl = python["z_rl"]
    assert -220.0 in z_rl and 0.0 in z_rl and sum(math.isnan(z) for z in z_rl) > 20
    assert sum(not lim for lim in python["l_rl"]) > 50
    z_lr = python["z_lr"]
    assert -230.0 in z_lr and -100.0 in z_lr
    if tuned:
        assert -200.0 in z_rl[CHANGE_AT:] and -220.0 not in z_rl[CHANGE_AT:]
        k = next(k for k in range(CHANGE_AT, TICKS) if python["s3"][k] == 2.0)
        assert python["x3"][k] == -0.75  # the catch-all's tuned constant X
        # the tuned catch-all Y in x, by Horner's rule, at X = -0.75
        assert python["y3"][k] == ((2.0e-6 * -0.75 + -1.0e-3) * -0.75 + 0.25) * -0.75 + 3.0


def refusal(exported, name, value):
    """The words NAME_set_refusal gives for this set on a fresh C model (None: taken)."""
    nm = NativeModel(exported["code"], exported["lib"])
    nm.initialize()
    why = getattr(nm.lib, f"{exported['code'].name}_set_refusal")
    why.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_double]
    why.restype = ctypes.c_char_p
    words = why(nm.ptr, nm.vr[name], float(value))
    return None if words is None else words.decode()


def test_setters_refuse_crossed_boxes_and_limits(exported):
    # map1's box is [0, 351, 0, 287]: u_min above u_max, v_max below v_min
    assert "map1.boxes[1] <= map1.boxes[2] (segment 0: u_min <= u_max)" in \
        refusal(exported, "map1.boxes[1]", 400.0)
    assert "segment 1: v_min <= v_max" in refusal(exported, "map3.boxes[8]", -1.0)
    assert refusal(exported, "map1.boxes[2]", 300.0) is None
    assert refusal(exported, "st_rl.z_min", 10.0) == "st_rl.z_min <= st_rl.z_max"
    assert refusal(exported, "st_rl.z_max", -300.0) == "st_rl.z_min <= st_rl.z_max"
    assert "(0, inf]" in refusal(exported, "st_rl.dx_px", 0.0)
    assert refusal(exported, "map3.x_coefficients[6]", float("nan")) is not None


def test_parameters_exported_segment_after_segment(exported):
    variables = {v.name: v for v in exported["code"].variables}
    # map3: 2 + 3 + 1 X coefficients, 3 + 2 + 4 Y coefficients, 3 boxes of 4
    assert {f"map3.x_coefficients[{j}]" for j in range(1, 7)} <= set(variables)
    assert "map3.x_coefficients[7]" not in variables
    assert "map3.y_coefficients[9]" in variables and "map3.boxes[12]" in variables
    assert variables["map3.x_coefficients[6]"].start == 0.5
    assert variables["map3.x_coefficients[1]"].variability == "tunable"
    assert variables["map3.boxes[1]"].variability == "fixed"
    assert variables["st_rl.t0"].variability == "tunable"
    assert variables["st_rl.t0"].units == "mm" and variables["st_rl.dx_px"].units == "px"
