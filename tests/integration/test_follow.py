"""An externally paced rate: `--mode realtime --follow CAMERA` releases each tick on the
camera's next frame (a video file stands in for the camera, through the same path)."""
import cv2
import numpy as np

from servolink.runtime.app.cli import main


def test_ticks_follow_the_camera_frames(tmp_path, capsys):
    # 30 frames at 20 fps: the camera delivers a frame every 50 ms. The graph's rate is
    # 10 ms, so ticks paced by the clock would come about five times per frame and see
    # most frames several times; following the camera, each tick waits for a new frame.
    # Checked by counting frames, not by timing the run: 20 ticks, 20 different frames.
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
    assert main(["run", str(graph), "--mode", "realtime", "--follow", "cam", "--steps", "20",
                 "--log", str(log), "--signals", "cam.stale,cam.timestamp"]) == 0
    data = np.load(log)
    stamps = data["cam.timestamp"]
    assert not data["cam.stale"].any()
    assert len(stamps) == 20
    assert np.all(np.diff(stamps) > 0)  # a newer frame at every tick: none repeated


def test_follow_names_a_camera(tmp_path, capsys):
    graph = tmp_path / "g.yaml"
    graph.write_text("servolink: 1\nrate: 0.1\nblocks: {c: {type: Clock}}\nlinks: []\n")
    assert main(["run", str(graph), "--mode", "realtime", "--follow", "c", "--steps", "1"]) == 2
    assert "--follow c: not a block that delivers frames" in capsys.readouterr().err
