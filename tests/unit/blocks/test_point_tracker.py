"""PointTracker: n dots followed from frame to frame with their identity.

Expected values: every trajectory is written here by construction (positions per tick),
so the right identity of each blob is known; the matchings worked by hand are in the
comments; the review's target is projected here with cv2.Rodrigues (the theta-u vector
is OpenCV's rotation vector) and K = (840 px, (320, 240)), ViSP's object points in their
order (-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)."""
import math

import cv2
import numpy as np
import pytest

from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate

VISP_POINTS = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0],
                        [-0.1, 0.1, 0.0]])


def review_view(t, theta_u_deg):
    """Pixels of the review's four points seen from cMo = (t, theta-u)."""
    R = cv2.Rodrigues(np.radians(theta_u_deg))[0]
    X = VISP_POINTS @ R.T + np.asarray(t, float)
    return 840.0 * X[:, :2] / X[:, 2:] + [320.0, 240.0]


def frames(*rows):
    return [(np.array(r, float).reshape(-1, 2),) for r in rows]


def run(block, rows):
    out = simulate(block, rows)
    return ([o[0] for o in out], [o[1] for o in out], [o[2] for o in out],
            [o[3] for o in out])


def test_crossing_paths_keep_their_identity_with_prediction():
    # A moves right 10 px per tick from (100, 100), B left from (195, 100): between ticks
    # 4 and 5 they pass each other (A 140 -> 150, B 155 -> 145)
    a = [(100.0 + 10 * k, 100.0) for k in range(10)]
    b = [(195.0 - 10 * k, 100.0) for k in range(10)]
    rows = frames(*[[b[k], a[k]] for k in range(10)])  # blob order: B first, every frame
    # (12 px gates: the first move is predicted from no velocity yet, 10 px off)
    tracked = make_block("PointTracker", n_points=2, gate_px=12.0,
                         prediction="constant_velocity", initial=[[100, 100], [195, 100]])
    points, lost, count, _ = run(tracked, rows)
    for k in range(10):
        np.testing.assert_array_equal(points[k], [a[k], b[k]])
        assert not lost[k].any() and count[k] == 2
    # without prediction the nearest last positions swap them at the crossing: from
    # A 140 and B 155 the blobs 150 and 145 are 10 + 10 = 20 px away in the right
    # pairing and 5 + 5 = 10 swapped
    nearest = make_block("PointTracker", n_points=2, gate_px=12.0,
                         initial=[[100, 100], [195, 100]])
    points, _, _, _ = run(nearest, rows)
    np.testing.assert_array_equal(points[4], [a[4], b[4]])
    np.testing.assert_array_equal(points[5], [b[5], a[5]])


def test_a_dot_hidden_for_three_frames_is_held_then_found_again():
    square = np.array([[300.0, 200.0], [340.0, 200.0], [340.0, 240.0], [300.0, 240.0]])
    step = np.array([0.5, 0.25])  # px per tick, every dot: 4 ticks move 2.2 px < gate
    rows = []
    for k in range(9):
        pos = square + k * step
        rows.append((np.delete(pos, 2, axis=0) if 3 <= k <= 5 else pos[[3, 0, 2, 1]],))
    for prediction in ("none", "constant_velocity"):
        block = make_block("PointTracker", n_points=4, gate_px=4.0, prediction=prediction)
        points, lost, count, acquired = run(block, rows)
        for k in range(9):
            truth = square + k * step
            hidden = 3 <= k <= 5
            assert lost[k].tolist() == [False, False, hidden, False], (prediction, k)
            assert count[k] == (3 if hidden else 4)
            assert acquired[k]
            np.testing.assert_array_equal(points[k][[0, 1, 3]], truth[[0, 1, 3]])
            # held: the last position found, tick 2's, while hidden
            np.testing.assert_array_equal(points[k][2], truth[2] if not hidden else
                                          square[2] + 2 * step)


def test_coasting_finds_a_dot_that_moved_beyond_the_gate_while_hidden():
    # one dot at 5 px per tick along u, hidden at ticks 3..5; at tick 6 it is 20 px from
    # where it was last seen (tick 2): beyond a 6 px gate from the held position, exactly
    # on the constant-velocity prediction 10 + 5 * 2 + 5 * 4 (tick 1's 5 px move, with
    # no velocity yet, is inside the gate)
    rows = frames(*[[(10.0 + 5 * k, 50.0)] if not 3 <= k <= 5 else [] for k in range(8)])
    coast = make_block("PointTracker", n_points=1, gate_px=6.0,
                       prediction="constant_velocity")
    points, lost, count, _ = run(coast, rows)
    assert [bool(x[0]) for x in lost] == [False, False, False, True, True, True, False, False]
    np.testing.assert_array_equal(points[6], [[40.0, 50.0]])
    np.testing.assert_array_equal(points[7], [[45.0, 50.0]])  # velocity 20 / 4 ticks
    held = make_block("PointTracker", n_points=1, gate_px=6.0)
    points, lost, count, _ = run(held, rows)
    assert [bool(x[0]) for x in lost[3:]] == [True] * 5 and count[7] == 0
    np.testing.assert_array_equal(points[7], [[20.0, 50.0]])


