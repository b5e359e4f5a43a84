"""Concatenate and Columns: lists of detections as matrices and back. Expected values are
written out by hand (numpy's concatenate is what the block uses, so the cases check the
shapes, the empty lists and the errors, not numpy)."""
import numpy as np
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block


def block(kind, **params):
    b = make_block(kind, **params)
    b.start()
    return b


def test_columns_side_by_side_make_one_row_per_object():
    poses = block("Concatenate", count=4)
    y = poses.output([1.0, 2.0], [3.0, 4.0], np.array([5.0, 6.0]), [7.0, 8.0])
    assert y.tolist() == [[1.0, 3.0, 5.0, 7.0], [2.0, 4.0, 6.0, 8.0]]
    assert block("Concatenate", count=2).output(1.5, 2.5).tolist() == [[1.5, 2.5]]


def test_a_matrix_input_adds_its_columns_and_rows_stack():
    joined = block("Concatenate", count=2).output([[1, 2], [3, 4]], [9, 8])
    assert joined.tolist() == [[1, 2, 9], [3, 4, 8]]
    stacked = block("Concatenate", count=2, along="rows").output([1, 2], [[3, 4], [5, 6]])
    assert stacked.tolist() == [[1, 2], [3, 4], [5, 6]]


def test_no_objects_give_an_empty_list_of_the_right_width():
    empty = np.zeros(0)
    y = block("Concatenate", count=4).output(empty, empty, empty, empty)
    assert y.shape == (0, 4)


def test_lengths_that_differ_name_the_block():
    with pytest.raises(GraphError, match="the inputs have \\[2, 3\\] rows"):
        block("Concatenate", count=2).output([1, 2], [1, 2, 3])


def test_columns_split_a_list_and_an_empty_list():
    uv = block("Columns", count=2)
    u, v = uv.output(np.array([[10.0, 20.0], [11.0, 21.0], [12.0, 22.0]]))
    assert u.tolist() == [10.0, 11.0, 12.0] and v.tolist() == [20.0, 21.0, 22.0]
    u, v = uv.output(np.zeros((0, 2)))
    assert u.shape == (0,) and v.shape == (0,)
    assert block("Columns", count=1).output([[4.0], [5.0]]).tolist() == [4.0, 5.0]


def test_columns_undo_concatenate():
    parts = ([1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    back = block("Columns", count=3).output(block("Concatenate", count=3).output(*parts))
    assert [p.tolist() for p in back] == [list(p) for p in parts]


def test_a_list_of_the_wrong_width_says_what_count_fits():
    with pytest.raises(GraphError, match="count: 3 for this input"):
        block("Columns", count=2).output(np.zeros((4, 3)))
