"""IBVS's C code (codegen/emitters/ibvs.py) against the Python block, tick by tick, over
random point sets: the error, its norm, the interaction matrix and `valid` bit for bit;
the twist v to 1e-12 relative (of max|v|, where cond(L_r) <= 1e3; see
RELATIVE), because the C pseudo-inverse is its own one-sided Jacobi
SVD and the block's is LAPACK's (docs/codegen.md, "Where C and Python are not
bit-identical").

The subsystem takes the points as scalar inputs (exported inputs are scalars) and Muxes
them row-major, [x0, y0, x1, y1, ...], into seven IBVS blocks: four points with each
interaction matrix, the adaptive gain, eye_to_hand and a pan-tilt's dofs, three points
(every fifth tick collinear in space: L is then rank-deficient) and one point (L of rank 2 for six
columns). The Python side is the same block type, made with the same parameters
(make_block) and given the same values as arrays. Every seventh tick one coordinate is
NaN (a lost point: v zero, valid 0), every eleventh s = s* (v exactly zero), every
thirteenth a depth is negative."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from servolink.codegen.build import build_shared
from servolink.codegen.extract import extract
from servolink.codegen.model_c import generate
from servolink.codegen.native import NativeModel
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block

from .test_emitters import same

TICKS = 400
N = 4
NAMES = ([f"{c}{i}" for i in range(N) for c in "xy"]
         + [f"{c}s{i}" for i in range(N) for c in "xy"]
         + [f"z{i}" for i in range(N)] + [f"zs{i}" for i in range(N)])

# name -> (params, number of points, inputs connected)
BLOCKS = {
    "cur": ({"n_points": 4}, 4, ("s", "s_star", "Z", "Z_star")),
    "mean_adaptive": ({"n_points": 4, "interaction": "mean", "gain": "adaptive",
                       "lambda_0": 4.0, "lambda_inf": 0.4, "slope_0": 30.0}, 4,
                      ("s", "s_star", "Z", "Z_star")),
    "desired_eye_to_hand": ({"n_points": 4, "interaction": "desired", "lambda_0": 0.7,
                             "configuration": "eye_to_hand"}, 4, ("s", "s_star", "Z_star")),
    "pan_tilt": ({"n_points": 4, "dofs": [3, 4], "lambda_0": 2.0}, 4,
                 ("s", "s_star", "Z", "Z_star")),
    "constant_depth": ({"n_points": 4, "lambda_0": 0.5}, 4, ("s", "s_star", "Z_star")),
    "three": ({"n_points": 3, "rcond": "1.0e-9"}, 3,
              ("s", "s_star", "Z", "Z_star")),
    "one": ({"n_points": 1, "gain": "adaptive", "lambda_0": 1.5, "lambda_inf": 1.5}, 1,
            ("s", "s_star", "Z", "Z_star")),
}
OUTPUTS = ("v", "e", "e_norm", "L", "valid")
PORTS = {"s": ("x", "y"), "s_star": ("xs", "ys"), "Z": ("z",), "Z_star": ("zs",)}


def flow(params):
    """The parameters as a YAML flow mapping (rcond's text keeps the dot YAML needs)."""
    return str(params).replace("'", "")


def dut_yaml():
    blocks, links, outputs = {}, [], []
    for name, (params, n, connected) in BLOCKS.items():
        blocks[name] = f"{{type: IBVS, params: {flow(params)}}}"
        for port in connected:
            mux = f"{name}_{port}"
            blocks[mux] = f"{{type: Mux, params: {{count: {n * len(PORTS[port])}}}}}"
            elements = [f"{c}{i}" for i in range(n) for c in PORTS[port]]
            links += [f"{element} -> {mux}.u{j + 1}" for j, element in enumerate(elements)]
            links.append(f"{mux}.y -> {name}.{port}")
        for out in OUTPUTS:
            outputs.append(f"{name}_{out}")
            links.append(f"{name}.{out} -> {name}_{out}")
    text = ["servolink: 1", f"inputs: [{', '.join(NAMES)}]",
            f"outputs: [{', '.join(outputs)}]", "blocks:"]
    text += [f"  {name}: {spec}" for name, spec in blocks.items()]
    text += ["links:"] + [f"  - {link}" for link in links]
    return "\n".join(text) + "\n"


TOP = "\n".join(
    ["servolink: 1", "rate: 0.04", "blocks:"]
    + [f"  k_{name}: {{type: Constant, rate: 0.04, params: {{value: 1.0}}}}" for name in NAMES]
    + ["  dut: {subsystem: dut.yaml}", "links:"]
    + [f"  - k_{name}.y -> dut.{name}" for name in NAMES]) + "\n"


def random_ticks(seed=18):
    """{input name: [value per tick]}: four random points in front of the camera, seen from
    a current and a desired pose, with the rank-deficient and lost-point ticks."""
    rng = np.random.default_rng(seed)
    ticks = []
    for k in range(TICKS):
        cur = np.column_stack([rng.uniform(-0.4, 0.4, (N, 2)), rng.uniform(0.3, 3.0, N)])
        des = np.column_stack([rng.uniform(-0.4, 0.4, (N, 2)), rng.uniform(0.3, 3.0, N)])
        if k % 5 == 0:  # points 0, 1, 2 on one 3D line, in both views
            for points in (cur, des):  # between the two: in front of the camera
                points[2] = points[0] + rng.uniform(0.2, 0.8) * (points[1] - points[0])
        s, s_star = cur[:, :2] / cur[:, 2:], des[:, :2] / des[:, 2:]
        if k % 11 == 0:
            s, cur = s_star.copy(), des.copy()
        values = dict(zip(NAMES, list(s.ravel()) + list(s_star.ravel())
                          + list(cur[:, 2]) + list(des[:, 2])))
        if k % 7 == 0:
            values[NAMES[rng.integers(0, 4 * N)]] = float("nan")
        if k % 13 == 0:
            values[f"z{rng.integers(0, N)}"] = -0.5
        ticks.append({name: float(value) for name, value in values.items()})
    return ticks


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ibvs")
    (folder / "dut.yaml").write_text(dut_yaml())
    (folder / "top.yaml").write_text(TOP)
    sub = extract(str(folder / "top.yaml"), "dut")
    code = generate(sub)
    return {"code": code, "lib": build_shared(code, str(folder / "build"))}


def python_block(name):
    params, n, connected = BLOCKS[name]
    block = make_block("IBVS", Ts=0.04, connected=connected, **yaml.safe_load(flow(params)))
    block.start()
    return block, n, connected


def python_inputs(values, n, connected):
    arrays = {"s": [[values[f"x{i}"], values[f"y{i}"]] for i in range(n)],
              "s_star": [[values[f"xs{i}"], values[f"ys{i}"]] for i in range(n)],
              "Z": [values[f"z{i}"] for i in range(n)],
              "Z_star": [values[f"zs{i}"] for i in range(n)]}
    return [np.array(arrays[port]) if port in connected else None
            for port in ("s", "s_star", "Z", "Z_star")]


def c_values(nm, port, width):
    return [nm.get(port if width == 1 else f"{port}[{j + 1}]") for j in range(width)]


# How close two SVDs can be. Both are backward stable, so L_r^+ e from either carries an
# error of a few eps * cond(L_r) * max|v| (cond over the singular values kept): it is
# measured against max|v|, not against each component, because a component that is a
# sum cancelling to near zero (the absolute floor near 0) has the error of the terms it
# sums, of size max|v|. Over these random sets 1e-12 holds wherever cond(L_r) <= 1e3
# (about 99.5 % of them; the measured error stayed under 17 eps cond); a few three-point
# sets near a singular configuration have cond up to 1e6, where no two SVDs agree to
# 1e-12 and the bound is 32 eps cond. A v that is exactly zero (s = s*) is zero in both.
RELATIVE = 1e-12
WELL_CONDITIONED = 1e3
EPS = np.finfo(float).eps


def tolerance(block, L):
    sigma = np.linalg.svd(L[:, [int(d) for d in block.dofs]], compute_uv=False)
    kept = sigma[sigma > block.rcond * sigma[0]]
    cond = kept[0] / kept[-1]
    return (RELATIVE if cond <= WELL_CONDITIONED else 32 * EPS * cond), cond


def test_c_twist_matches_python_to_1e_12_and_the_rest_bit_for_bit(exported):
    nm = NativeModel(exported["code"], exported["lib"])
    nm.initialize()
    blocks = {name: python_block(name) for name in BLOCKS}
    worst = 0.0
    counts = {"valid": 0, "lost": 0, "zero": 0, "rank_deficient": 0, "at_1e-12": 0}
    for k, values in enumerate(random_ticks()):
        for name, value in values.items():
            nm.set(name, value)
        nm.step()
        for name, (block, n, connected) in blocks.items():
            v, e, e_norm, L, valid = block.output(*python_inputs(values, n, connected))
            for port, py in (("e", e), ("e_norm", e_norm), ("L", L), ("valid", valid)):
                flat = np.ravel(np.asarray(py, dtype=float)).tolist()
                got = c_values(nm, f"{name}_{port}", len(flat))
                for j, (a, b) in enumerate(zip(flat, got)):
                    assert same(a, b), f"{name}.{port}[{j}] at tick {k}: Python {a!r} C {b!r}"
            got = np.array(c_values(nm, f"{name}_v", 6))
            if not valid:
                assert got.tolist() == [0.0] * 6 and v.tolist() == [0.0] * 6
                counts["lost"] += 1
                continue
            counts["valid"] += 1
            scale = float(np.max(np.abs(v)))
            if scale == 0.0:
                counts["zero"] += 1
                assert got.tolist() == [0.0] * 6, (name, k, got)
                continue
            dofs = [int(d) for d in block.dofs]
            for j in set(range(6)) - set(dofs):  # not actuated: zero in both
                assert v[j] == 0.0 and got[j] == 0.0
            if name == "three" and k % 5 == 0:
                counts["rank_deficient"] += 1
            error = float(np.max(np.abs(got - v))) / scale
            worst = max(worst, error)
            bound, cond = tolerance(block, L)
            counts["at_1e-12"] += bound == RELATIVE
            assert error <= bound, (name, k, v.tolist(), got.tolist(), error, cond)
    # not vacuous: every kind of tick was there
    assert counts["lost"] > 50 and counts["zero"] > 50 and counts["rank_deficient"] > 40
    assert counts["valid"] > 2000 and counts["at_1e-12"] > 0.98 * (counts["valid"] -
                                                                   counts["zero"])
    assert worst > 0.0  # the two SVDs do differ: the comparison is not of one code


def test_the_three_collinear_points_are_rank_deficient_and_one_point_has_rank_two():
    """The rank-deficient sets are what the test calls them: numpy's singular values of
    the three-point L have one below 1e-9 of the largest on the collinear ticks, and a
    point's L has two singular values only."""
    block, n, connected = python_block("three")
    for k, values in enumerate(random_ticks()[:60]):
        if k % 5 or k % 7 == 0 or k % 13 == 0 or k % 11 == 0:
            continue
        _, _, _, L, valid = block.output(*python_inputs(values, n, connected))
        assert valid
        sigma = np.linalg.svd(L, compute_uv=False)
        assert sigma[-1] < 1e-9 * sigma[0], (k, sigma)
    one, n, connected = python_block("one")
    _, _, _, L, _ = one.output(*python_inputs(random_ticks()[1], n, connected))
    assert np.linalg.matrix_rank(L) == 2


def test_the_setters_refuse_lambda_inf_above_lambda_0(exported):
    nm = NativeModel(exported["code"], exported["lib"])
    nm.initialize()
    with pytest.raises(GraphError):
        nm.set("mean_adaptive.lambda_inf", 5.0)
    nm.set("mean_adaptive.lambda_inf", 4.0)  # equal: a constant gain, accepted
