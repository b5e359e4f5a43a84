"""The sinks' writer thread (blocks/io/background.py): order, back-pressure instead of
loss, replacement of a waiting snapshot, failures raised on the caller's thread; and the
writers' errors reaching the run through it."""
from __future__ import annotations

import os
import threading

import cv2
import numpy as np
import pytest

from servolink.blocks.io.background import BackgroundWriter
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate

WAIT = 10.0  # generous: only a hang would reach it


def gated(done: list, gate: threading.Event, tag):
    def job():
        assert gate.wait(WAIT)
        done.append(tag)
    return job


def test_jobs_run_in_order_and_flush_waits_for_them():
    writer = BackgroundWriter("t")
    done = []
    for i in range(50):
        writer.submit(lambda i=i: done.append(i))
    writer.flush()
    assert done == list(range(50))
    writer.close()
    assert writer.done == 50


def test_a_full_queue_blocks_the_caller_and_loses_nothing():
    writer = BackgroundWriter("t", depth=2)
    gate, done = threading.Event(), []
    for i in range(3):  # one running (held at the gate), two waiting: full
        writer.submit(gated(done, gate, i))
    fourth = threading.Thread(target=writer.submit, args=(gated(done, gate, 3),))
    fourth.start()
    fourth.join(0.3)
    assert fourth.is_alive()  # still waiting for room
    gate.set()
    fourth.join(WAIT)
    assert not fourth.is_alive()
    writer.close()
    assert done == [0, 1, 2, 3]


def test_a_replacing_job_takes_the_place_of_a_waiting_one_of_its_kind():
    writer = BackgroundWriter("t")
    gate, done = threading.Event(), []
    writer.submit(gated(done, gate, "running"), replace=True)
    started = threading.Event()
    while writer._busy is False:  # the first job has left the queue
        started.wait(0.01)
    writer.submit(gated(done, gate, "snap 1"), replace=True)
    writer.submit(gated(done, gate, "snap 2"), replace=True)
    writer.submit(gated(done, gate, "frame"))  # not replacing: kept and queued behind
    writer.submit(gated(done, gate, "snap 3"), replace=True)
    gate.set()
    writer.close()
    assert done == ["running", "snap 2", "frame", "snap 3"]


def test_a_failed_job_is_raised_on_the_next_submit_and_drops_the_rest():
    writer = BackgroundWriter("t")
    gate, done = threading.Event(), []
    writer.submit(gated(done, gate, "first"))

    def fail():
        raise OSError("disk full")
    writer.submit(fail)
    writer.submit(gated(done, gate, "after the failure"))
    gate.set()
    with pytest.raises(OSError, match="disk full"):
        writer.flush()
    writer.submit(lambda: done.append("new"))  # the writer goes on for a caller that does
    writer.close()
    assert done == ["first", "new"]


def test_close_raises_a_failure_once():
    writer = BackgroundWriter("t")
    writer.submit(lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        writer.close()


def test_the_thread_runs_at_a_lower_priority():
    writer = BackgroundWriter("t")
    seen = []
    writer.submit(lambda: seen.append(os.getpriority(os.PRIO_PROCESS,
                                                     threading.get_native_id())))
    writer.close()
    assert seen[0] == min(19, os.getpriority(os.PRIO_PROCESS, 0) + 5)


def test_image_writer_copies_the_frame_it_is_given(tmp_path):
    """The producer may overwrite its array after the tick: the file has the tick's pixels."""
    block = make_block("ImageWriter", folder=str(tmp_path))
    frame = np.full((6, 8, 3), 10, np.uint8)
    gate = threading.Event()
    block.start()
    block._background.submit(lambda: gate.wait(WAIT))  # hold the writer
    block.output(frame)
    block.update(frame)
    frame[:] = 200  # the producer reuses its buffer
    gate.set()
    block.stop()
    assert (cv2.imread(str(tmp_path / "frame_0000.png")) == 10).all()


def test_a_write_error_on_the_writer_thread_is_the_blocks_error(tmp_path):
    folder = tmp_path / "frames"
    block = make_block("ImageWriter", folder=str(folder))
    block.start()
    (tmp_path / "frames").write_text("a file where the folder should be")
    frame = np.zeros((6, 8, 3), np.uint8)
    with pytest.raises(GraphError, match=r"parameter 'folder': cannot write .*frame_0000.png"):
        simulate(block, [(frame,)] * 3)
        block.stop()


def test_video_writer_keeps_every_frame_through_its_thread(tmp_path):
    path = tmp_path / "v.avi"
    block = make_block("VideoWriter", Ts=0.1, file=str(path), codec="MJPG")
    frames = [np.full((48, 64, 3), 20 * i, np.uint8) for i in range(12)]
    simulate(block, [(f,) for f in frames])
    block.stop()
    capture = cv2.VideoCapture(str(path))
    read = []
    while True:
        ok, got = capture.read()
        if not ok:
            break
        read.append(int(np.median(got)))
    capture.release()
    assert len(read) == 12
    assert read == pytest.approx([20 * i for i in range(12)], abs=3)
