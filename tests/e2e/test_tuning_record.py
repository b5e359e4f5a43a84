"""POST /api/record and POST /api/save {"preview": true} over real HTTP (the console's
record button and its diff before Save), on a paused run stepped tick by tick.

TWO_GAINS: src is a constant 1.0 (a Sine of amplitude 0, bias 1), g1.y = 1.0 and
g2.y = 2.0 at every tick of 5 ms; a span recorded over ticks A .. A+4 holds exactly those
five ticks at times k * 0.005 s.
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("aiohttp")

from servolink.runtime.app.span_record import SpanRecorder  # noqa: E402
from servolink.runtime.build.compiler import compile_file  # noqa: E402
from tests.e2e.test_tuning_server import TWO_GAINS, Live  # noqa: E402


@pytest.fixture
def live(tmp_path):
    graph = tmp_path / "two_gains.yaml"
    graph.write_text(TWO_GAINS)
    # the recorder `servolink run --tune` gives the server (runtime/app/cli.py)
    session = Live(compile_file(str(graph)), start_paused=True, recorder=SpanRecorder,
                   record_folder=str(tmp_path / "records"))
    session.graph = graph
    yield session
    session.runner.stop()
    session.server.close()


def test_a_recorded_span_holds_exactly_its_ticks(live):
    status, started = live.request("/api/record", {"action": "start", "format": "npz"})
    assert status == 200 and started["recording"] is True
    first = started["from_tick"]
    status, stats = live.request("/api/stats")
    assert stats["recording"] == {"format": "npz", "from_tick": first, "to_tick": first - 1}
    for _ in range(5):
        assert live.request("/api/run", {"action": "step"})[0] == 200
    status, stopped = live.request("/api/record", {"action": "stop"})
    assert status == 200, stopped
    assert (stopped["from_tick"], stopped["to_tick"]) == (first, first + 4)
    log = np.load(stopped["file"])
    ticks = range(first, first + 5)
    for name, value in (("g1.y", 1.0), ("g2.y", 2.0)):
        np.testing.assert_array_equal(log[f"time:{name}"], [k * 0.005 for k in ticks])
        np.testing.assert_array_equal(log[name], [value] * 5)
    assert live.request("/api/stats")[1]["recording"] is None


@pytest.mark.parametrize("body, status, part", [
    ({"action": "start", "format": "xlsx"}, 422, "unknown format"),
    ({"action": "start", "format": "npz", "images": ["g1.y"]}, 422, "not an image"),
    ({"action": "start", "format": "recording"}, 422, "no image source"),
    ({"action": "stop"}, 409, "no recording is running"),
    ({"action": "rewind"}, 400, "what to do"),
])
def test_bad_record_requests_say_what_is_wrong(live, body, status, part):
    got, reply = live.request("/api/record", body)
    assert got == status and part in reply["error"], reply


def test_a_second_start_is_refused(live):
    assert live.request("/api/record", {"action": "start", "format": "csv"})[0] == 200
    status, reply = live.request("/api/record", {"action": "start", "format": "csv"})
    assert status == 409 and "running already" in reply["error"]


def test_save_preview_gives_the_diff_and_writes_nothing(live):
    assert live.request("/api/params", {"set": {"g1.k": 3.0}})[0] == 202  # paused: staged
    live.request("/api/run", {"action": "step"})
    before = live.graph.read_text()
    status, preview = live.request("/api/save", {"preview": True})
    assert status == 200 and preview["changed"] == ["g1.k"] and preview["backup"] is None
    changed = [line for line in preview["diff"].splitlines()[2:] if line[:1] in "+-"]
    # the flow mapping's one value, replaced where it stands (save.py)
    assert changed == ["-  g1: {type: Gain, params: {k: 1.0}}",
                       "+  g1: {type: Gain, params: {k: 3.0}}"]
    assert live.graph.read_text() == before
    assert live.request("/api/save", {"preview": "yes"})[0] == 422
