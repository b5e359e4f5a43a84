"""The io family: ImageSequence, VideoFile, VideoWriter, ImageWriter.

Every test makes its own media in tmp_path (PNGs and short videos written with cv2)."""
import os

import cv2
import numpy as np
import pytest
from servolink.blocks.io import video_writer
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param
from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.api import registry
from servolink.runtime.app.cli import main
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate
from servolink.runtime.app.reference import block_reference
from tests.unit.runtime.app.datasheets import reference_inputs

H, W = 6, 8


def left_value(i):
    return (10 * i, 10 * i + 1, 10 * i + 2)  # B, G, R


def right_value(i):
    return (100 + 10 * i, 101 + 10 * i, 102 + 10 * i)


def image(value, h=H, w=W):
    img = np.empty((h, w, 3), np.uint8)
    img[:] = value
    img[0, 0] = (255, 0, 7)  # a marker pixel: orientation and exactness
    return img


def write_pairs(folder, n=5, first=0, left="left_{:04d}.png", right="right_{:04d}.png"):
    os.makedirs(folder, exist_ok=True)
    for i in range(first, first + n):
        assert cv2.imwrite(os.path.join(folder, left.format(i)), image(left_value(i)))
        assert cv2.imwrite(os.path.join(folder, right.format(i)), image(right_value(i)))
    return str(folder)


def write_video(name, frames, fourcc="MJPG", fps=10.0):
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(name), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
    assert writer.isOpened()
    for frame in frames:
        writer.write(frame)
    writer.release()
    return str(name)


def read_video(name):
    capture = cv2.VideoCapture(str(name))
    assert capture.isOpened(), name
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    return frames


def graph(write_graph, blocks, links, rate=0.1):
    lines = ["servolink: 1", f"rate: {rate}", "blocks:"]
    lines += [f"  {name}: {spec}" for name, spec in blocks.items()]
    lines += ["links:"] + [f"  - {link}" for link in links]
    return write_graph("\n".join(lines) + "\n")


def q(path):
    """A path as a YAML string."""
    return '"' + str(path).replace("\\", "/") + '"'


# -- ImageSequence through a real compiled graph ----------------------------------------

def test_sequence_to_image_writer_exact_pixels_in_order_and_stops_after_5(
        tmp_path, write_graph, capsys):
    src = write_pairs(tmp_path / "rec")
    out = tmp_path / "out"
    path = graph(write_graph, {
        "cams": f"{{type: ImageSequence, params: {{folder: {q(src)}}}}}",
        "save_l": f'{{type: ImageWriter, params: {{folder: {q(out)}, pattern: "l_{{:04d}}.png"}}}}',
        "save_r": f'{{type: ImageWriter, params: {{folder: {q(out)}, pattern: "r_{{:04d}}.png"}}}}',
    }, ["cams.left -> save_l.image", "cams.right -> save_r.image"])
    sim = Simulator(compile_file(path), log=["cams.index", "cams.left"])
    assert sim.run(steps=20) == 5  # at_end: stop ends the run after exactly 5 ticks
    rec = sim.recorded()
    assert list(rec["cams.index"][1]) == [0, 1, 2, 3, 4]
    assert list(rec["cams.index"][0]) == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    for i, left in enumerate(rec["cams.left"][1]):
        assert np.array_equal(left, image(left_value(i)))
    assert sorted(os.listdir(out)) == [f"l_{i:04d}.png" for i in range(5)] + \
        [f"r_{i:04d}.png" for i in range(5)]
    for i in range(5):
        assert np.array_equal(cv2.imread(str(out / f"l_{i:04d}.png")), image(left_value(i)))
        assert np.array_equal(cv2.imread(str(out / f"r_{i:04d}.png")), image(right_value(i)))
    err = capsys.readouterr().err
    assert "cams: 5 frame pairs (left_0000.png .. left_0004.png) of 8x6 per camera" in err


