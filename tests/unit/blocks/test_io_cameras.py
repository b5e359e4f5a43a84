"""CameraSource and StereoCamera, hardware-free but with real parts: video files written
with cv2.VideoWriter, opened through the same cv2.VideoCapture path as a camera (only the
device name differs; a file is paced at its own frame rate)."""
import os
import threading
import time

import cv2
import numpy as np
import pytest
import yaml
from servolink.blocks.io import camera
from servolink.runtime.api.block import EndOfRun
from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.app.cli import main
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate
from tests.paths import REPO

H, W = 24, 32
STEP = 4  # grey level per frame index: index = round(level / STEP)


def write_video(name, frames, fps):
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(name), cv2.VideoWriter_fourcc(*"FFV1"), fps, (w, h))
    assert writer.isOpened()
    for frame in frames:
        writer.write(frame)
    writer.release()
    return str(name)


def numbered(n, first=0):
    return [np.full((H, W, 3), (first + i) * STEP % 256, np.uint8) for i in range(n)]


def index_of(image):
    return int(round(float(image.mean()) / STEP))


def run_ticks(block, ticks, pause):
    block.start()
    out = []
    try:
        for k in range(ticks):
            block._clock.tick = k
            out.append(block.output())
            time.sleep(pause)
    finally:
        block.stop()
    return out


def wait_captured(cam, frames, timeout=10.0):
    """Wait until the camera has captured `frames` frames (the timeout: a hang guard)."""
    deadline = time.monotonic() + timeout
    while cam.stats()["frames"] < frames:
        assert time.monotonic() < deadline, f"no {frames} frames captured in {timeout} s"
        time.sleep(0.005)


def test_a_slow_consumer_gets_the_latest_frame_never_a_queue(tmp_path, capsys):
    # The graph is slower than the camera: between two ticks the camera captures at least
    # 3 more frames (the test waits for them, however long that takes). Each tick outputs
    # the newest: its frame index is at least 3 past the previous one, where a queue would
    # give the next frame; the frames in between are counted as skipped.
    video = write_video(tmp_path / "cam.avi", numbered(60), fps=50)
    cam = make_block("CameraSource", Ts=0.1, device=video, fourcc="FFV1", fps=50)
    cam.start()
    out = []
    try:
        for k in range(8):
            cam._clock.tick = k
            out.append(cam.output())
            wait_captured(cam, cam.stats()["frames"] + 3)
    finally:
        cam.stop()
    seen = [index_of(image) for image, _, _, _ in out]
    assert np.diff(seen).min() >= 3, seen
    for image, stamp, stale, age in out:
        assert image.shape == (H, W, 3) and image.dtype == np.uint8
        assert age >= 0 and stale == (age > cam.stale_after_s)
        assert stamp <= time.monotonic()
    s = cam.stats()
    # frame i is the (i + 1)th captured: all before the last one output, less the 8 output
    assert s["skipped"] == seen[-1] + 1 - 8 and s["skipped"] >= 2 * 7
    assert s["losses"] == 0 and s["ticks"] == 8
    err = capsys.readouterr().err
    assert "32x24 at 50 fps, ffv1" in err.lower() and "frames skipped" in err


def test_settings_read_back_differently_are_a_warning_with_the_real_values(tmp_path, capsys):
    video = write_video(tmp_path / "cam.avi", numbered(5), fps=25)
    cam = make_block("CameraSource", device=video, resolution=[640, 480], fps=30)
    simulate(cam, 1)
    cam.stop()
    err = capsys.readouterr().err
    assert "warning:" in err and "does not use the settings asked" in err
    assert "resolution 640x480 asked, 32x24 given" in err
    assert "fps 30 asked, 25 given" in err and "fourcc mjpg asked, ffv1 given" in err.lower()
    assert "using 32x24 at 25 fps, ffv1" in err.lower()


