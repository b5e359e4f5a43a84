"""The pose blocks (blocks/pose): hand-computed rotations, round trips at random poses,
the near-0 and near-pi theta-u cases, gimbal lock, an independent implementation
(OpenCV's cv2.Rodrigues) and the C code bit for bit at random inputs."""
from __future__ import annotations

import math
import struct
import textwrap

import cv2
import numpy as np
import pytest

from servolink.codegen.build import build_shared
from servolink.codegen.extract import extract
from servolink.codegen.model_c import generate
from servolink.codegen.native import NativeModel
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block

RNG_SEED = 18


def pose(vector, rotation="theta_u"):
    return make_block("PoseFromVector", rotation=rotation).output(vector)


def vector(T, rotation="theta_u"):
    return make_block("PoseToVector", rotation=rotation).output(T)


def rot_x(a):
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def rot_y(a):
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def rot_z(a):
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def random_axis(rng):
    axis = rng.normal(size=3)
    return axis / np.linalg.norm(axis)


def random_theta_u_vector(rng, angle_max=math.pi):
    return np.concatenate([rng.uniform(-2, 2, 3),
                           random_axis(rng) * rng.uniform(0.0, angle_max)])


# -- hand-computed cases -----------------------------------------------------------------

def test_quarter_turn_about_z_written_out():
    # Rz(90 deg): x goes to y, y to -x; the translation is copied
    T = pose([1.0, 2.0, 3.0, 0.0, 0.0, math.pi / 2])
    expected = np.array([[0.0, -1.0, 0.0, 1.0], [1.0, 0.0, 0.0, 2.0],
                         [0.0, 0.0, 1.0, 3.0], [0.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(T, expected, atol=1e-16)
    assert T[3].tolist() == [0.0, 0.0, 0.0, 1.0]


def test_theta_u_of_known_rotations():
    # Rx(90 deg) written out: theta u = (pi/2, 0, 0)
    rx = np.eye(4)
    rx[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    np.testing.assert_allclose(vector(rx), [0, 0, 0, math.pi / 2, 0, 0], atol=1e-15)
    # the cyclic permutation x -> y -> z -> x is 120 deg about (1, 1, 1)/sqrt(3)
    cyc = np.eye(4)
    cyc[:3, :3] = [[0, 0, 1], [1, 0, 0], [0, 1, 0]]
    tu = (2 * math.pi / 3) / math.sqrt(3)
    np.testing.assert_allclose(vector(cyc), [0, 0, 0, tu, tu, tu], atol=1e-15)
    # a half turn about y: diag(-1, 1, -1), the near-pi branch, theta = pi exactly
    half = np.diag([-1.0, 1.0, -1.0, 1.0])
    np.testing.assert_allclose(np.abs(vector(half)), [0, 0, 0, 0, math.pi, 0], atol=1e-15)


def test_the_review_start_pose():
    # ViSP's vpHomogeneousMatrix(0.15, -0.1, 1, 10 deg, -10 deg, 50 deg): R from
    # Rodrigues' formula with numpy's matrix algebra (an independent evaluation)
    w = np.radians([10.0, -10.0, 50.0])
    theta = np.linalg.norm(w)
    k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / theta
    R = np.eye(3) + math.sin(theta) * k + (1 - math.cos(theta)) * (k @ k)
    T = pose([0.15, -0.1, 1.0, *w])
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], [0.15, -0.1, 1.0], atol=0)


def test_rpy_is_rx_ry_rz_and_inverts():
    r, p, y = 0.3, -0.7, 2.5
    T = pose([0.0, 0.0, 0.0, r, p, y], rotation="rpy")
    np.testing.assert_allclose(T[:3, :3], rot_x(r) @ rot_y(p) @ rot_z(y), atol=1e-15)
    np.testing.assert_allclose(vector(T, rotation="rpy")[3:], [r, p, y], atol=1e-15)


# -- round trips ---------------------------------------------------------------------------

def test_theta_u_round_trips_at_random_poses():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(2000):
        p = random_theta_u_vector(rng)
        T = pose(p)
        np.testing.assert_allclose(vector(T), p, atol=1e-12, rtol=0)
        np.testing.assert_allclose(pose(vector(T)), T, atol=1e-12, rtol=0)
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-15)


def test_rpy_round_trips_at_random_poses():
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(2000):
        p = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-math.pi, math.pi, 1),
                            rng.uniform(-math.pi / 2, math.pi / 2, 1),
                            rng.uniform(-math.pi, math.pi, 1)])
        T = pose(p, "rpy")
        np.testing.assert_allclose(vector(T, "rpy"), p, atol=1e-12, rtol=0)
        np.testing.assert_allclose(pose(vector(T, "rpy"), "rpy"), T, atol=1e-12, rtol=0)