def test_sequence_loop_wraps_to_the_first_frame(tmp_path, write_graph, capsys):
    src = write_pairs(tmp_path / "rec", n=5, first=3)
    path = graph(write_graph, {
        "cams": f"{{type: ImageSequence, params: {{folder: {q(src)}, first: 3, at_end: loop}}}}",
    }, [])
    sim = Simulator(compile_file(path), log=["cams.index", "cams.right"])
    assert sim.run(steps=12) == 12
    index = list(sim.recorded()["cams.index"][1])
    assert index == [3, 4, 5, 6, 7, 3, 4, 5, 6, 7, 3, 4]
    rights = sim.recorded()["cams.right"][1]
    assert np.array_equal(rights[5], image(right_value(3)))
    assert np.array_equal(rights[11], image(right_value(4)))


def test_sequence_custom_patterns_and_grayscale_files_come_out_bgr(tmp_path):
    folder = tmp_path / "gray"
    folder.mkdir()
    for i in range(3):
        cv2.imwrite(str(folder / f"cam0-{i}.png"), np.full((4, 6), 20 + i, np.uint8))
        cv2.imwrite(str(folder / f"cam1-{i}.png"), np.full((4, 6), 90 + i, np.uint8))
    block = make_block("ImageSequence", folder=str(folder), left_pattern="cam0-{}.png",
                       right_pattern="cam1-{}.png")
    out = simulate(block, 3)
    for i, (left, right, n) in enumerate(out):
        assert n == i
        assert left.shape == (4, 6, 3) and left.dtype == np.uint8
        assert (left == 20 + i).all() and (right == 90 + i).all()


def test_sequence_side_by_side_split(tmp_path):
    folder = tmp_path / "sbs"
    folder.mkdir()
    for i in range(2):
        frame = np.concatenate([image(left_value(i)), image(right_value(i))], axis=1)
        cv2.imwrite(str(folder / f"frame_{i:04d}.png"), frame)
    block = make_block("ImageSequence", folder=str(folder), layout="side_by_side")
    (l0, r0, _), (l1, r1, _) = simulate(block, 2)
    assert l0.shape == r0.shape == (H, W, 3)
    assert l0.flags["C_CONTIGUOUS"] and r0.flags["C_CONTIGUOUS"]
    assert np.array_equal(l0, image(left_value(0))) and np.array_equal(r1, image(right_value(1)))


def test_sequence_state_snapshot_restores_the_position(tmp_path):
    block = make_block("ImageSequence", folder=write_pairs(tmp_path / "rec"))
    simulate(block, 2)
    state = block.get_state()
    assert block.output()[2] == 2
    block.update()
    block.set_state(state)
    assert block.output()[2] == 2


# -- VideoWriter and VideoFile ----------------------------------------------------------

def test_video_writer_round_trip_through_video_file(tmp_path, write_graph, capsys):
    src = write_pairs(tmp_path / "rec")
    left_vid, right_vid = tmp_path / "videos" / "left.mp4", tmp_path / "videos" / "right.avi"
    path = graph(write_graph, {
        "cams": f"{{type: ImageSequence, params: {{folder: {q(src)}}}}}",
        "rec_l": f"{{type: VideoWriter, params: {{file: {q(left_vid)}}}}}",
        "rec_r": f"{{type: VideoWriter, params: {{file: {q(right_vid)}}}}}",
    }, ["cams.left -> rec_l.frame", "cams.right -> rec_r.frame"], rate=0.04)
    assert Simulator(compile_file(path)).run(steps=50) == 5
    assert sorted(os.listdir(tmp_path / "videos")) == ["left.mp4", "right.avi"]
    capture = cv2.VideoCapture(str(left_vid))
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(25.0)  # 1 / Ts
    capture.release()
    err = capsys.readouterr().err
    assert "rec_l: wrote 5 frames (mp4v, 25 fps)" in err and "rec_r: wrote 5 frames (MJPG" in err

    path2 = graph(write_graph, {
        "vid": f"{{type: VideoFile, params: {{layout: two_files, left_file: {q(left_vid)}, "
               f"right_file: {q(right_vid)}}}}}",
    }, [], rate=0.04)
    sim = Simulator(compile_file(path2), log=["vid.left", "vid.right", "vid.index"])
    assert sim.run(steps=50) == 5  # same frame count, then the run ends
    rec = sim.recorded()
    assert list(rec["vid.index"][1]) == [0, 1, 2, 3, 4]
    for i in range(5):
        left, right = rec["vid.left"][1][i], rec["vid.right"][1][i]
        assert left.shape == right.shape == (H, W, 3)
        expected_l, expected_r = image(left_value(i)), image(right_value(i))
        assert abs(left.mean() - expected_l.mean()) < 6  # lossy codecs
        assert abs(right.mean() - expected_r.mean()) < 6
    assert "vid: 5 and 5 frames of 8x6 per camera at 25 fps" in capsys.readouterr().err


