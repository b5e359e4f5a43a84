"""Block-level tests of PiecewiseMap and LateralStereo against the SCARA paper's numbers
(seed paper 004: Eq. 1, 2, 7, 9 and Table 1).

Expected values are worked out by hand in the comments, from the paper's formulas with
its coefficients, to the digits written (the tests allow 1e-6 mm); where a value is exact
(a constant polynomial, a clamp, a chosen box) it is compared with ==."""
import math

import numpy as np
import pytest
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate


def one(block, *inputs):
    return simulate(block, [inputs])[0]


# -- PiecewiseMap: the paper's Eq. 1 and 2 (the default segment) ---------------------------

@pytest.mark.parametrize("column, x, y", [
    # X = -2.8282904 * 100 + 676.89183 = -282.82904 + 676.89183 = 394.06279
    # X^2 = 155285.482464; 5.203e-4 X^2 = 80.795036; 0.5636046 X = 222.095601
    # Y = 80.795036 - 222.095601 + 604.126309 = 462.825744
    (100.0, 394.06279, 462.825744),
    # column 0: X = 676.89183; X^2 = 458182.549521; 5.203e-4 X^2 = 238.392381;
    # 0.5636046 X = 381.499349; Y = 238.392381 - 381.499349 + 604.126309 = 461.019341
    (0.0, 676.89183, 461.019341),
    # column 351 (the last): X = -992.7299304 + 676.89183 = -315.8381004;
    # X^2 = 99753.705664; 5.203e-4 X^2 = 51.901853; 0.5636046 X = -178.007806
    # Y = 51.901853 + 178.007806 + 604.126309 = 834.035968
    (351.0, -315.8381004, 834.035968),
])
def test_default_segment_is_the_papers_eq_1_and_2(column, x, y):
    got_x, got_y, segment = one(make_block("PiecewiseMap"), column, 144.0)
    assert segment == 0
    assert got_x == pytest.approx(x, abs=1e-6)
    assert got_y == pytest.approx(y, abs=1e-5)


def test_y_is_horner_of_the_x_just_computed():
    """Horner's rule in the block's order, with the double X it returned."""
    x, y, _ = one(make_block("PiecewiseMap"), 100.0, 0.0)
    assert x == -2.8282904 * 100.0 + 676.89183
    assert y == (5.203e-4 * x + -0.5636046) * x + 604.126309


TWO = {"boxes": [[0, 175, 0, 287], [176, 351, 0, 287]],
       "x_coefficients": [[1.0, 0.0], [2.0]],  # X = u, then X = 2 (constant)
       "y_coefficients": [[3.0], [1.0, 0.5, 0.0]],  # Y = 3, then Y = t^2 + t/2
       "y_variable": ["x", "v"]}


@pytest.mark.parametrize("u, v, expected", [
    (0.0, 0.0, (0.0, 3.0, 0)),  # the first box's corner, bounds included
    (175.0, 287.0, (175.0, 3.0, 0)),  # its opposite corner
    (176.0, 10.0, (2.0, 105.0, 1)),  # the second box, Y in v: (1 * 10 + 0.5) * 10 + 0
    (351.0, 287.0, (2.0, 82512.5, 1)),  # (287 + 0.5) * 287 = 82369 + 143.5, exact
])
def test_segment_chosen_by_box_and_y_in_its_own_variable(u, v, expected):
    block = make_block("PiecewiseMap", **TWO)
    assert one(block, u, v) == expected


@pytest.mark.parametrize("u, v", [(175.5, 10.0), (352.0, 10.0), (-1.0, 10.0),
                                  (10.0, 288.0), (10.0, -0.5), (math.nan, 10.0),
                                  (10.0, math.nan)])
def test_outside_every_segment_is_minus_one_and_nan(u, v):
    x, y, segment = one(make_block("PiecewiseMap", **TWO), u, v)
    assert segment == -1 and math.isnan(x) and math.isnan(y)


def test_first_segment_in_order_wins_where_boxes_overlap():
    block = make_block("PiecewiseMap", boxes=[[0, 10, 0, 10], [5, 20, 5, 20]],
                       x_coefficients=[[1.0], [2.0]], y_coefficients=[[1.0], [2.0]])
    assert one(block, 7.0, 7.0) == (1.0, 1.0, 0)
    assert one(block, 15.0, 7.0) == (2.0, 2.0, 1)


def test_vectors_of_centroids_elementwise_with_a_scalar_broadcast():
    block = make_block("PiecewiseMap", **TWO)
    x, y, segment = one(block, np.array([10.0, 200.0, 400.0]), 20.0)
    assert segment.tolist() == [0, 1, -1]
    assert x[:2].tolist() == [10.0, 2.0] and math.isnan(x[2])
    assert y[:2].tolist() == [3.0, 410.0] and math.isnan(y[2])  # (20 + 0.5) * 20 = 410
    x, y, segment = one(block, np.array([10.0, 200.0]), np.array([300.0, 0.0]))
    assert segment.tolist() == [-1, 1] and y[1] == 0.0
    x, y, segment = one(block, np.zeros(0), np.zeros(0))  # no objects seen
    assert x.shape == y.shape == segment.shape == (0,)


def test_mismatched_vectors_are_refused():
    with pytest.raises(GraphError) as info:
        one(make_block("PiecewiseMap"), np.zeros(3), np.zeros(2))
    assert "u has shape (3,) and v (2,)" in str(info.value)