def test_a_spurious_blob_is_ignored():
    initial = [[100.0, 100.0], [200.0, 100.0]]
    rows = frames([[100, 100], [200, 100]],
                  [[150, 150], [203, 100], [101, 101], [196, 103]],  # two spurious blobs
                  [[203, 100], [500, 20]])
    block = make_block("PointTracker", n_points=2, gate_px=6.0, initial=initial)
    points, lost, count, _ = run(block, rows)
    # tick 1: dot 1 has two blobs in its gate, (203, 100) at 3 px and (196, 103) at 5:
    # the nearer one; (150, 150) is in no gate
    np.testing.assert_array_equal(points[1], [[101, 101], [203, 100]])
    assert count[1] == 2
    np.testing.assert_array_equal(points[2], [[101, 101], [203, 100]])
    assert lost[2].tolist() == [True, False] and count[2] == 1


def test_the_matching_with_most_pairs_wins_over_the_nearest_pair():
    # predictions A (0, 0) and B (6, 0), blobs (4, 0) and (11, 0), gate 8: the nearest
    # pair is B-(4, 0) at 2, after which A has nothing within 8 (11 px); the matching
    # A-(4, 0), B-(11, 0) has two pairs (4 + 5 = 9 px) and is the one chosen
    block = make_block("PointTracker", n_points=2, gate_px=8.0, initial=[[0, 0], [6, 0]])
    points, lost, count, _ = run(block, frames([[11, 0], [4, 0]]))
    np.testing.assert_array_equal(points[0], [[4, 0], [11, 0]])
    assert count[0] == 2


def test_a_jump_beyond_the_gate_is_lost_and_one_on_it_is_not():
    # hypot(6, 8) = 10 exactly: a move of the gate counts, hypot(6.1, 8) = 10.06 does not
    rows = frames([[50, 50]], [[56, 58]], [[62.1, 66]], [[56, 58]])
    block = make_block("PointTracker", n_points=1, gate_px=10.0)
    points, lost, count, acquired = run(block, rows)
    assert [bool(x[0]) for x in lost] == [False, False, True, False]
    assert count == [1, 1, 0, 1] and all(acquired)
    np.testing.assert_array_equal(points[2], [[56, 58]])  # held at the last find


def test_initial_guesses_give_the_identity():
    guesses = [[400, 300], [100, 100], [300, 100]]
    block = make_block("PointTracker", n_points=3, gate_px=15.0, initial=guesses)
    rows = frames([[298, 103], [405, 295]],  # dot 1 not there yet
                  [[104, 98], [405, 295], [298, 103]])
    points, lost, count, acquired = run(block, rows)
    np.testing.assert_array_equal(points[0][[0, 2]], [[405, 295], [298, 103]])
    assert np.isnan(points[0][1]).all()  # never found: no position to hold
    assert lost[0].tolist() == [False, True, False] and count[0] == 2 and not acquired[0]
    np.testing.assert_array_equal(points[1], [[405, 295], [104, 98], [298, 103]])
    assert acquired[1] and count[1] == 3


def test_without_guesses_the_first_frame_of_n_blobs_orders_them_clockwise():
    shuffle = [2, 0, 3, 1]
    # the review's desired view (upright) and its start (turned ~53 deg on screen):
    # ViSP's order both times
    for t, tu in (((0.0, 0.0, 0.75), (0.0, 0.0, 0.0)),
                  ((0.15, -0.1, 1.0), (10.0, -10.0, 50.0))):
        truth = review_view(t, tu)
        extra = np.vstack([truth, [[20.0, 20.0]]])
        rows = [(truth[:3],), (extra,), (truth[shuffle],), (truth[shuffle],)]
        block = make_block("PointTracker", n_points=4, gate_px=5.0)
        points, lost, count, acquired = run(block, rows)
        for k in (0, 1):  # 3 and 5 blobs: no identity yet
            assert np.isnan(points[k]).all() and lost[k].all()
            assert count[k] == 0 and not acquired[k]
        for k in (2, 3):
            np.testing.assert_array_equal(points[k], truth)
            assert count[k] == 4 and acquired[k] and not lost[k].any()
    # the order is counted from order_start_deg: from -60 deg (15 deg before the
    # up-right diagonal) the upright target starts at ViSP's point 1, the top-right one
    truth = review_view((0.0, 0.0, 0.75), (0.0, 0.0, 0.0))
    block = make_block("PointTracker", n_points=4, order_start_deg=-60.0)
    points, _, _, _ = run(block, [(truth[shuffle],)])
    np.testing.assert_array_equal(points[0], truth[[1, 2, 3, 0]])