@pytest.mark.parametrize("angle", [0.0, 1e-300, 1e-12, 1e-9, 0.99e-8, 1.01e-8, 1e-7,
                                   1e-5, 1e-3])
def test_theta_u_near_zero(angle):
    # the small-angle forms below 1e-8 rad and Rodrigues' above give the same angle,
    # to 1e-12 of itself: the skew part 2 sin(theta) u holds it without cancellation
    rng = np.random.default_rng(RNG_SEED + 2)
    for _ in range(50):
        w = random_axis(rng) * angle
        T = pose([0.0, 0.0, 0.0, *w])
        np.testing.assert_allclose(vector(T)[3:], w, rtol=0, atol=1e-12 * angle + 1e-300)
        np.testing.assert_allclose(T[:3, :3], np.eye(3) + np.array(
            [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]), atol=angle**2 + 1e-16)


@pytest.mark.parametrize("gap", [0.1, 0.0142, 0.0141, 1e-3, 1e-6, 1e-10])
def test_theta_u_near_pi(gap):
    # theta = pi - gap: 1 + cos(theta) = 1 - cos(gap) crosses the 1e-4 bound between
    # 0.0142 and 0.0141, so both branches are met; the angle and the axis come back to
    # 1e-12 on either side
    rng = np.random.default_rng(RNG_SEED + 3)
    for _ in range(200):
        w = random_axis(rng) * (math.pi - gap)
        np.testing.assert_allclose(vector(pose([0.0, 0.0, 0.0, *w]))[3:], w, atol=1e-12,
                                   rtol=0)


def test_theta_u_at_pi_is_a_half_turn_either_way():
    rng = np.random.default_rng(RNG_SEED + 4)
    for _ in range(200):
        w = random_axis(rng) * math.pi
        T = pose([0.0, 0.0, 0.0, *w])
        back = vector(T)[3:]
        assert abs(np.linalg.norm(back) - math.pi) < 1e-12
        # +-u is the same half turn: the axis up to its sign, and the same matrix
        assert min(np.abs(back - w).max(), np.abs(back + w).max()) < 1e-12
        np.testing.assert_allclose(pose([0.0, 0.0, 0.0, *back]), T, atol=1e-12)


def test_a_vector_longer_than_pi_is_the_shorter_turn_the_other_way():
    u = np.array([0.0, 0.6, 0.8])
    back = vector(pose([0.0, 0.0, 0.0, *(u * 4.0)]))[3:]
    np.testing.assert_allclose(back, -u * (2 * math.pi - 4.0), atol=1e-14)


def test_rpy_at_gimbal_lock_keeps_the_rotation():
    # p = +-pi/2: only r + y (or r - y) is defined; r is 0 and y takes it, R is exact
    for p in (math.pi / 2, -math.pi / 2, math.pi / 2 - 1e-9, -math.pi / 2 + 1e-12):
        for r, y in ((0.4, -1.1), (2.0, 3.0), (-3.0, 0.2)):
            T = pose([0.1, 0.2, 0.3, r, p, y], "rpy")
            back = vector(T, "rpy")
            np.testing.assert_allclose(pose(back, "rpy"), T, atol=1e-12)
            assert abs(back[4] - p) < 1e-7


# -- an independent implementation: OpenCV ------------------------------------------------

def test_theta_u_agrees_with_cv2_rodrigues():
    rng = np.random.default_rng(RNG_SEED + 5)
    for _ in range(500):
        w = random_axis(rng) * rng.uniform(0.0, math.pi - 0.05)
        R_cv, _ = cv2.Rodrigues(w.reshape(3, 1))
        T = pose([0.0, 0.0, 0.0, *w])
        np.testing.assert_allclose(T[:3, :3], R_cv, atol=1e-12, rtol=0)
        w_cv, _ = cv2.Rodrigues(np.ascontiguousarray(T[:3, :3]))
        np.testing.assert_allclose(vector(T)[3:], w_cv.ravel(), atol=1e-12, rtol=0)


