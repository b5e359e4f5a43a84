"""DisparityLocalization for a few blobs: the pairs are compared on Python floats
(_compatible_lists) rather than numpy arrays (_compatible_arrays), and the parallel rig's
triangulation is done pair by pair. The outputs must be the numpy path's bit for bit;
here the numpy path is forced (the module's _SMALL below every input) and compared on
random inputs built for ties, crossings, d <= 0 pairs, NaN / inf / zero / negative areas
and missing areas, and on the calibrated and rectified_input paths; the hand-worked
cases check both paths against values worked out by hand."""
import contextlib
import math
import warnings

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import servolink.blocks.stereo.disparity_localization as dl
from servolink.runtime.api.camera_model import CameraModel, StereoModel
from servolink.runtime.api.testing import make_block

PORTS = ["left_centroids", "right_centroids", "left_areas", "right_areas"]
NAMES = ["xyz", "disparity", "count", "valid", "right_index"]


@contextlib.contextmanager
def numpy_path():
    """Every input on numpy arrays: _compatible_arrays and the array triangulation."""
    saved = dl._SMALL
    dl._SMALL = -1
    try:
        yield
    finally:
        dl._SMALL = saved


def run(block, left, right, la, ra, force_numpy=False):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # np.log of a negative area ratio
        with numpy_path() if force_numpy else contextlib.nullcontext():
            return block.output(left, right, la, ra)


def assert_identical(a, b):
    assert len(a) == len(b) == 5
    for name, x, y in zip(NAMES, a, b):
        if isinstance(x, np.ndarray):
            assert isinstance(y, np.ndarray), name
            assert (x.dtype, x.shape) == (y.dtype, y.shape), name
            assert x.tobytes() == y.tobytes(), (name, x, y)  # bit for bit, NaN included
        else:
            assert type(x) is type(y) and x == y, name


def bits(values):
    return np.array(list(values), dtype=float).tobytes()


