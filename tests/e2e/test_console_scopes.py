"""The console's scopes and record button in a real headless Chromium (issue 19).

One `servolink run graphs/red_object_localization.yaml --tune` for the module. The graph's
signals give the expected values: counter.count is the thesis counter, 0 .. 4 at 1 Hz
(a step once a second); localize.count is 5 (five red balls); localize.xyz is in m
(DisparityLocalization's Out declaration). A scope says what it shows in its
data-window-start / data-window-end attributes (model time, s) and exports it as CSV;
the tests compare the page's readings with that export and with the files the record
button writes (np.load, the mcap reader).
"""
from __future__ import annotations

import csv
import io
import subprocess

import cv2
import numpy as np
import pytest

from tests.e2e.test_dashboard_browser import GRAPH, SAT_ROW, Server, _open, _servolink

pytestmark = pytest.mark.browser

LEFT, RIGHT = 46, 8  # the scope canvas's plot margins (app.js Scope.draw)
BLUE = np.array([37, 99, 235])  # the first series colour, #2563eb


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = Server(tmp_path_factory.mktemp("scopes"))
    yield srv
    srv.close()


@pytest.fixture
def page(browser, server):
    page, problems = _open(browser, server.url + "/")
    page.wait_for_selector(SAT_ROW)
    yield page
    page.close()
    assert not problems, problems


def _scope(page, signal: str, seconds: float = 3.0):
    """The scope of `signal` (added if needed), once it holds `seconds` of samples (a
    scope added as the run starts shows 5 s, filling from the left)."""
    scope = page.locator(f'.scope[data-signal="{signal}"]')
    if scope.count() == 0:
        page.locator("#scope-add").select_option(signal)
    page.wait_for_function("([s, secs]) => { const n = document.querySelector("
                           "`.scope[data-signal=\"${s}\"]`); return n &&"
                           " +n.dataset.windowEnd - +n.dataset.samplesFrom >= secs; }",
                           arg=[signal, seconds], timeout=30_000)
    return scope


def _window(scope) -> tuple[float, float]:
    """The window as last drawn: after two animation frames, a change is drawn."""
    scope.page.evaluate("() => new Promise((done) => requestAnimationFrame("
                        "() => requestAnimationFrame(done)))")
    return float(scope.get_attribute("data-window-start")), \
        float(scope.get_attribute("data-window-end"))


def _csv(page, scope) -> list[tuple[str, float, str]]:
    with page.expect_download() as info:
        scope.locator("button.csv").click()
    text = open(info.value.path()).read()
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["signal", "time", "value"]
    return [(name, float(t), value) for name, t, value in rows[1:]]


def _freeze(scope) -> tuple[float, float]:
    scope.locator("button.freeze").click()
    scope.page.wait_for_function("n => n.classList.contains('frozen')", arg=scope.element_handle())
    return _window(scope)


def _ticks_pass(page, count: int) -> None:
    now = int(page.locator("#stat-tick").inner_text())
    page.wait_for_function("t => +document.querySelector('#stat-tick').textContent >= t",
                           arg=now + count, timeout=30_000)


def _canvas_box(scope) -> dict:
    """The canvas's box on the page, scrolled into view (the pointer works there only)."""
    canvas = scope.locator("canvas")
    canvas.scroll_into_view_if_needed()
    return canvas.bounding_box()


def _plot_x(scope, fraction: float) -> float:
    """A page x inside the plot, `fraction` of the way from its left edge."""
    box = _canvas_box(scope)
    return box["x"] + LEFT + fraction * (box["width"] - LEFT - RIGHT)