@pytest.mark.parametrize("params, param, words", [
    ({"boxes": [[0, 175, 0, 287], [176, 351, 0, 287]]}, "x_coefficients",
     "x_coefficients has 1 segment(s) for 2 box(es)"),
    ({"y_coefficients": [[1.0], [2.0]]}, "y_coefficients",
     "y_coefficients has 2 segment(s) for 1 box(es)"),
    ({"x_coefficients": [[]]}, "x_coefficients", "segment 0 has no coefficients"),
    ({"boxes": [[200, 100, 0, 287]]}, "boxes", "segment 0: u_min = 200 is above u_max = 100"),
    ({"boxes": [[0, 351, 10, 5]]}, "boxes", "segment 0: v_min = 10 is above v_max = 5"),
    ({"boxes": [[0, 351, 0]]}, "boxes", "a box has 3 values"),
    ({"y_variable": ["x", "v"]}, "y_variable", "y_variable has 2 choice(s) for 1 box(es)"),
    ({"y_variable": "u"}, "y_variable", "'u' is not a choice"),
])
def test_bad_layouts_name_the_parameter_and_what_is_accepted(params, param, words):
    with pytest.raises(GraphError) as info:
        make_block("PiecewiseMap", **params)
    assert info.value.param == param and words in str(info.value)
    assert "test_piecewisemap" in str(info.value) and info.value.hint


def test_coefficients_tunable_their_counts_structural():
    block = make_block("PiecewiseMap", **TWO)
    block.start()
    with pytest.raises(GraphError) as info:
        block.changed({"x_coefficients": [[1.0, 0.0, 0.0], [2.0]]})
    assert info.value.param == "x_coefficients" and "structural" in info.value.hint
    values = block.changed({"x_coefficients": [[2.0, 1.0], [5.0]]})
    block.x_coefficients = values["x_coefficients"]
    block.params_changed({"x_coefficients"})
    assert block.output(10.0, 0.0) == (21.0, 3.0, 0)  # X = 2 * 10 + 1


# -- LateralStereo: the paper's Eq. 9 and Table 1 -------------------------------------------

@pytest.mark.parametrize("d, z", [
    # Z = -1946.6 + 3640.9 (1 - 103 / 196) = -1946.6 + 3640.9 * 93 / 196
    #   = -1946.6 + 338603.7 / 196 = -1946.6 + 1727.5699 = -219.0301 (object A: -219)
    (93.0, -219.0301020),
    # Z = -1946.6 + 3640.9 * 102 / 205 = -1946.6 + 371371.8 / 205 = -1946.6 + 1811.5698
    #   = -135.0302 (object B: -135)
    (102.0, -135.0302439),
])
def test_eq_9_gives_table_1_to_the_papers_rounding(d, z):
    got, disparity, limited = one(make_block("LateralStereo"), 100.0, 100.0 + d)
    assert got == pytest.approx(z, abs=1e-6) and round(got) == round(z)
    assert disparity == d and limited is False


def test_clamped_to_z_min_and_z_max():
    block = make_block("LateralStereo")
    # d = 50: Z = -1946.6 + 3640.9 * 50 / 153 = -1946.6 + 1189.84 = -756.8 < -220
    assert one(block, 0.0, 50.0) == (-220.0, 50.0, True)
    # d = 200: Z = -1946.6 + 3640.9 * 200 / 303 = -1946.6 + 2403.23 = 456.6 > 0
    assert one(block, 0.0, 200.0) == (0.0, 200.0, True)
    # d = -102: dx + d = 1, Z = -1946.6 + 3640.9 * (1 - 103) far below: clamped, a height
    assert one(block, 0.0, -102.0) == (-220.0, -102.0, True)


@pytest.mark.parametrize("d", [-103.0, -150.0, math.nan])
def test_no_height_where_dx_plus_d_is_not_positive(d):
    z, disparity, limited = one(make_block("LateralStereo"), 0.0, d)
    assert math.isnan(z) and limited is True
    assert disparity == d or math.isnan(d)


def test_left_minus_right_for_a_rig_with_the_right_camera_at_plus_u():
    block = make_block("LateralStereo", disparity="left_minus_right")
    z, d, limited = one(block, 193.0, 100.0)  # x_left - x_right = 93
    assert d == 93.0 and z == pytest.approx(-219.0301020, abs=1e-6) and not limited
    z, d, limited = one(block, 100.0, 193.0)  # the other way: d = -93, Z far below
    assert (z, d, limited) == (-220.0, -93.0, True)


def test_same_operations_as_eq_7():
    block = make_block("LateralStereo", dx_px=80.0, t0=-1000.0, f=2000.0, z_min=-1000.0)
    z, _, _ = one(block, 10.0, 30.5)  # -1000 + 2000 * 20.5 / 100.5 = -592.04
    assert z == -1000.0 + 2000.0 * (1.0 - 80.0 / (80.0 + 20.5))


def test_vectors_elementwise():
    block = make_block("LateralStereo")
    z, d, limited = one(block, np.array([0.0, 0.0, 0.0]), np.array([93.0, 50.0, -200.0]))
    assert d.tolist() == [93.0, 50.0, -200.0] and limited.tolist() == [False, True, True]
    assert z[0] == pytest.approx(-219.0301020, abs=1e-6) and z[1] == -220.0
    assert math.isnan(z[2])


def test_limits_must_be_ordered_and_dx_positive():
    with pytest.raises(GraphError) as info:
        make_block("LateralStereo", z_min=10.0, z_max=0.0)
    assert info.value.param == "z_min" and "z_min <= z_max" in info.value.hint
    with pytest.raises(GraphError) as info:
        make_block("LateralStereo", dx_px=0.0)
    assert info.value.param == "dx_px" and "(0, inf] (px)" in info.value.hint
