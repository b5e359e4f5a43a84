"""Block-level tests of the sinks family: Print."""
import numpy as np
import pytest
from servolink.runtime.api import registry
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate


def test_print_with_label_and_format(capsys):
    block = make_block("Print", Ts=0.1, label="err", format=".2f")
    assert simulate(block, [(1.23456,), (2,), (-0.005,)]) == [None, None, None]
    assert capsys.readouterr().out == ("t=0.0 err = 1.23\n"
                                       "t=0.1 err = 2.00\n"
                                       "t=0.2 err = -0.01\n")


def test_print_label_defaults_to_the_block_path(capsys):
    block = make_block("Print", Ts=0.5)
    simulate(block, [(3,), ("on",)])
    assert capsys.readouterr().out == "t=0.0 test_print = 3\nt=0.5 test_print = on\n"


def test_print_formats_float_array_elements(capsys):
    block = make_block("Print", Ts=1.0, label="v", format=".1f")
    simulate(block, [(np.array([1.25, -2.0]),)])
    assert capsys.readouterr().out == "t=0.0 v = [1.2 -2.0]\n"


def test_print_rejects_a_bad_format():
    with pytest.raises(GraphError) as info:
        make_block("Print", format=".4q")
    assert "format" in str(info.value) and "format spec" in str(info.value)


def test_datasheet():
    cls = registry.get("Print")
    assert "type: Print" in cls.doc() and cls.family == "sinks"
    assert [p.name for p in cls.inputs] == ["u"] and cls.outputs == ()


def test_localization_report_pairs_estimates_with_truth(capsys, tmp_path):
    import math

    import numpy as np
    truth = np.array([[1.0, 0.1, 0.0], [2.0, -0.2, 0.05]])
    # Estimates come in the other order, with a spurious far-off detection and an invalid
    # row; the first object is 1 cm too far in x in one frame and exact in the other.
    frames = [np.array([[2.0, -0.2, 0.05], [1.01, 0.1, 0.0], [9.0, 9.0, 9.0]]),
              np.array([[1.0, 0.1, 0.0], [np.nan, np.nan, np.nan]])]
    csv = tmp_path / "loc.csv"
    block = make_block("LocalizationReport", connected=("xyz", "truth"), csv=str(csv))
    simulate(block, [(f, truth) for f in frames])
    block.stop()
    rows = block.rows()
    assert [r["found"] for r in rows] == [2, 1]
    assert rows[0]["est_x_m"] == pytest.approx(1.005)
    assert rows[0]["err_x_mm"] == pytest.approx(5.0)
    assert rows[0]["err_x_pct"] == pytest.approx(0.5)
    assert math.isnan(rows[0]["err_z_pct"])  # true z = 0: no percentage
    assert rows[1]["err_y_mm"] == pytest.approx(0.0)
    out = capsys.readouterr().out
    assert "estimated x / y / z (m)" in out and "2/2" in out and "1/2" in out
    assert csv.read_text().splitlines()[0].startswith("object,found,frames,true_x_m")