def test_a_discrete_signal_is_drawn_as_steps(page):
    """counter.count steps by 1 once a second and the watch samples it every 0.1 s. Zoomed
    to about 1.2 s (a step always inside), a line from sample to sample would climb over
    0.1 s (about 50 px): a column would hold a few pixels of the series. Sample and hold
    draws the step as one vertical segment: a column holding most of the lane's height."""
    scope = _scope(page, "counter.count", 8.0)
    start, end = _freeze(scope)
    clicks = int(np.log((end - start) / 1.05) / np.log(1.5))  # to 1.05 .. 1.6 s
    for _ in range(clicks):
        scope.locator("button.zoom-in").click()
    zoomed = _window(scope)
    assert zoomed[1] - zoomed[0] == pytest.approx((end - start) / 1.5 ** clicks, rel=1e-6)
    canvas = scope.locator("canvas")
    pixels = np.array(page.evaluate(
        "c => Array.from(c.getContext('2d').getImageData(0, 0, c.width, c.height).data)",
        canvas.element_handle()), dtype=int).reshape(
        int(canvas.get_attribute("height")), int(canvas.get_attribute("width")), 4)[..., :3]
    lane = pixels[6:120 - 14, LEFT:-RIGHT]  # one lane: 120 px high, its plot 6 .. 106
    blue = np.abs(lane - BLUE).sum(axis=2) < 90
    extents = [np.ptp(np.nonzero(col)[0]) for col in blue.T if col.any()]
    assert len(extents) > 100  # the series crosses the plot
    # The y range holds the values of the window and of one span before it: 2.1 to 3.2 s
    # of a counter stepping once a second, so up to four values and a step of at least
    # 0.84 / 3 of the plot (about 28 px; the colour test trims its anti-aliased ends, 22 px
    # seen). A line from sample to sample would put a step's height over about 50 columns,
    # 1 px each.
    assert max(extents) > 0.15 * lane.shape[0], max(extents)
    # and holds its value in between: most columns are a flat line (a few pixels)
    assert np.median(extents) <= 3


def test_the_cursor_reads_the_value_held_at_its_time(page):
    scope = _scope(page, "counter.count", 5.0)
    start, end = _freeze(scope)
    box = _canvas_box(scope)
    page.mouse.move(_plot_x(scope, 0.6), box["y"] + 50)
    cursor = scope.locator(".scope-cursor")
    cursor.wait_for(state="visible")
    page.wait_for_function("n => n.dataset.t", arg=cursor.element_handle())
    t = float(cursor.get_attribute("data-t"))
    assert t == pytest.approx(start + 0.6 * (end - start), abs=(end - start) / 200)  # 1 px
    text = cursor.inner_text()
    assert text.startswith(f"t = {t:.5g} s") or text.startswith("t = ")
    held = [row for row in _csv(page, scope) if row[1] <= t][-1]  # sample and hold
    assert f"counter.count = {held[2]} (since {held[1]:.6g} s)" in text, (text, held)


def test_freeze_holds_the_display_while_the_run_goes_on(page):
    scope = _scope(page, "localize.count", 3.0)
    frozen = _freeze(scope)
    _ticks_pass(page, 20)
    assert _window(scope) == frozen  # the display holds
    assert all(t <= frozen[1] for _, t, _ in _csv(page, scope))
    scope.locator("button.freeze").click()  # back to live
    page.wait_for_function("([n, end]) => +n.dataset.windowEnd > end + 1.5",
                           arg=[scope.element_handle(), frozen[1]])
    # the samples kept coming while frozen (the watch sends about one every 0.1 s)
    times = [t for _, t, _ in _csv(page, scope) if frozen[1] < t <= frozen[1] + 1.5]
    assert len(times) >= 10, times