def assert_same_kernels(block, left, right, la, ra):
    """_compatible_lists and _compatible_arrays: the same pairs, costs and disparities."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        lists = block._compatible_lists(left.tolist(), right.tolist(), la, ra)
        arrays = block._compatible_arrays(left, right, la, ra)
    assert lists[0] == arrays[0] and lists[1] == arrays[1]
    for a, b in zip(lists[2:], arrays[2:]):
        assert list(a) == list(b) == lists[0]
        assert bits(a.values()) == bits(b.values())


# -- random inputs ----------------------------------------------------------------------
SPECIAL = [math.nan, math.inf, -math.inf]
# coarse grids make ties (equal rows, equal areas, equal disparities, crossings), the
# floats near ties; a few non-finite values
u_value = st.one_of(st.integers(0, 24).map(lambda k: 100.0 + 2.5 * k),
                    st.floats(95.0, 165.0))
v_value = st.one_of(st.integers(0, 8).map(lambda k: 50.0 + 0.5 * k), st.floats(49.0, 55.0))
area_value = st.one_of(st.sampled_from([10.0, 12.0, 15.0, 20.0, 30.0, 40.0]),
                       st.floats(5.0, 50.0),
                       st.sampled_from([0.0, -0.0, -12.0, math.inf, -math.inf, math.nan]))


def maybe_special(value):
    return st.one_of(value, value, value, value, value, value, value, value,
                     st.sampled_from(SPECIAL))


@st.composite
def scenes(draw, max_blobs=9, u=u_value, v=v_value):
    m, n = draw(st.integers(0, max_blobs)), draw(st.integers(0, max_blobs))
    left = np.array([[draw(maybe_special(u)), draw(maybe_special(v))] for _ in range(m)],
                    float).reshape(-1, 2)
    right = np.array([[draw(maybe_special(u)) - draw(st.sampled_from([0.0, 10.0, 20.0])),
                       draw(maybe_special(v))] for _ in range(n)], float).reshape(-1, 2)
    areas = draw(st.sampled_from(["both", "both", "left", "right", "none"]))
    la = np.array([draw(area_value) for _ in range(m)]) if areas in ("both", "left") else None
    ra = np.array([draw(area_value) for _ in range(n)]) if areas in ("both", "right") else None
    return left, right, la, ra


params = st.fixed_dictionaries({
    "epipolar_tol_px": st.sampled_from([0.0, 0.5, 1.0, 2.0, 3.0]),
    "area_ratio_max": st.sampled_from([1.25, 2.0, 4.0]),
    "max_disparity_px": st.sampled_from([None, 8.0, 25.0]),
    "object_radius_m": st.sampled_from([0.0, 0.02]),
    "focal_px": st.sampled_from([None, 400.0]),
})


def block_with(**kw):
    block = make_block("DisparityLocalization", connected=PORTS, **kw)
    block.start()
    return block


@settings(max_examples=400, deadline=None)
@given(scene=scenes(), kw=params)
def test_few_blobs_give_the_numpy_paths_outputs_bit_for_bit(scene, kw):
    block = block_with(**kw)
    left, right, la, ra = scene
    assert len(left) * len(right) <= dl._SMALL  # the lists path is the one under test
    assert_identical(run(block, *scene), run(block, *scene, force_numpy=True))
    if len(left) and len(right):
        assert_same_kernels(block, left, right, la, ra)


def test_the_thesis_scenes_blob_counts_take_the_lists_path(monkeypatch):
    calls = []
    monkeypatch.setattr(dl.DisparityLocalization, "_compatible_arrays",
                        lambda *a: calls.append(a))
    block = block_with()
    left = np.array([[110.0 + 20 * k, 50.0] for k in range(5)])
    out = block.output(left, left - [10.0, 0.0], np.full(5, 20.0), np.full(5, 20.0))
    assert calls == [] and out[2] == 5 and out[4].tolist() == [0, 1, 2, 3, 4]


# -- calibrated cameras -----------------------------------------------------------------
@pytest.fixture(scope="module")
def stereo_file(tmp_path_factory):
    left = CameraModel(640, 480, 600.0, 598.0, 321.0, 238.0, dist=(-0.2, 0.05, 0, 0, 0),
                       name="left")
    right = CameraModel(640, 480, 618.0, 617.0, 318.0, 241.0, dist=(-0.18, 0.04, 0, 0, 0),
                        name="right")
    R = cv2.Rodrigues(np.array([0.002, math.radians(1.0), 0.003]))[0]
    path = tmp_path_factory.mktemp("small_inputs") / "stereo.yaml"
    StereoModel(left, right, R, np.array([-0.06, 0.0004, 0.0002])).write(path)
    return str(path)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(scene=scenes(max_blobs=6, u=st.floats(150.0, 500.0), v=st.floats(200.0, 215.0)),
       kw=params, rectified=st.booleans())
def test_calibrated_paths_give_the_numpy_paths_outputs_bit_for_bit(stereo_file, scene, kw,
                                                                    rectified):
    kw = dict(kw, calibration=stereo_file, rectified_input=rectified, epipolar_tol_px=6.0)
    kw.pop("focal_px")
    block = block_with(**kw)
    assert_identical(run(block, *scene), run(block, *scene, force_numpy=True))


# -- hand-worked cases, on both paths ---------------------------------------------------
both_paths = pytest.mark.parametrize("force_numpy", [False, True], ids=["lists", "numpy"])


def locate(left, right, la=None, ra=None, force_numpy=False, **kw):
    out = run(block_with(focal_px=400.0, cx=160.0, cy=120.0, baseline_m=0.05, **kw),
              np.array(left, float).reshape(-1, 2), np.array(right, float).reshape(-1, 2),
              None if la is None else np.array(la, float),
              None if ra is None else np.array(ra, float), force_numpy)
    return dict(zip(NAMES, out))


@both_paths
def test_equal_costs_go_to_the_lower_right_index(force_numpy):
    # Right blobs 0 (u 90, v 51) and 1 (u 80, v 49): |dv| = 1 for both, areas equal, both
    # d > 0: the same cost, so the lower index wins; d = 100 - 90 = 10.
    r = locate([[100, 50]], [[90, 51], [80, 49]], [20], [20, 20], force_numpy)
    assert r["right_index"].tolist() == [0] and r["disparity"].tolist() == [10.0]
    # f b / d = 400 * 0.05 / 10 = 2 m
    assert r["xyz"][0, 0] == 2.0


@both_paths
def test_an_exact_tie_between_two_matchings_is_uncrossed(force_numpy):
    # Left A (u 100), B (u 101); right b (u 91), a (u 90); all on row 50, equal areas: every
    # pair costs 0 and has d > 0, so {A-b, B-a} and {A-a, B-b} tie at two pairs, cost 0.
    # The search keeps the first found, A-b (right 0), B-a (right 1); those cross (A left
    # of B, b right of a) and the ordering constraint swaps them: A-a, B-b, d = 10, 10.
    r = locate([[100, 50], [101, 50]], [[91, 50], [90, 50]], [20, 20], [20, 20], force_numpy)
    assert r["right_index"].tolist() == [1, 0] and r["disparity"].tolist() == [10.0, 10.0]
    # Listed the other way round nothing crosses: right 0 for A, right 1 for B.
    r = locate([[100, 50], [101, 50]], [[90, 50], [91, 50]], [20, 20], [20, 20], force_numpy)
    assert r["right_index"].tolist() == [0, 1] and r["count"] == 2


@both_paths
def test_a_left_blob_left_without_a_valid_partner_shows_its_d_le_0_candidate(force_numpy):
    # Left A (u 100, v 50), B (u 130, v 50.5); right a (u 90, v 50), c (u 140, v 50.5).
    # With d > 0 both left blobs have only a: A-a (d 10, cost 0) and B-a (d 40, cost
    # 0.5 / 2 = 0.25); one pair either way, A-a costs less. B is left with c (d -10):
    # an invalid row that reports d = -10 and right index 1 (A-c, d -40, is not offered:
    # A is matched).
    r = locate([[100, 50], [130, 50.5]], [[90, 50], [140, 50.5]], force_numpy=force_numpy)
    assert r["right_index"].tolist() == [0, 1] and r["valid"].tolist() == [True, False]
    assert r["disparity"].tolist() == [10.0, -10.0] and r["count"] == 1
    assert np.isnan(r["xyz"][1]).all() and r["xyz"][0, 0] == 2.0
    # With equal costs (B on row 50 too) the search keeps the first matching it finds,
    # B-a (it tries "A unmatched" first and takes a cheaper one only): A is then left
    # with c at d = -40.
    r = locate([[100, 50], [130, 50]], [[90, 50], [140, 50]], force_numpy=force_numpy)
    assert r["right_index"].tolist() == [1, 0] and r["valid"].tolist() == [False, True]
    assert r["disparity"].tolist() == [-40.0, 40.0]


@both_paths
@pytest.mark.parametrize("area", [0.0, math.inf, math.nan])
def test_a_zero_infinite_or_nan_area_is_never_compatible(force_numpy, area):
    r = locate([[100, 50]], [[90, 50]], [area], [20.0], force_numpy)
    assert r["count"] == 0 and r["right_index"].tolist() == [-1]
    assert np.isnan(r["disparity"]).all() and np.isnan(r["xyz"]).all()
    # without areas the same pair matches
    r = locate([[100, 50]], [[90, 50]], force_numpy=force_numpy)
    assert r["count"] == 1 and r["right_index"].tolist() == [0]


@both_paths
def test_outputs_keep_their_shapes_and_types_when_empty(force_numpy):
    for left, right in (([], []), ([[100, 50]], []), ([], [[90, 50]])):
        r = locate(left, right, force_numpy=force_numpy)
        m = len(left)
        assert r["xyz"].shape == (m, 3) and r["xyz"].dtype == np.float64
        assert r["disparity"].shape == (m,) and r["disparity"].dtype == np.float64
        assert r["valid"].dtype == np.bool_ and r["right_index"].dtype == np.dtype(int)
        assert type(r["count"]) is int and r["count"] == 0