def test_video_file_side_by_side_split_and_loop(tmp_path, write_graph, capsys):
    frames = []
    for i in range(3):
        frame = np.zeros((16, 32, 3), np.uint8)
        frame[:, :16] = 40 * i + 20
        frame[:, 16:] = 200 - 40 * i
        frames.append(frame)
    name = write_video(tmp_path / "sbs.avi", frames, fps=30.0)
    path = graph(write_graph, {
        "vid": f"{{type: VideoFile, params: {{file: {q(name)}, at_end: loop}}}}",
    }, [], rate=0.1)
    sim = Simulator(compile_file(path), log=["vid.left", "vid.right", "vid.index"])
    assert sim.run(steps=7) == 7
    rec = sim.recorded()
    assert list(rec["vid.index"][1]) == [0, 1, 2, 0, 1, 2, 0]
    for k, (left, right) in enumerate(zip(rec["vid.left"][1], rec["vid.right"][1])):
        i = k % 3
        assert left.shape == right.shape == (16, 16, 3)
        assert abs(left.mean() - (40 * i + 20)) < 4 and abs(right.mean() - (200 - 40 * i)) < 4
    err = capsys.readouterr().err
    assert "3 frames of 16x16 per camera at 30 fps" in err and "0.333x real time" in err


def test_video_file_stops_at_the_end(tmp_path):
    name = write_video(tmp_path / "v.avi", [np.full((8, 10, 3), 50, np.uint8)] * 4)
    block = make_block("VideoFile", file=name)
    block.start()
    for i in range(4):
        assert block.output()[2] == i
        block.update()
    from servolink.runtime.api.block import EndOfRun
    with pytest.raises(EndOfRun):
        block.output()
    block.stop()


class IoTestFailAt(Block):
    """Test block: pass the image through; raise RuntimeError at frame `at`."""

    inputs = (In("u", "image"), In("index", "scalar"))
    outputs = (Out("y", "image", initial=None),)
    at = Param("int", 3)

    def output(self, u, index):
        if index == self.at:
            raise RuntimeError("simulated failure")
        return u


def test_video_writer_keeps_the_frames_when_the_run_fails_midway(tmp_path, write_graph,
                                                                 capsys, monkeypatch):
    registry.get("Gain")  # load the built-in families first
    # registered for this test only (the reference tests list every registered block)
    monkeypatch.setitem(registry._registry, "IoTestFailAt", IoTestFailAt)
    src = write_pairs(tmp_path / "rec")
    video = tmp_path / "out" / "run.mp4"
    path = graph(write_graph, {
        "cams": f"{{type: ImageSequence, params: {{folder: {q(src)}}}}}",
        "boom": "{type: IoTestFailAt, params: {at: 3}}",
        "rec": f"{{type: VideoWriter, params: {{file: {q(video)}}}}}",
    }, ["cams.left -> boom.u", "cams.index -> boom.index", "boom.y -> rec.frame"])
    assert main(["run", path, "--steps", "10"]) == 1
    err = capsys.readouterr().err
    assert "boom" in err and "simulated failure" in err and "Traceback" not in err
    frames = read_video(video)
    assert len(frames) == 3
    for i, frame in enumerate(frames):
        assert abs(frame.mean() - image(left_value(i)).mean()) < 6
    assert os.listdir(video.parent) == ["run.mp4"]