def test_zoom_and_pan_move_the_window(page):
    scope = _scope(page, "localize.count", 6.0)
    start, end = _freeze(scope)
    span, middle = end - start, (start + end) / 2
    scope.locator("button.zoom-in").click()  # about the middle
    s2, e2 = _window(scope)
    assert e2 - s2 == pytest.approx(span / 1.5, rel=1e-9)
    assert (s2 + e2) / 2 == pytest.approx(middle, rel=1e-9)
    scope.locator("button.zoom-out").click()
    s3, e3 = _window(scope)
    assert e3 - s3 == pytest.approx(span, rel=1e-9)
    # the wheel zooms about the time under the pointer
    box = _canvas_box(scope)
    x, y = _plot_x(scope, 0.25), box["y"] + 50
    page.mouse.move(x, y)
    under = float(scope.locator(".scope-cursor").get_attribute("data-t"))
    page.mouse.wheel(0, 100)  # out: the window 1.25 x longer
    s4, e4 = _window(scope)
    assert e4 - s4 == pytest.approx(1.25 * span, rel=1e-9)
    assert s4 + 0.25 * (e4 - s4) == pytest.approx(under, abs=(e4 - s4) / 200)
    # a drag pans: 120 px to the right shows earlier times
    width = box["width"] - LEFT - RIGHT
    page.mouse.down()
    page.mouse.move(x + 60, y)
    page.mouse.move(x + 120, y)
    page.mouse.up()
    s5, e5 = _window(scope)
    assert e5 - s5 == pytest.approx(e4 - s4, rel=1e-9)
    assert e5 == pytest.approx(e4 - 120 / width * (e4 - s4), abs=(e4 - s4) / 100)


def test_units_from_the_block_and_several_signals_in_one_scope(page):
    xyz = _scope(page, "localize.xyz", 1.0)
    assert "[m]" in xyz.locator(".scope-name").inner_text()  # DisparityLocalization's Out
    box = _canvas_box(xyz)
    page.mouse.move(_plot_x(xyz, 0.5), box["y"] + 30)
    page.wait_for_function("n => n.querySelector('.scope-cursor').textContent"
                           ".includes(' m (since')", arg=xyz.element_handle())
    scope = _scope(page, "localize.count", 2.0)
    scope.locator("select.scope-add-signal").select_option("counter.count")
    page.wait_for_function("n => n.dataset.signals === 'localize.count counter.count'",
                           arg=scope.element_handle())
    page.wait_for_function("n => n.querySelectorAll('.legend-item').length === 2",
                           arg=scope.element_handle())
    assert scope.locator(".legend-item").all_inner_texts() == ["localize.count", "counter.count"]
    _ticks_pass(page, 10)
    rows = _csv(page, scope)
    assert {name for name, _, _ in rows} == {"localize.count", "counter.count"}
    assert {value for name, _, value in rows if name == "localize.count"} == {"5"}
    assert {value for name, _, value in rows if name == "counter.count"} <= set("01234")


def test_a_level_crossing_triggers_one_capture(page):
    """Rising through 2.5: counter.count goes 2 -> 3 once in each 5 s cycle. The capture
    shows a quarter of the window before the crossing and three quarters after, then
    stays while the run goes on."""
    scope = _scope(page, "counter.count", 4.0)
    scope.locator("button.zoom-in").click()  # a shorter window: a shorter wait for it
    scope.locator("select.trigger-mode").select_option("rising")
    scope.locator("input.trigger-level").fill("2.5")
    scope.locator("button.arm").click()
    page.wait_for_function("n => n.dataset.captured", arg=scope.element_handle(),
                           timeout=60_000)
    at = float(scope.get_attribute("data-captured"))
    start, end = _window(scope)
    assert start == pytest.approx(at - 0.25 * (end - start), abs=1e-9)
    assert end == pytest.approx(at + 0.75 * (end - start), abs=1e-9)
    rows = [(t, float(v)) for _, t, v in _csv(page, scope)]
    i = [t for t, _ in rows].index(at)
    assert rows[i][1] >= 2.5 > rows[i - 1][1]  # the first sample past the level
    _ticks_pass(page, 15)
    assert _window(scope) == (start, end)  # one shot: it does not trigger again
    assert "captured" in scope.locator(".scope-status").inner_text()