# -- composition and inverse -------------------------------------------------------------

def test_composition_is_the_matrix_product_and_with_the_inverse_the_identity():
    rng = np.random.default_rng(RNG_SEED + 6)
    compose, invert = make_block("PoseCompose"), make_block("PoseInvert")
    for _ in range(500):
        a, b = pose(random_theta_u_vector(rng)), pose(random_theta_u_vector(rng))
        np.testing.assert_allclose(compose.output(a, b), a @ b, atol=1e-15, rtol=0)
        inverse = invert.output(a)
        np.testing.assert_allclose(inverse, np.linalg.inv(a), atol=1e-14, rtol=0)
        np.testing.assert_allclose(compose.output(a, inverse), np.eye(4), atol=1e-14, rtol=0)
        np.testing.assert_allclose(compose.output(inverse, a), np.eye(4), atol=1e-14, rtol=0)


def test_a_flat_row_major_pose_is_accepted():
    a = pose([0.1, 0.2, 0.3, 0.4, -0.5, 0.6])
    np.testing.assert_array_equal(make_block("PoseInvert").output(a.ravel()),
                                  make_block("PoseInvert").output(a))


# -- mistakes --------------------------------------------------------------------------------

def test_a_non_rigid_pose_is_refused_with_what_is_accepted():
    invert = make_block("PoseInvert")
    scaled = np.diag([2.0, 2.0, 2.0, 1.0])
    with pytest.raises(GraphError, match=r"input a is not a rigid transform.*"
                                         r"R\^T R = I within 1e-06, det R = \+1"):
        invert.output(scaled)
    with pytest.raises(GraphError, match="not a rigid transform"):
        invert.output(np.diag([1.0, 1.0, -1.0, 1.0]))  # a mirror
    bottom = np.eye(4)
    bottom[3, 0] = 0.5
    with pytest.raises(GraphError, match="not a rigid transform"):
        make_block("PoseCompose").output(np.eye(4), bottom)
    with pytest.raises(GraphError, match="not a rigid transform"):
        make_block("PoseToVector").output(np.full((4, 4), np.nan))


def test_wrong_shapes_name_the_port_and_the_accepted_shape():
    with pytest.raises(GraphError, match=r"test_posecompose.*input b has shape \(3, 3\)"):
        make_block("PoseCompose").output(np.eye(4), np.eye(3))
    with pytest.raises(GraphError, match=r"input p has shape \(3,\), not a 6-vector"):
        make_block("PoseFromVector").output([1.0, 2.0, 3.0])


def test_an_unknown_rotation_form_is_refused():
    with pytest.raises(GraphError, match="rotation.*quaternion.*rpy, theta_u"):
        make_block("PoseFromVector", rotation="quaternion")


# -- the C code, bit for bit ---------------------------------------------------------------

def bits(x) -> bytes:
    return struct.pack("<d", float(x))


class CModel:
    """A `dut` subsystem (scalar inports, whatever outports) built as C and driven
    directly: set the inputs, one step, read the outputs."""

    def __init__(self, folder, dut: str, inputs: list[str]):
        (folder / "dut.yaml").write_text(textwrap.dedent(dut).lstrip("\n"))
        # one Clock per inport (not a Constant: a subsystem fed by constants only would
        # be constant; not one Clock for all: inports fed by one signal become one input)
        sources = "\n".join(f"  {n}_src: {{type: Clock}}" for n in inputs)
        links = "\n".join(f"  - {n}_src.y -> dut.{n}" for n in inputs)
        (folder / "top.yaml").write_text(f"servolink: 1\nrate: 0.04\nblocks:\n{sources}\n"
                                         f"  dut: {{subsystem: dut.yaml}}\nlinks:\n{links}\n")
        self.code = generate(extract(str(folder / "top.yaml"), "dut"))
        self.model = NativeModel(self.code, build_shared(self.code, str(folder / "build")))
        self.model.initialize()

    def run(self, inputs: dict[str, float], outputs: dict[str, int]) -> dict[str, list]:
        for name, value in inputs.items():
            self.model.set(name, float(value))
        self.model.step()
        return {name: [self.model.get(f"{name}[{j + 1}]") for j in range(width)]
                for name, width in outputs.items()}