def test_video_writer_size_change_is_an_error_and_the_file_is_kept(tmp_path):
    video = tmp_path / "v.avi"
    block = make_block("VideoWriter", file=str(video), Ts=0.5)
    small, big = np.zeros((8, 8, 3), np.uint8), np.zeros((16, 16, 3), np.uint8)
    with pytest.raises(GraphError) as info:
        simulate(block, [(small,), (np.full((8, 8), 128, np.uint8),), (big,)])
    text = str(info.value)
    assert "test_videowriter" in text and "changed from 8x8 to 16x16" in text
    assert "after 2 frames" in text and "t = 1 s" in text
    block.stop()
    frames = read_video(video)
    assert len(frames) == 2 and abs(frames[1].mean() - 128) < 4  # gray written as BGR


def test_video_writer_falls_back_to_mjpg_avi_when_mp4v_cannot_write(tmp_path, monkeypatch,
                                                                     capsys):
    monkeypatch.setitem(video_writer._probed, (".mp4", "mp4v"), False)
    block = make_block("VideoWriter", file=str(tmp_path / "x.mp4"))
    assert "writing MJPG into" in capsys.readouterr().err
    simulate(block, [(np.zeros((8, 8, 3), np.uint8),)] * 2)
    block.stop()
    assert os.listdir(tmp_path) == ["x.avi"] and len(read_video(tmp_path / "x.avi")) == 2


def test_video_writer_continues_in_a_second_file_after_a_stop(tmp_path, capsys):
    block = make_block("VideoWriter", file=str(tmp_path / "v.avi"))
    frame = np.zeros((8, 8, 3), np.uint8)
    simulate(block, [(frame,)] * 2)
    block.stop()
    block.output(frame)  # Simulator.run() again: start() is not called a second time
    block.stop()
    assert sorted(os.listdir(tmp_path)) == ["v.avi", "v_part2.avi"]
    assert len(read_video(tmp_path / "v.avi")) == 2


def test_video_writer_parameter_errors(tmp_path):
    with pytest.raises(GraphError, match="parameter 'file'.*no video extension"):
        make_block("VideoWriter", file=str(tmp_path / "x.gif"))
    with pytest.raises(GraphError, match="parameter 'codec'.*not a FourCC"):
        make_block("VideoWriter", file=str(tmp_path / "x.avi"), codec="mp4")
    with pytest.raises(GraphError, match="parameter 'codec'.*cannot write codec 'zzzz'.*accepted"):
        make_block("VideoWriter", file=str(tmp_path / "x.avi"), codec="zzzz")


# -- ImageWriter ------------------------------------------------------------------------

def test_image_writer_every_and_first(tmp_path, capsys):
    block = make_block("ImageWriter", folder=str(tmp_path / "a" / "b"), every=2, first=7)
    simulate(block, [(image(left_value(i)),) for i in range(5)])
    block.stop()
    names = sorted(os.listdir(tmp_path / "a" / "b"))
    assert names == ["frame_0007.png", "frame_0008.png", "frame_0009.png"]
    assert np.array_equal(cv2.imread(str(tmp_path / "a" / "b" / names[1])),
                          image(left_value(2)))
    assert "wrote frame_0007.png .. frame_0009.png" in capsys.readouterr().err