def test_png_export_is_the_canvas(page):
    scope = _scope(page, "localize.count", 1.0)
    _freeze(scope)
    with page.expect_download() as info:
        scope.locator("button.png").click()
    data = open(info.value.path(), "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    canvas = scope.locator("canvas")
    assert image.shape[:2] == (int(canvas.get_attribute("height")),
                               int(canvas.get_attribute("width")))
    assert (np.abs(image[10:100, LEFT:-RIGHT].astype(int) - BLUE[::-1]).sum(axis=2) < 90).any()


def _record(page, fmt: str) -> dict:
    page.locator("#record-format").select_option(fmt)
    with page.expect_response(lambda r: r.url.endswith("/api/record")) as started:
        page.locator("#btn-record").click()
    first = started.value.json()["from_tick"]
    page.wait_for_function("t => document.querySelector('#btn-record').textContent"
                           ".includes('from tick ' + t)", arg=first)
    page.wait_for_function("t => +document.querySelector('#stat-tick').textContent >= t",
                           arg=first + 12, timeout=30_000)
    with page.expect_response(lambda r: r.url.endswith("/api/record")) as stopped:
        page.locator("#btn-record").click()
    reply = stopped.value.json()
    page.wait_for_function("() => document.querySelector('#record-result').textContent"
                           ".startsWith('Recorded ticks')")
    assert page.locator("#record-result .record-file").inner_text() == reply["file"]
    assert reply["from_tick"] == first and reply["to_tick"] >= first + 11
    return reply


def test_record_writes_the_log_of_a_span(page):
    reply = _record(page, "npz")
    log = np.load(reply["file"])
    ticks = range(reply["from_tick"], reply["to_tick"] + 1)
    # every 0.1 s signal at each tick of the span, its time k * 0.1 s as the run's clock
    np.testing.assert_array_equal(log["time:localize.count"], [k / 10 for k in ticks])
    np.testing.assert_array_equal(log["localize.count"], 5)
    # the 1 Hz counter at its own hits only: the ticks of the span that are whole seconds
    np.testing.assert_array_equal(log["time:counter.count"],
                                  [k / 10 for k in ticks if k % 10 == 0])
    assert "overlay.image" not in log.files  # images only into .mcap


def test_record_to_mcap_takes_the_preview_image(page):
    from mcap.reader import make_reader  # the mcap extra (in the test extra)
    reply = _record(page, "mcap")
    topics: dict = {}
    with open(reply["file"], "rb") as handle:
        for schema, channel, _message in make_reader(handle).iter_messages():
            entry = topics.setdefault(channel.topic, [schema.name, dict(channel.metadata), 0])
            entry[2] += 1
    ticks = reply["to_tick"] - reply["from_tick"] + 1
    assert topics["/overlay.image"][0] == "foxglove.CompressedImage"
    assert topics["/overlay.image"][2] == ticks
    assert topics["/localize.xyz"][1]["units"] == "m"
    assert topics["/localize.count"][2] == ticks


def test_record_a_replayable_recording(page, server):
    """Format "recording" writes what --record writes; `servolink run --replay` plays it
    from its first tick. The rig's frames are the recorded ones (lossless PNG), so the
    replayed localisation is, tick for tick, the one the span logged."""
    reply = _record(page, "recording")
    folder = reply["file"]
    ticks = reply["to_tick"] - reply["from_tick"] + 1
    done = subprocess.run(_servolink() + ["run", GRAPH, "--replay", folder, "--log",
                                          "out/replayed.npz"],
                          cwd=server.workdir, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    replayed = np.load(server.workdir / "out" / "replayed.npz")
    recorded = np.load(f"{folder}/signals.npz")
    assert len(replayed["localize.xyz"]) == ticks  # the replay ends with the recording
    np.testing.assert_array_equal(replayed["localize.xyz"], recorded["localize.xyz"])
    np.testing.assert_array_equal(recorded["time:localize.xyz"],
                                  [k / 10 for k in range(reply["from_tick"],
                                                         reply["to_tick"] + 1)])
