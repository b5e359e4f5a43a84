"""`--log FILE.mcap`: signals and images in MCAP, read back with the mcap package's reader.

Hand-made logs give the expected messages directly (each value, its model time in ns,
its units); the CLI runs are checked against the same run's .npz log (np.load, a writer
that shares nothing with the MCAP one) and against units written in the blocks' Out
declarations (DisparityLocalization.xyz in m).
"""
import base64
import json

import cv2
import numpy as np
import pytest

from servolink.runtime.app.cli import main
from servolink.runtime.run.signal_log import write_log
from tests.paths import REPO

pytest.importorskip("mcap", reason="the mcap extra: pip install -e '.[mcap]'")
from mcap.reader import make_reader  # noqa: E402


def _read(path) -> dict:
    """topic -> {"schema", "encoding", "metadata", "messages": [(log_time, json)]}."""
    topics: dict = {}
    with open(path, "rb") as handle:
        for schema, channel, message in make_reader(handle).iter_messages():
            entry = topics.setdefault(channel.topic, {
                "schema": schema.name, "schema_data": json.loads(schema.data),
                "encoding": channel.message_encoding, "metadata": dict(channel.metadata),
                "messages": []})
            entry["messages"].append((message.log_time, json.loads(message.data)))
    return topics


def test_numeric_signals_keep_their_times_values_and_units(tmp_path):
    path = tmp_path / "run.mcap"
    recorded = {
        "pid.u": (np.array([0.0, 0.01, 0.02]), [0.5, -1.25, float("nan")]),
        "counter.count": (np.array([0.0, 1.0]), [np.int64(3), np.int64(4)]),
        "localize.xyz": (np.array([0.1]), [np.array([[0.3, 0.08, 0.08], [0.45, -0.05, 0.019]])]),
        "counter.hit": (np.array([2.5]), [np.bool_(True)]),
    }
    signals = {"pid.u": {"kind": "scalar", "units": "V"},
               "localize.xyz": {"kind": "array", "units": "m"}}
    write_log(str(path), recorded, signals)
    topics = _read(path)
    assert sorted(topics) == ["/counter.count", "/counter.hit", "/localize.xyz", "/pid.u"]
    u = topics["/pid.u"]
    assert u["encoding"] == "json" and u["schema"] == "pid.u"
    assert u["metadata"] == {"units": "V", "kind": "scalar"}
    assert u["schema_data"]["properties"]["value"]["description"] == "[V]"
    # log times: model time in ns (0.01 s = 10 000 000 ns); NaN (not JSON) becomes null
    assert [t for t, _ in u["messages"]] == [0, 10_000_000, 20_000_000]
    assert [m["value"] for _, m in u["messages"]] == [0.5, -1.25, None]
    assert u["messages"][1][1]["timestamp"] == {"sec": 0, "nsec": 10_000_000}
    count = topics["/counter.count"]["messages"]
    assert [(t, m["value"]) for t, m in count] == [(0, 3), (1_000_000_000, 4)]
    assert count[1][1]["timestamp"] == {"sec": 1, "nsec": 0}
    assert topics["/counter.count"]["metadata"]["units"] == ""  # not declared
    assert topics["/counter.hit"]["messages"] == [(2_500_000_000, {
        "timestamp": {"sec": 2, "nsec": 500_000_000}, "value": True})]
    xyz = topics["/localize.xyz"]
    assert xyz["metadata"]["units"] == "m"
    assert xyz["messages"][0][1]["value"] == [[0.3, 0.08, 0.08], [0.45, -0.05, 0.019]]


def test_images_are_foxglove_compressed_jpeg(tmp_path):
    # two frames of flat 16 x 16 colour tiles (BGR): JPEG keeps the inside of a flat tile
    # within a few levels (its edges blur with the chroma subsampling), so each decoded
    # tile's middle 8 x 8 is its colour
    first = np.zeros((32, 48, 3), np.uint8)
    first[:16, :16] = (255, 0, 0)
    first[16:, 32:] = (0, 0, 255)
    second = np.full((32, 48, 3), 128, np.uint8)
    path = tmp_path / "images.mcap"
    write_log(str(path), {"overlay.image": (np.array([0.0, 0.1]), [first, second])},
              {"overlay.image": {"kind": "image", "units": ""}})
    topic = _read(path)["/overlay.image"]
    assert topic["schema"] == "foxglove.CompressedImage"
    assert topic["schema_data"]["properties"]["data"]["contentEncoding"] == "base64"
    assert [t for t, _ in topic["messages"]] == [0, 100_000_000]
    for (_, message), sent in zip(topic["messages"], [first, second]):
        assert message["format"] == "jpeg" and message["frame_id"] == "overlay.image"
        jpeg = base64.b64decode(message["data"])
        assert jpeg[:2] == b"\xff\xd8"  # a JPEG's start-of-image marker
        got = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        assert got.shape == sent.shape
        for rows, cols in [(slice(4, 12), slice(4, 12)), (slice(20, 28), slice(36, 44)),
                           (slice(4, 12), slice(20, 28))]:
            assert np.abs(got[rows, cols].astype(int).mean((0, 1))
                          - sent[rows, cols].astype(int).mean((0, 1))).max() < 6


def test_cli_log_mcap_matches_the_npz_log_of_the_same_run(tmp_path, monkeypatch):
    """pid_first_order for 40 ticks, logged twice: every MCAP value equals the .npz one."""
    monkeypatch.chdir(tmp_path)
    graph = f"{REPO}/graphs/pid_first_order.yaml"
    assert main(["run", graph, "--steps", "40", "--log", "run.npz"]) == 0
    assert main(["run", graph, "--steps", "40", "--log", "run.mcap"]) == 0
    npz = np.load(tmp_path / "run.npz")
    topics = _read(tmp_path / "run.mcap")
    names = [k for k in npz.files if not k.startswith(("time:", "length:"))]
    assert "pid.u" in names and "plant.y" in names
    for name in names:
        messages = topics["/" + name]["messages"]
        assert [t for t, _ in messages] == [round(t * 1e9) for t in npz[f"time:{name}"]]
        np.testing.assert_array_equal([m["value"] for _, m in messages], npz[name])


def test_cli_log_mcap_with_images_and_declared_units(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    graph = f"{REPO}/graphs/red_object_localization.yaml"
    assert main(["run", graph, "--steps", "2", "--signals",
                 "localize.xyz,overlay.image", "--log", "run.mcap"]) == 0
    topics = _read(tmp_path / "run.mcap")
    assert topics["/localize.xyz"]["metadata"]["units"] == "m"  # DisparityLocalization's Out
    assert topics["/overlay.image"]["schema"] == "foxglove.CompressedImage"
    assert [t for t, _ in topics["/overlay.image"]["messages"]] == [0, 100_000_000]
    xyz = topics["/localize.xyz"]["messages"][0][1]["value"]
    assert len(xyz) == 5 and all(len(row) == 3 for row in xyz)  # the graph's five balls