def test_image_writer_last_only_masks_and_weights(tmp_path):
    block = make_block("ImageWriter", folder=str(tmp_path), pattern="latest.png",
                       last_only=True)
    mask = np.zeros((4, 4), bool)
    mask[1, 2] = True
    weights = np.full((4, 4), 0.5, np.float32)
    simulate(block, [(mask,), (weights,)])
    block.stop()  # the files are written on the block's own thread; stop waits for them
    assert os.listdir(tmp_path) == ["latest.png"]
    assert (cv2.imread(str(tmp_path / "latest.png"), cv2.IMREAD_UNCHANGED) == 128).all()
    with pytest.raises(GraphError, match="parameter 'pattern'.*fixed file name"):
        make_block("ImageWriter", folder=str(tmp_path), last_only=True)
    with pytest.raises(GraphError, match="parameter 'pattern'.*fields, not one"):
        make_block("ImageWriter", folder=str(tmp_path), pattern="latest.png")
    with pytest.raises(GraphError, match="parameter 'pattern'.*no image extension"):
        make_block("ImageWriter", folder=str(tmp_path), pattern="f_{}.txt")


def test_image_writer_rejects_a_non_image(tmp_path):
    block = make_block("ImageWriter", folder=str(tmp_path))
    with pytest.raises(GraphError, match="input 'image' has shape \\(3,\\)"):
        simulate(block, [(np.zeros(3),)])
    assert os.listdir(tmp_path) == []


# -- user errors through the CLI: exit 2, block path and parameter, no traceback -------

def run_cli(path, capsys):
    status = main(["run", path, "--steps", "3"])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return status, err


def cams_graph(write_graph, params):
    return graph(write_graph, {"cams": f"{{type: ImageSequence, params: {{{params}}}}}"}, [])


def test_cli_missing_folder(tmp_path, write_graph, capsys):
    status, err = run_cli(cams_graph(write_graph, f"folder: {q(tmp_path / 'nope')}"), capsys)
    assert status == 2
    assert "graph.yaml:4: cams: parameter 'folder': folder" in err and "does not exist" in err
    assert "current directory" in err


def test_cli_pattern_matching_nothing_lists_the_files(tmp_path, write_graph, capsys):
    src = write_pairs(tmp_path / "rec", n=2, left="L{:03d}.png", right="R{:03d}.png")
    status, err = run_cli(cams_graph(write_graph, f"folder: {q(src)}"), capsys)
    assert status == 2
    assert "cams: parameter 'left_pattern': no file matches 'left_{:04d}.png'" in err
    assert "L000.png, L001.png, R000.png, R001.png" in err and '"L{:03d}.png"' in err


def test_cli_first_frame_number_hint(tmp_path, write_graph, capsys):
    src = write_pairs(tmp_path / "rec", n=2, first=5)
    status, err = run_cli(cams_graph(write_graph, f"folder: {q(src)}"), capsys)
    assert status == 2 and "parameter 'first'" in err and "set first: 5" in err


def test_cli_gap_in_the_sequence(tmp_path, write_graph, capsys):
    src = write_pairs(tmp_path / "rec", n=5)
    os.remove(os.path.join(src, "right_0002.png"))
    status, err = run_cli(cams_graph(write_graph, f"folder: {q(src)}"), capsys)
    assert status == 2
    assert "cams: parameter 'right_pattern': frame 2 is missing: no file right_0002.png" in err
    assert "left_0002.png exists" in err and "frames up to 4 exist" in err


def test_cli_mismatched_left_right_sizes(tmp_path, write_graph, capsys):
    src = write_pairs(tmp_path / "rec", n=2)
    cv2.imwrite(os.path.join(src, "right_0000.png"), np.zeros((6, 10, 3), np.uint8))
    status, err = run_cli(cams_graph(write_graph, f"folder: {q(src)}"), capsys)
    assert status == 2
    assert "cams: parameter 'right_pattern': frame 0: left is 8x6x3" in err
    assert "but right is 10x6x3" in err and "same size" in err


def test_cli_odd_side_by_side_width(tmp_path, write_graph, capsys):
    folder = tmp_path / "sbs"
    folder.mkdir()
    cv2.imwrite(str(folder / "frame_0000.png"), np.zeros((4, 9, 3), np.uint8))
    status, err = run_cli(cams_graph(write_graph, f"folder: {q(folder)}, layout: side_by_side"),
                          capsys)
    assert status == 2 and "cams: parameter 'layout'" in err and "9 pixels wide" in err