def assert_bits(python, c, what):
    python = np.ravel(python).tolist()
    assert len(python) == len(c), what
    for j, (x, y) in enumerate(zip(python, c)):
        assert bits(x) == bits(y), f"{what}[{j}]: Python {x!r} C {y!r}"


POSE_DUT = """
servolink: 1
inputs: [p1, p2, p3, p4, p5, p6, q1, q2, q3, q4, q5, q6]
outputs: [a, b, ab, inv, tu, rpy]
blocks:
  pv: {type: Mux, params: {count: 6}}
  qv: {type: Mux, params: {count: 6}}
  from_tu: {type: PoseFromVector, params: {rotation: theta_u}}
  from_rpy: {type: PoseFromVector, params: {rotation: rpy}}
  compose: {type: PoseCompose}
  invert: {type: PoseInvert}
  to_tu: {type: PoseToVector, params: {rotation: theta_u}}
  to_rpy: {type: PoseToVector, params: {rotation: rpy}}
links:
  - p1 -> pv.u1
  - p2 -> pv.u2
  - p3 -> pv.u3
  - p4 -> pv.u4
  - p5 -> pv.u5
  - p6 -> pv.u6
  - q1 -> qv.u1
  - q2 -> qv.u2
  - q3 -> qv.u3
  - q4 -> qv.u4
  - q5 -> qv.u5
  - q6 -> qv.u6
  - pv.y -> from_tu.p
  - qv.y -> from_rpy.p
  - from_tu.y -> compose.a, a, to_tu.a
  - from_rpy.y -> compose.b, b
  - compose.y -> invert.a, ab, to_rpy.a
  - invert.y -> inv
  - to_tu.y -> tu
  - to_rpy.y -> rpy
"""


def pose_inputs(rng, case):
    """Random pose vectors, with the special cases the branches turn on."""
    p = random_theta_u_vector(rng)
    q = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-4, 4, 3)])
    axis = random_axis(rng)
    if case % 5 == 1:
        p[3:] = axis * (math.pi - 10.0 ** rng.uniform(-12, -1))  # the near-pi branch
    elif case % 5 == 2:
        p[3:] = axis * 10.0 ** rng.uniform(-12, -6)  # the small-angle forms and near them
    elif case % 5 == 3:
        p[3:] = axis * math.pi if case % 2 else 0.0
        q[4] = math.pi / 2  # gimbal lock
    return p, q


def test_pose_blocks_c_is_bit_identical(tmp_path):
    c = CModel(tmp_path, POSE_DUT, [f"p{i}" for i in range(1, 7)] + [f"q{i}" for i in
                                                                       range(1, 7)])
    from_tu, from_rpy = make_block("PoseFromVector"), make_block("PoseFromVector",
                                                                 rotation="rpy")
    compose, invert = make_block("PoseCompose"), make_block("PoseInvert")
    to_tu, to_rpy = make_block("PoseToVector"), make_block("PoseToVector", rotation="rpy")
    rng = np.random.default_rng(RNG_SEED + 7)
    for case in range(400):
        p, q = pose_inputs(rng, case)
        a, b = from_tu.output(p), from_rpy.output(q)
        ab = compose.output(a, b)
        expected = {"a": a, "b": b, "ab": ab, "inv": invert.output(ab),
                    "tu": to_tu.output(a), "rpy": to_rpy.output(ab)}
        got = c.run({**{f"p{i + 1}": p[i] for i in range(6)},
                     **{f"q{i + 1}": q[i] for i in range(6)}},
                    {name: np.size(value) for name, value in expected.items()})
        for name, value in expected.items():
            assert_bits(value, got[name], f"case {case} {name}")


def test_export_refuses_a_pose_port_of_the_wrong_width(tmp_path):
    dut = """
    servolink: 1
    inputs: [u]
    outputs: [y]
    blocks:
      invert: {type: PoseInvert}
    links:
      - u -> invert.a
      - invert.y -> y
    """
    with pytest.raises(GraphError, match=r"cannot export PoseInvert.*a 4 x 4 pose"):
        CModel(tmp_path, dut, ["u"])
