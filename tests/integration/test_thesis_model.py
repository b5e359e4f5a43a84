"""The thesis model (graphs/red_object_localization.yaml) end to end, on the synthetic rig."""
import os

import numpy as np
import pytest

from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.app.cli import main
from tests.paths import REPO

THESIS = os.path.join(REPO, "graphs", "red_object_localization.yaml")
# The default scene, copied from the graph file (thesis test positions, metres).
TRUTH = np.array([[0.30, 0.08, 0.08], [0.45, -0.05, 0.019], [0.75, 0.08, -0.046],
                  [0.75, -0.05, -0.046], [2.33, 0.01, -0.046]])


def _quiet_sets(tmp_path):
    return {"video.file": str(tmp_path / "o.mp4"), "snapshot.folder": str(tmp_path),
            "report.csv": str(tmp_path / "o.csv"), "report.quiet": True}


def test_every_ball_is_found_and_placed_within_one_percent(tmp_path):
    sim = Simulator(compile_file(THESIS, _quiet_sets(tmp_path)), log=["localize.xyz"])
    sim.run(steps=10)
    report = sim.model.by_path["report"].block
    rows = report.rows()
    assert [r["found"] for r in rows] == [10] * 5
    for row, true in zip(rows, TRUTH):
        est = np.array([row["est_x_m"], row["est_y_m"], row["est_z_m"]])
        assert abs(est[0] - true[0]) <= 0.01 * true[0]
        assert np.all(np.abs(est[1:] - true[1:]) <= 0.02 * np.abs(true[1:]) + 1e-4)
    assert (tmp_path / "o.mp4").stat().st_size > 0
    assert (tmp_path / "red_object_localization.png").exists()


def test_two_threads_give_the_same_numbers_as_one(tmp_path):
    """Over the first 3 x PROBE ticks the cameras' parallel layer runs each of its three
    ways in turn (concurrency.Layer), so every way is compared with one thread here. The
    split way puts the image blocks (ColorConvert, HSVThreshold, Morphology: releases_gil)
    on the threads and BlobAnalysis after them."""
    from servolink.runtime.run import concurrency

    model = compile_file(THESIS, _quiet_sets(tmp_path) | {"resolution": [160, 120]})
    head, tail = concurrency.split([cb for cb in model.blocks
                                    if cb.path.startswith("detect_left/")])
    assert [cb.path for cb in head] == [f"detect_left/{b}" for b in ("hsv", "threshold", "clean")]
    assert [cb.path for cb in tail] == ["detect_left/blobs"]
    runs = []
    for threads in (1, 2):
        sim = Simulator(compile_file(THESIS, _quiet_sets(tmp_path) | {"resolution": [160, 120]}),
                        threads=threads, log=["localize.xyz", "detect_right/blobs.centroids"])
        sim.run(steps=3 * concurrency.Layer.PROBE + 2)
        runs.append({n: np.array(v) for n, (_, v) in sim.recorded().items()})
        if threads == 2:
            ways = [set(m) for layer in sim.layers for m in layer.measured]
            assert {"one thread", "threads", "split"} in ways  # the cameras' layer
        sim.stop()
    for name in runs[0]:
        assert np.array_equal(runs[0][name], runs[1][name], equal_nan=True), name


def test_counter_cycles_the_labelled_object_at_one_hertz(tmp_path):
    sim = Simulator(compile_file(THESIS, _quiet_sets(tmp_path)), log=["fast_in.out"])
    sim.run(duration=6.0)
    index = [int(v) for v in sim.recorded()["fast_in.out"][1]]
    # five objects: the counter counts 0..4 at 1 Hz; the fast side sees it 1 s late
    assert index[::10] == [0, 0, 1, 2, 3, 4, 0]


def test_main_job_prints_the_table(tmp_path, capsys):
    args = ["run", THESIS, "--duration", "0.5"]
    for name, value in _quiet_sets(tmp_path).items():
        if name != "report.quiet":
            args += ["--set", f"{name}={value}"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "estimated x / y / z (m)" in out
    assert out.count("6/6") == 5


@pytest.mark.parametrize("resolution", [[640, 480]])
def test_higher_resolution_runs(tmp_path, resolution):
    sets = _quiet_sets(tmp_path) | {"resolution": resolution}
    sim = Simulator(compile_file(THESIS, sets))
    sim.run(steps=3)
    assert [r["found"] for r in sim.model.by_path["report"].block.rows()] == [3] * 5