def test_cli_odd_side_by_side_video_width(tmp_path, write_graph, capsys, monkeypatch):
    # OpenCV's writers crop odd sizes, so an odd-width video comes from a stand-in capture.
    class OddCapture:
        def __init__(self, name):
            pass

        def isOpened(self):
            return True

        def read(self):
            return True, np.zeros((8, 9, 3), np.uint8)

        def get(self, prop):
            return 2.0

        def release(self):
            pass

    from servolink.blocks.io import video_file
    monkeypatch.setattr(video_file.cv2, "VideoCapture", OddCapture)
    video = tmp_path / "odd.mp4"
    video.write_bytes(b"")
    path = graph(write_graph, {"vid": f"{{type: VideoFile, params: {{file: {q(video)}}}}}"}, [])
    status, err = run_cli(path, capsys)
    assert status == 2 and "vid: parameter 'layout'" in err and "9 pixels wide" in err


def test_video_writer_pads_odd_sizes_instead_of_cropping(tmp_path, capsys):
    block = make_block("VideoWriter", file=str(tmp_path / "odd.avi"))
    frame = np.full((7, 9, 3), 200, np.uint8)
    simulate(block, [(frame,)] * 2)
    block.stop()
    assert "padded with black to 10x8" in capsys.readouterr().err
    frames = read_video(tmp_path / "odd.avi")
    assert len(frames) == 2 and frames[0].shape == (8, 10, 3)
    assert abs(frames[0][:7, :9].mean() - 200) < 8


def test_cli_unopenable_and_missing_video(tmp_path, write_graph, capsys):
    fake = tmp_path / "notavideo.mp4"
    fake.write_text("this is not a video\n")
    path = graph(write_graph, {"vid": f"{{type: VideoFile, params: {{file: {q(fake)}}}}}"}, [])
    status, err = run_cli(path, capsys)
    assert status == 2 and "graph.yaml:4: vid: parameter 'file'" in err
    assert "notavideo.mp4" in err and ("cannot open" in err or "no frame can be decoded" in err)
    path = graph(write_graph, {"vid": "{type: VideoFile, params: {layout: two_files, "
                                      f"left_file: {q(tmp_path / 'l.mp4')}, right_file: "
                                      f"{q(fake)}}}}}"}, [])
    status, err = run_cli(path, capsys)
    assert status == 2 and "vid: parameter 'left_file': video" in err and "does not exist" in err


def test_cli_layout_parameter_mixups(tmp_path, write_graph, capsys):
    path = graph(write_graph, {"vid": f"{{type: VideoFile, params: {{left_file: {q(tmp_path)}}}}}"},
                 [])
    status, err = run_cli(path, capsys)
    assert status == 2 and "vid: parameter 'left_file': is for layout: two_files" in err
    status, err = run_cli(cams_graph(write_graph, f'folder: {q(tmp_path)}, pattern: "f{{}}.png"'),
                          capsys)
    assert status == 2 and "cams: parameter 'pattern': is for layout: side_by_side" in err


def test_datasheets():
    for name in ("ImageSequence", "VideoFile", "VideoWriter", "ImageWriter"):
        cls = registry.get(name)
        assert cls.family == "io" and f"type: {name}" in cls.doc()


def test_reference_feedthrough_by_hand():
    for name, ins in [("ImageSequence", {}), ("VideoFile", {}), ("VideoWriter", {"frame": "yes"}),
                      ("ImageWriter", {"image": "yes"}),
                      ("StepperSerial", {"steps": "yes", "aux": "no"})]:  # aux: sent by update()
        rows = reference_inputs(registry.get(name))
        assert "Default sample time: `inherit`." in block_reference(registry.get(name))
        assert {port: cells[1] for port, cells in rows.items()} == ins, name
    assert reference_inputs(registry.get("StepperSerial"))["aux"][0] == \
        "`aux` (optional, default none)"