def test_stereo_pair_has_a_skew_output_and_both_frames(tmp_path):
    left = write_video(tmp_path / "l.avi", numbered(40), fps=40)
    right = write_video(tmp_path / "r.avi", numbered(40, first=10), fps=40)
    rig = make_block("StereoCamera", left_device=left, right_device=right, fourcc="FFV1",
                     fps=40)
    start = time.monotonic()
    out = run_ticks(rig, 5, pause=0.05)
    elapsed = time.monotonic() - start
    for l_img, r_img, skew, stale in out:
        assert index_of(r_img) - index_of(l_img) == 10  # grabbed as one pair
        # right grabbed after left, within the run (a difference of stamps, not a stamp)
        assert isinstance(skew, float) and 0 <= skew <= elapsed
        assert not stale


def test_camera_dropping_out_holds_ticks_goes_stale_and_is_reported(tmp_path, capsys):
    video = write_video(tmp_path / "cam.avi", numbered(5), fps=50)
    cam = make_block("CameraSource", device=video, fourcc="FFV1", fps=50, on_lost="hold",
                     reconnect=False, stale_after_s=0.1)
    out = run_ticks(cam, 10, pause=0.05)  # the file ends after 0.1 s, the graph goes on
    assert len(out) == 10
    stale = [o[2] for o in out]
    ages = [o[3] for o in out]
    assert not stale[0] and all(stale[-4:])
    assert np.all(np.diff(ages[-5:]) > 0.03)  # the held frame ages
    assert index_of(out[-1][0]) == 4  # the last frame is held
    s = cam.stats()
    assert s["losses"] == 1 and s["stale_ticks"] >= 4 and not s["connected"]
    err = capsys.readouterr().err
    assert "camera lost" in err and "holding the last frame" in err
    assert "lost 1 time, reconnected 0 times in 0 attempts" in err and "stale ticks" in err


def test_on_lost_stop_ends_the_run_after_the_last_frame(tmp_path):
    video = write_video(tmp_path / "cam.avi", numbered(5), fps=100)
    cam = make_block("CameraSource", device=video, fourcc="FFV1", fps=100, on_lost="stop")
    cam.start()
    seen = []
    try:
        with pytest.raises(EndOfRun):
            for k in range(100):
                cam._clock.tick = k
                seen.append(index_of(cam.output()[0]))
                time.sleep(0.02)
    finally:
        cam.stop()
    assert 2 <= len(seen) < 20 and seen[-1] == 4


def test_reconnection_with_backoff_when_the_device_comes_back(tmp_path):
    device = tmp_path / "video0.avi"
    write_video(device, numbered(5), fps=50)
    later = write_video(tmp_path / "later.avi", numbered(200, first=30), fps=50)
    cam = make_block("CameraSource", device=str(device), fourcc="FFV1", fps=50,
                     backoff_s=0.05, backoff_max_s=0.2, stale_after_s=0.1)
    cam.start()
    try:
        os.unlink(device)  # the open stream plays on; the device is gone after it
        cam._clock.tick = 0
        first = cam.output()
        assert index_of(first[0]) < 5
        time.sleep(0.5)  # lost, several attempts fail with growing delays
        held = cam.output()
        assert held[2] and index_of(held[0]) == 4
        assert cam.stats()["reconnect_attempts"] >= 2 and cam.stats()["reconnects"] == 0
        assert "does not exist" in cam.stats()["last_error"]
        threading.Timer(0.1, os.rename, (later, device)).start()
        assert cam.wait_frame(timeout=3.0)  # the pacer's view: a new frame arrived
        time.sleep(0.1)
        back = cam.output()
        assert index_of(back[0]) >= 30 and not back[2]
        s = cam.stats()
        assert s["reconnects"] == 1 and s["connected"] and s["losses"] == 1
    finally:
        cam.stop()


def test_wait_frame_blocks_until_a_newer_frame(tmp_path):
    video = write_video(tmp_path / "cam.avi", numbered(50), fps=20)
    cam = make_block("CameraSource", device=video, fourcc="FFV1", fps=20, reconnect=False)
    cam.start()
    try:
        first = index_of(cam.output()[0])
        assert cam.wait_frame(timeout=10.0)  # the timeout only guards against a hang
        second = index_of(cam.output()[0])
        assert second > first  # it returned because a newer frame had arrived
        assert cam.wait_frame(timeout=10.0)
        assert index_of(cam.output()[0]) > second
    finally:
        cam.stop()
    assert not cam.wait_frame(timeout=0.1)


