"""The tuning console in a real headless Chromium (issue 19, Part 2): what a user hit.

One `servolink run graphs/red_object_localization.yaml --tune` for the module (a copy of
graphs/, see test_dashboard_browser.Server); each test puts back what it changed. The
expected values come from the graph file (hfov 60, sat [100, 255] with its declared
0..255, the rig's first object {color: red, radius_m: 0.02, position_m: [0.3, 0.08,
0.08]}) and from the server itself, asked as a client that is no browser.
Scope features: test_console_scopes.py; restart and stop: test_console_restart.py.
"""
from __future__ import annotations

import pytest

from tests.e2e.test_dashboard_browser import GRAPH, SAT_ROW, Server, _open, _run

pytestmark = pytest.mark.browser

HFOV = '.param[data-names="localize.hfov_deg"]'


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = Server(tmp_path_factory.mktemp("console"))
    yield srv
    srv.close()


@pytest.fixture
def page(browser, server):
    page, problems = _open(browser, server.url + "/")
    page.wait_for_selector(SAT_ROW)
    posts: list[str] = []
    page.on("request", lambda r: posts.append(r.post_data or "")
            if r.method == "POST" and r.url.endswith("/api/params") else None)
    page.posts = posts
    yield page
    page.close()
    assert not problems, problems


def _open_block(page, block: str) -> None:
    group = page.locator(f'details[data-block="{block}"]')
    if group.get_attribute("open") is None:
        group.locator("> summary").click()


def _enter(page, selector: str, text: str) -> None:
    field = page.locator(selector)
    field.fill(text)
    field.press("Enter")


def _wait_text(page, selector: str, part: str) -> None:
    page.wait_for_function("([s, part]) => { const n = document.querySelector(s);"
                           " return n && n.textContent.includes(part); }", arg=[selector, part])


def _error_shown(page, row: str) -> str:
    page.wait_for_function("s => { const e = document.querySelector(s + ' .param-error');"
                           " return e && !e.classList.contains('hidden') && e.textContent; }",
                           arg=row)
    return page.locator(f"{row} .param-error").inner_text()


def _no_error(page, row: str) -> None:
    page.wait_for_function("s => document.querySelector(s + ' .param-error')"
                           ".classList.contains('hidden')", arg=row)


def test_text_in_a_number_field_is_refused_visibly_and_never_sent(page, server):
    _open_block(page, "localize")
    _enter(page, f"{HFOV} input.num", "abc")
    assert '"abc" is not a number' in _error_shown(page, HFOV)
    assert page.locator("#last-ack").inner_text().startswith("not sent:")
    assert "applied" not in page.locator("#last-ack").inner_text()
    assert page.posts == []  # nothing went to the server
    assert server.request("/api/params?names=localize.hfov_deg")["values"] == \
        {"localize.hfov_deg": 60}


def test_a_half_empty_pair_is_refused_and_the_other_end_not_dropped_silently(page, server):
    _enter(page, f"{SAT_ROW} input.lo.num", "")
    assert "the lower bound is empty" in _error_shown(page, SAT_ROW)
    # an edit of the other end while one is empty: refused at the field too, not sent
    _enter(page, f"{SAT_ROW} input.hi.num", "200")
    assert "the lower bound is empty" in _error_shown(page, SAT_ROW)
    ack = page.locator("#last-ack").inner_text()
    assert ack.startswith("not sent:") and "applied" not in ack
    assert page.posts == []
    assert server.request("/api/params?names=detect_left.sat")["values"] == \
        {"detect_left.sat": [100, 255]}
    # both ends numbers again: sent and applied, the error gone
    with page.expect_response(lambda r: r.url.endswith("/api/params")
                              and r.request.method == "POST"):
        _enter(page, f"{SAT_ROW} input.lo.num", "100")
    _wait_text(page, "#last-ack", "applied at tick")
    _no_error(page, SAT_ROW)
    assert server.request("/api/params?names=detect_left.sat")["values"] == \
        {"detect_left.sat": [100, 200]}
    with page.expect_response(lambda r: r.url.endswith("/api/params")
                              and r.request.method == "POST"):
        _enter(page, f"{SAT_ROW} input.hi.num", "255")
    _wait_text(page, "#last-ack", "applied at tick")


def test_a_refused_value_never_stretches_the_slider_and_the_bounds_show(page, server):
    row = page.locator(SAT_ROW)
    scale = (row.locator(".scale-lo").first, row.locator(".scale-hi").first)
    assert [s.inner_text() for s in scale] == ["0", "255"]  # sat's declared 0..255
    for field, text in (("lo", "-20"), ("hi", "300")):
        with page.expect_response(lambda r: r.url.endswith("/api/params")
                                  and r.request.method == "POST") as info:
            _enter(page, f"{SAT_ROW} input.{field}.num", text)
        assert info.value.status == 422  # the declared bounds refuse it
        _error_shown(page, SAT_ROW)
        page.wait_for_function("s => document.querySelector(s + ' input.lo.num').value === '100'"
                               " && document.querySelector(s + ' input.hi.num').value === '255'",
                               arg=SAT_ROW)
        for handle in ("lo", "hi"):
            slider = row.locator(f"input.{handle}[type=range]")
            assert (slider.get_attribute("min"), slider.get_attribute("max")) == ("0", "255")
        assert [s.inner_text() for s in scale] == ["0", "255"]