def test_errors_name_the_block_and_the_parameter():
    with pytest.raises(GraphError) as exc:
        make_block("PointTracker", n_points=3, initial=[[1, 2], [3, 4]])
    assert exc.value.param == "initial" and "3 rows [u, v]" in str(exc.value)
    assert "test_pointtracker" in str(exc.value)
    for params, param, accepted in (
            (dict(n_points=9), "n_points", "[1, 8]"), (dict(gate_px=0.0), "gate_px", "(0, "),
            (dict(prediction="kalman"), "prediction", "constant_velocity, none")):
        with pytest.raises(GraphError) as exc:
            make_block("PointTracker", **params)
        assert f"parameter '{param}'" in str(exc.value), str(exc.value)
        assert accepted in str(exc.value), str(exc.value)
    block = make_block("PointTracker", n_points=2)
    with pytest.raises(GraphError) as exc:
        simulate(block, [(np.zeros((2, 3)),)])
    assert "M x 2" in str(exc.value) and "(2, 3)" in str(exc.value)


def test_ports_follow_n_points():
    block = make_block("PointTracker", n_points=3)
    points, lost, count, acquired = block.output_ports()
    assert points.initial.shape == (3, 2) and np.isnan(points.initial).all()
    assert lost.initial.tolist() == [True] * 3
    assert count.dtype == "int" and acquired.dtype == "bool"
    # an empty frame and rows without a position are no blobs
    out = simulate(block, frames([]) + [(np.array([[1.0, 2.0], [math.nan, 3.0]]),)])
    assert [o[2] for o in out] == [0, 0]


def test_rendered_dots_through_blob_analysis_tracker_and_normalize():
    # the review's target drawn as discs (radius 6 px, 1/16 px centres) at the start pose
    # and two poses on the way, one with dot 3 hidden; BlobAnalysis lists them column by
    # column, the tracker gives ViSP's order, Normalize x = X / Z within what the discs'
    # raster moves their centroids (cv2.circle's: up to 0.12 px here; 0.25 px of 840)
    # (the dots move 1-5 px per tick, the hidden one 9.3 px in two ticks: inside the gate)
    poses = [((0.15, -0.1, 1.0), (10.0, -10.0, 50.0)),
             ((0.147, -0.097, 0.995), (9.8, -9.8, 49.2)),
             ((0.144, -0.094, 0.99), (9.6, -9.6, 48.4))]
    blobs = make_block("BlobAnalysis", connected=["mask"], min_area=10)
    tracker = make_block("PointTracker", n_points=4, gate_px=15.0,
                         prediction="constant_velocity")
    normalize = make_block("Normalize", px=840.0, u0=320.0, v0=240.0, resolution=[640, 480])
    blobs.start(), tracker.start(), normalize.start()
    for k, (t, tu) in enumerate(poses):
        truth = review_view(t, tu)
        mask = np.zeros((480, 640), np.uint8)
        for i, (u, v) in enumerate(truth):
            if not (k == 1 and i == 3):
                cv2.circle(mask, (int(round(u * 16)), int(round(v * 16))), 96, 255, -1,
                           cv2.LINE_8, 4)
        centroids = blobs.output(mask, None, None)[1]
        points, lost, count, acquired = tracker.output(centroids)
        tracker.update(centroids)
        xy = normalize.output(points)
        R = cv2.Rodrigues(np.radians(tu))[0]
        X = VISP_POINTS @ R.T + np.asarray(t, float)
        want = X[:, :2] / X[:, 2:]
        seen = [i for i in range(4) if not (k == 1 and i == 3)]
        assert lost.tolist() == [i not in seen for i in range(4)] and count == len(seen)
        np.testing.assert_allclose(points[seen], truth[seen], atol=0.25)
        np.testing.assert_allclose(xy[seen], want[seen], atol=0.25 / 840)
        assert acquired
