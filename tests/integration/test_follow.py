"""An externally paced rate: `--mode realtime --follow CAMERA` releases each tick on the
camera's next frame (a video file stands in for the camera, through the same path)."""
import time

import cv2
import numpy as np

from servolink.runtime.app.cli import main


def test_ticks_follow_the_camera_frames(tmp_path, capsys):
    # 30 frames at 20 fps: the camera delivers a frame every 50 ms. The graph's rate is
    # 10 ms, so a tick paced by the clock would come five times per frame; following the
    # camera, every tick sees a new frame and 20 ticks take about a second.
    video = str(tmp_path / "cam.avi")
    writer = cv2.VideoWriter(video, cv2.VideoWriter_fourcc(*"FFV1"), 20, (32, 24))
    for i in range(30):
        writer.write(np.full((24, 32, 3), 8 * i, np.uint8))
    writer.release()
    graph = tmp_path / "follow.yaml"
    graph.write_text(f"""servolink: 1
rate: 0.01
blocks:
  cam: {{type: CameraSource, params: {{device: {video}, fourcc: FFV1, fps: 20}}}}
  mean: {{type: Blur, params: {{kind: box, ksize: 1}}}}
links:
  - cam.image -> mean.image
""")
    log = tmp_path / "run.npz"
    start = time.monotonic()
    assert main(["run", str(graph), "--mode", "realtime", "--follow", "cam", "--steps", "20",
                 "--log", str(log), "--signals", "cam.stale,cam.timestamp"]) == 0
    elapsed = time.monotonic() - start
    data = np.load(log)
    stamps = data["cam.timestamp"]
    assert not data["cam.stale"].any()
    assert len(np.unique(stamps)) == 20  # a new frame at every tick: none repeated
    assert elapsed > 0.6  # paced by 50 ms frames, not by the 10 ms rate (0.2 s)


def test_follow_names_a_camera(tmp_path, capsys):
    graph = tmp_path / "g.yaml"
    graph.write_text("servolink: 1\nrate: 0.1\nblocks: {c: {type: Clock}}\nlinks: []\n")
    assert main(["run", str(graph), "--mode", "realtime", "--follow", "c", "--steps", "1"]) == 2
    assert "--follow c: not a block that delivers frames" in capsys.readouterr().err