def test_statuses_follow_what_happened(page, server):
    # an error, then a good change elsewhere: the old error does not stay
    _open_block(page, "localize")
    _enter(page, f"{HFOV} input.num", "500")
    _error_shown(page, HFOV)
    with page.expect_response(lambda r: r.url.endswith("/api/params")
                              and r.request.method == "POST"):
        page.locator(f"{SAT_ROW} input.lo[type=range]").fill("110")
    _wait_text(page, "#last-ack", "applied at tick")
    _no_error(page, HFOV)
    # staged while paused: "applies at the next step", then applied once it is in force
    assert _run(page, "#btn-pause")["state"] == "paused"
    with page.expect_response(lambda r: r.url.endswith("/api/params")
                              and r.request.method == "POST") as info:
        page.locator(f"{SAT_ROW} input.lo[type=range]").fill("100")
    assert info.value.status == 202
    version = info.value.json()["version"]
    _wait_text(page, "#last-ack", "applies at the next step")
    stepped = _run(page, "#btn-step")
    _wait_text(page, "#last-ack", f"applied (v{version} in force at tick {stepped['tick']})")
    assert server.request("/api/params?names=detect_left.sat")["values"] == \
        {"detect_left.sat": [100, 255]}
    assert _run(page, "#btn-resume")["state"] == "running"


def test_a_change_from_another_client_shows_beside_the_focused_field(page, server):
    _open_block(page, "localize")
    field = page.locator(f"{HFOV} input.num")
    note = page.locator(f"{HFOV} .remote-note")
    field.click()
    field.fill("45")  # typed, not sent
    server.request("/api/params", {"set": {"localize.hfov_deg": 50}})
    note.wait_for(state="visible")
    assert "changed elsewhere to 50" in note.inner_text()
    assert field.input_value() == "45"  # what the user types stays
    field.press("Escape")  # take the other client's value
    page.wait_for_function("s => document.querySelector(s).value === '50'",
                           arg=f"{HFOV} input.num")
    note.wait_for(state="hidden")
    assert page.posts == []
    # focused without typing: leaving the field takes the new value
    field.click()
    server.request("/api/params", {"set": {"localize.hfov_deg": 60}})
    note.wait_for(state="visible")
    assert field.input_value() == "50"
    page.locator("#params .group-title").first.click()  # the keyboard leaves the field
    page.wait_for_function("s => document.querySelector(s).value === '60'",
                           arg=f"{HFOV} input.num")
    assert page.posts == []


def test_save_shows_the_diff_before_it_writes(page, server):
    graph = server.workdir / GRAPH
    before = graph.read_text()
    with page.expect_response(lambda r: r.url.endswith("/api/params")
                              and r.request.method == "POST"):
        page.locator(f"{SAT_ROW} input.lo[type=range]").fill("130")
    _wait_text(page, "#last-ack", "applied at tick")
    page.locator("#btn-save").click()
    page.locator("#save-diff").wait_for(state="visible")
    # the graph's two camera instances have no params: of their own yet, so each gets one
    # (save.py adds it under the instance); nothing of the file is removed
    added = page.locator("#save-diff-text .add").all_inner_texts()
    assert [line.rstrip("\n") for line in added] == ["+    params:", "+      sat: [130, 255]"] * 2
    assert page.locator("#save-diff-text .del").count() == 0
    assert "detect_left.sat" in page.locator("#save-diff-title").inner_text()
    assert graph.read_text() == before  # nothing written yet
    page.locator("#btn-save-cancel").click()
    page.locator("#save-diff").wait_for(state="hidden")
    assert graph.read_text() == before
    page.locator("#btn-save").click()
    page.locator("#btn-save-confirm").click()
    _wait_text(page, "#save-result", "Saved to")
    assert "sat: [130, 255]" in graph.read_text()
    with page.expect_response(lambda r: r.url.endswith("/api/params")
                              and r.request.method == "POST"):
        page.locator(f"{SAT_ROW} input.lo[type=range]").fill("100")
    _wait_text(page, "#last-ack", "applied at tick")


def test_fps_is_the_running_rate_right_after_pause_and_resume(page, server):
    """The graph runs at 10 Hz. Before the fix the rate came from the last 50 ticks'
    stamps, the pause inside them: 49 intervals over 4.9 s + the pause (>= 2 s, the
    page shows 0.0 by then), at most 7.1 for the 49 ticks after the resume."""
    paused = _run(page, "#btn-pause")
    page.wait_for_function("() => document.querySelector('#stat-fps').textContent === '0.0'")
    _run(page, "#btn-resume")
    tick, fps = page.wait_for_function(
        "t => { const tick = +document.querySelector('#stat-tick').textContent;"
        " return tick >= t + 5 && [tick, +document.querySelector('#stat-fps').textContent]; }",
        arg=paused["tick"], timeout=30_000).json_value()
    assert tick < paused["tick"] + 49, "the page read the rate too late to tell"
    assert fps >= 8.0, fps


def test_fixed_parameters_show_their_values(page):
    _open_block(page, "rig")
    fixed = page.locator('details[data-block="rig"] .fixed').inner_text()
    assert "[object Object]" not in fixed
    assert "objects = [{color: red, radius_m: 0.02, position_m: [0.3, 0.08, 0.08]}" in fixed
    assert "resolution = [320, 240]" in fixed


def test_a_390_px_phone_has_no_sideways_scroll_and_the_parameters_first(browser, server):
    page = browser.new_page(viewport={"width": 390, "height": 844})
    try:
        page.goto(server.url + "/")
        page.wait_for_selector(SAT_ROW)
        page.wait_for_selector(".scope canvas")
        _open_block(page, "localize")
        widths = page.evaluate("() => [document.documentElement.scrollWidth,"
                               " document.body.scrollWidth]")
        assert max(widths) <= 390, widths
        params = page.locator(".params-card").bounding_box()
        preview = page.locator(".preview-card").bounding_box()
        assert params["y"] < preview["y"]
        assert params["x"] >= 0 and params["x"] + params["width"] <= 390
    finally:
        page.close()