@pytest.mark.parametrize("device", ["/dev/video7", 3, "/dev/v4l/by-id/usb-cam-video-index0"])
def test_a_camera_that_cannot_be_opened_is_a_clear_error(tmp_path, capsys, device):
    graph = tmp_path / "g.yaml"
    graph.write_text(yaml.safe_dump({
        "servolink": 1, "name": "cam", "rate": 0.1,
        "blocks": {"cam": {"type": "CameraSource", "params": {"device": device}}}}))
    assert main(["check", str(graph)]) == 0  # check opens no device
    assert "cannot open" not in capsys.readouterr().err
    assert main(["run", str(graph)]) == 2
    err = capsys.readouterr().err
    assert "cannot open camera" in err and str(device) in err and "Traceback" not in err
    if not camera.list_devices():
        assert "no camera exists on this machine" in err
    else:
        assert "cameras present" in err


def test_bad_parameters_are_named():
    with pytest.raises(GraphError, match="fourcc"):
        make_block("CameraSource", device=0, fourcc="MJPEG")
    with pytest.raises(GraphError, match="device"):
        make_block("CameraSource", device=-1)


def test_stereo_camera_in_place_of_the_synthetic_rig_finds_the_balls(tmp_path):
    thesis = yaml.safe_load(open(os.path.join(REPO, "graphs", "red_object_localization.yaml")))
    values = thesis["parameters"]

    def sub(value):
        if isinstance(value, str) and value.startswith("$"):
            return values[value[1:]]
        if isinstance(value, dict):
            return {k: sub(v) for k, v in value.items()}
        if isinstance(value, list):
            return [sub(v) for v in value]
        return value

    params = sub(thesis["blocks"]["rig"]["params"])
    rig = make_block("SyntheticStereo", Ts=0.1, connected=[], **params)
    frames = simulate(rig, 5)
    left = write_video(tmp_path / "left.avi", [f[0] for f in frames], fps=10)
    right = write_video(tmp_path / "right.avi", [f[1] for f in frames], fps=10)
    truth = frames[0][2]
    blocks = {
        "rig": {"type": "StereoCamera",
                "params": {"left_device": left, "right_device": right,
                           "resolution": values["resolution"], "fps": 10, "fourcc": "FFV1",
                           "stale_after_s": 10.0}},
        "detect_left": {"subsystem": os.path.join(REPO, "graphs", "subsystems",
                                                  "color_detection.yaml")},
        "detect_right": {"subsystem": os.path.join(REPO, "graphs", "subsystems",
                                                   "color_detection.yaml")},
        "localize": sub(thesis["blocks"]["localize"]),
    }
    links = ["rig.left -> detect_left.image", "rig.right -> detect_right.image",
             "detect_left.centroids -> localize.left_centroids",
             "detect_right.centroids -> localize.right_centroids",
             "detect_left.areas -> localize.left_areas",
             "detect_right.areas -> localize.right_areas"]
    graph = tmp_path / "cams.yaml"
    graph.write_text(yaml.safe_dump({"servolink": 1, "name": "cams", "rate": 0.1,
                                     "blocks": blocks, "links": links}))
    sim = Simulator(compile_file(str(graph)), log=["localize.xyz", "rig.skew_s"])
    start = time.monotonic()
    sim.run(steps=4)
    elapsed = time.monotonic() - start
    xyz_runs = sim.recorded()["localize.xyz"][1]
    assert len(xyz_runs) == 4
    for xyz in xyz_runs:
        xyz = np.asarray(xyz)
        assert xyz.shape == truth.shape
        for true in truth:
            best = xyz[np.argmin(np.linalg.norm(xyz - true, axis=1))]
            assert abs(best[0] - true[0]) <= 0.01 * true[0]
            assert np.all(np.abs(best[1:] - true[1:]) <= 0.02 * np.abs(true[1:]) + 1e-3)
    assert all(0 <= s <= elapsed for s in sim.recorded()["rig.skew_s"][1])  # stamp differences
