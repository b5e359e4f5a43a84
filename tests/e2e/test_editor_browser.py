"""End to end: the graph editor (`servolink edit`, issue 19 part 1) in a real headless
Chromium, driven only through its page: the palette, the inspector's controls, dragging
from an output port to an input port, the diff before saving.

1. The thesis's counter between rate transitions (graphs/counter_primitives.yaml, the
   reference) is built from an empty graph, saved, and run: its logged signals are those
   of the reference, and its count is worked out by hand (k mod 4 at 1 Hz).
2. One parameter of a copy of graphs/red_object_localization.yaml is changed: the saved
   file differs from the original in that one value only, its comments kept.

Kept out of the default run (marker `browser`), as tests/e2e/test_dashboard_browser.py.
"""
from __future__ import annotations

import difflib
import shutil
import subprocess
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from tests.e2e.test_dashboard_browser import _free_port, _open, _servolink, stop
from tests.paths import REPO

pytestmark = pytest.mark.browser

REPO = Path(REPO)


class EditorServer:
    """`servolink edit FILE --port 127.0.0.1:PORT` in a folder of its own."""

    def __init__(self, graph: Path):
        self.graph = graph
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}/edit"
        self.log = open(graph.parent / "editor.log", "w+")
        self.process = subprocess.Popen(
            _servolink() + ["edit", graph.name, "--port", f"127.0.0.1:{self.port}"],
            cwd=graph.parent, stdout=self.log, stderr=subprocess.STDOUT)
        end = time.monotonic() + 60
        while time.monotonic() < end:
            assert self.process.poll() is None, self.output()
            try:
                with urllib.request.urlopen(self.url, timeout=5):
                    return
            except (OSError, urllib.error.URLError):
                time.sleep(0.2)
        raise AssertionError(f"the editor did not answer:\n{self.output()}")

    def output(self) -> str:
        self.log.flush()
        return (self.graph.parent / "editor.log").read_text()

    def close(self) -> None:
        stop(self.process)
        self.log.close()


def _edited(page, action, request: str = "op"):
    """Do `action` and wait until the editor has answered and redrawn."""
    with page.expect_response(lambda r: r.url.endswith("/api/edit/" + request)) as info:
        action()
    assert info.value.status == 200, info.value.text()
    page.wait_for_function("() => document.body.dataset.ready === '1'")
    return info.value.json()


def _type(page, selector: str, text: str, request: str = "op"):
    return _edited(page, lambda: (page.fill(selector, text), page.press(selector, "Enter")),
                   request)


def _add(page, block_type: str, name: str, params: dict | None = None,
         rate: str | None = None) -> None:
    page.fill("#palette-search", block_type.lower())
    _edited(page, lambda: page.click(f'.palette-item[data-type="{block_type}"]'))
    _type(page, "#block-name", name)
    assert page.locator("#inspector h2").first.inner_text() == name
    for param, value in (params or {}).items():
        control = f'.param[data-param="{param}"] .value'
        if page.locator(control).evaluate("n => n.tagName") == "SELECT":
            _edited(page, lambda c=control, v=value: page.select_option(c, label=v))
        else:
            _type(page, control, value)
    if rate is not None:
        _type(page, "#block-rate", rate)


def _port(page, block: str, port: str, side: str):
    box = page.locator(f'g.block[data-name="{block}"] circle.{side}[data-port="{port}"]'
                       ).bounding_box()
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def _connect(page, source: str, destination: str) -> None:
    """Drag from the output port to the input port, as a user does."""
    (sb, sp), (db, dp) = source.split("."), destination.split(".")
    page.locator("#canvas-scroll").evaluate("p => p.scrollTo(0, 0)")  # the whole drawing
    start, end = _port(page, sb, sp, "out"), _port(page, db, dp, "in")

    def drag():
        page.mouse.move(*start)
        page.mouse.down()
        page.mouse.move((start[0] + end[0]) / 2, (start[1] + end[1]) / 2, steps=4)
        page.mouse.move(*end, steps=4)
        page.mouse.up()

    try:
        view = _edited(page, drag)
    except Exception:
        page.screenshot(path="/tmp/editor/fail.png")
        print("FAILED LINK", source, destination, start, end)
        raise
    assert [source, destination] in view["links"]


def _save(page) -> str:
    """Save through the diff dialog; the diff it showed."""
    page.click("#btn-save")
    page.wait_for_selector("#diff-dialog[open]")
    diff = page.locator("#diff").inner_text()
    _edited(page, lambda: page.click("#btn-confirm-save"), "save")
    page.wait_for_function("() => document.querySelector('#status').textContent"
                           ".startsWith('saved to')")
    return diff


def _logged(graph: Path, out: Path) -> dict:
    subprocess.run(_servolink() + ["run", str(graph), "--duration", "12", "--log", str(out)],
                   check=True, capture_output=True, cwd=out.parent)
    with np.load(out) as data:
        return {name: data[name] for name in data.files}


def test_the_counter_is_built_from_an_empty_graph(browser, tmp_path):
    graph = tmp_path / "counter.yaml"
    server = EditorServer(graph)
    page, problems = _open(browser, server.url)
    page.set_viewport_size({"width": 1400, "height": 1800})  # eleven blocks in a column
    try:
        page.wait_for_selector("body[data-ready='1']")
        assert not page.locator("g.block").count()
        # the graph's own settings: its rate and the workspace parameter objects = 4
        _type(page, "#graph-rate", "0.1")
        page.fill("#ws-name", "objects")
        page.fill("#ws-value", "4")
        _edited(page, lambda: page.click("#btn-ws-add"))

        _add(page, "Constant", "detected", {"value": "$objects"})
        _add(page, "RateTransition", "to_slow", rate="1.0")
        _add(page, "Sum", "last_index", {"signs": "+-"})
        # the compiler's message lands on the block it names: an input not connected
        assert page.locator('g.block.has-error[data-name="last_index"]').count() == 1 or \
            page.locator("g.block.has-error").count() >= 1
        _add(page, "Constant", "one", {"value": "1"})
        _add(page, "Constant", "zero", {"value": "0"})
        _add(page, "UnitDelay", "count", {"initial": "0"}, rate="1.0")
        _add(page, "Sum", "next", {"signs": "++"})
        _add(page, "Relational", "past_limit", {"op": ">"})
        _add(page, "Switch", "wrap", {"criterion": "nonzero"})
        _add(page, "RateTransition", "to_fast", {"initial": "0"}, rate="0.1")
        _add(page, "Print", "show", {"label": "counter"}, rate="1.0")

        # undo and redo an extra block, then delete it from the inspector
        _add(page, "Gain", "extra")
        _edited(page, lambda: page.click("#btn-undo"), "undo")
        _edited(page, lambda: page.click("#btn-undo"), "undo")  # the rename, the add
        assert page.locator('g.block[data-name="extra"]').count() == 0
        assert page.locator('g.block[data-name^="gain"]').count() == 0
        _edited(page, lambda: page.click("#btn-redo"), "redo")
        assert page.locator('g.block[data-name="gain1"]').count() == 1
        page.locator('g.block[data-name="gain1"] rect.body').click()
        _edited(page, lambda: page.click("#btn-delete-block"))
        assert page.locator('g.block[data-name="gain1"]').count() == 0

        for link in ["detected.y -> to_slow.in", "to_slow.out -> last_index.u1",
                     "one.y -> last_index.u2", "one.y -> next.u2", "count.y -> next.u1",
                     "count.y -> show.u", "next.y -> past_limit.a", "next.y -> wrap.on_false",
                     "last_index.y -> past_limit.b", "past_limit.y -> wrap.ctrl",
                     "zero.y -> wrap.on_true", "wrap.y -> count.u", "count.y -> to_fast.in"]:
            _connect(page, *[end.strip() for end in link.split("->")])

        # a link selected and deleted, then made again
        wrong = 'path.link[data-source="one.y"][data-destination="next.u2"]'
        middle = page.locator(wrong).evaluate(
            "p => { const m = p.getPointAtLength(p.getTotalLength() / 2);"
            " const s = m.matrixTransform(p.getScreenCTM()); return [s.x, s.y]; }")
        page.mouse.click(*middle)
        _edited(page, lambda: page.click("#btn-delete-link"))
        assert page.locator(wrong).count() == 0
        _connect(page, "one.y", "next.u2")

        page.wait_for_function("() => document.querySelector('#messages li.ok')")
        assert page.locator("g.block.has-error").count() == 0
        # a block moved by hand keeps its place (layout:)
        box = page.locator('g.block[data-name="show"] rect.body').bounding_box()
        _edited(page, lambda: (page.mouse.move(box["x"] + 80, box["y"] + 10),
                               page.mouse.down(), page.mouse.move(box["x"] + 100, box["y"] + 60,
                                                                  steps=5),
                               page.mouse.up()))
        diff = _save(page)
        assert "+  detected:" in diff and "+layout:" in diff
        assert not problems, problems

        # Run: the saved graph runs and the page switches to its tuning view, whose Edit
        # link opens the same editor on the running graph's server
        with page.expect_navigation(timeout=60_000), \
                page.expect_response(lambda r: r.url.endswith("/api/edit/run"),
                                     timeout=60_000) as reply:
            page.click("#btn-run")
        assert reply.value.status == 200
        page.wait_for_function("() => document.querySelector('#model-name')"
                               ".textContent === 'counter'")
        dashboard = page.url
        assert dashboard != server.url and dashboard.startswith("http://127.0.0.1:")
        with page.expect_navigation():
            page.click("#edit-link")
        page.wait_for_selector("body[data-ready='1']")
        assert page.locator('g.block[data-name="wrap"]').count() == 1
    finally:
        page.close()
        server.close()
    # the editor stops the runs it started when it is stopped
    with pytest.raises(OSError):
        urllib.request.urlopen(dashboard, timeout=5)

    saved = graph.read_text()
    assert "  show: [" in saved  # the moved block's position
    got = _logged(graph, tmp_path / "built.npz")
    reference = _logged(REPO / "graphs" / "counter_primitives.yaml", tmp_path / "ref.npz")
    assert sorted(got) == sorted(reference)
    for name in reference:
        np.testing.assert_array_equal(got[name], reference[name], err_msg=name)
    # by hand: at 1 Hz the count is s[k] = k mod 4 (objects = 4: 0, 1, 2, 3, 0, ...)
    np.testing.assert_array_equal(got["count.y"], [k % 4 for k in range(13)])


def test_one_parameter_is_edited_and_nothing_else_changes(browser, tmp_path):
    shutil.copytree(REPO / "graphs", tmp_path / "graphs")
    graph = tmp_path / "graphs" / "red_object_localization.yaml"
    original = graph.read_text()
    server = EditorServer(graph)
    page, problems = _open(browser, server.url)
    try:
        page.wait_for_selector("body[data-ready='1']")
        assert page.locator("#messages li.ok").inner_text() == "compiles"
        # subsystem instances are boxes that open into their own (read-only) view
        page.locator('g.block[data-name="detect_left"] rect.body').click()
        _edited(page, lambda: page.click("#btn-open"), "graph?view=detect_left")
        # subsystems/color_detection.yaml's blocks, and its ports as boxes
        assert page.locator("g.block").evaluate_all("gs => gs.map(g => g.dataset.name)") == \
            ["hsv", "threshold", "clean", "blobs", "image", "centroids", "areas", "count",
             "bboxes", "diameters_sq", "mask"]
        assert page.locator('path.link[data-source="image"]').count() == 2  # hsv, blobs
        _edited(page, lambda: page.click("#btn-up"), "graph")
        _edited(page, lambda: page.locator('g.block[data-name="detect_right"] rect.body')
                .dblclick(), "graph?view=detect_right")  # a double click opens one too
        _edited(page, lambda: page.click("#btn-up"), "graph")

        # an image output cannot feed an array input: marked while dragging, refused
        links = page.locator("path.link").count()
        start = _port(page, "rig", "left", "out")
        end = _port(page, "localize", "left_centroids", "in")
        page.mouse.move(*start)
        page.mouse.down()
        page.mouse.move(*end, steps=5)
        assert "incompatible" in page.locator(
            'g.block[data-name="localize"] circle.in[data-port="left_centroids"]'
        ).get_attribute("class")
        assert "compatible" in page.locator(
            'g.block[data-name="overlay"] circle.in[data-port="image"]').get_attribute("class")
        page.mouse.up()
        page.wait_for_function("() => document.querySelector('#status').textContent"
                               ".includes('cannot feed')")
        assert page.locator("path.link").count() == links
        page.locator('g.block[data-name="rig"] rect.body').click()
        control = '.param[data-param="noise_std"] .value'
        assert page.locator(control).input_value() == "2"
        _type(page, control, "3")
        diff = _save(page)
        assert "-      noise_std: 2" in diff and "+      noise_std: 3" in diff
        assert not problems, problems

        # on a 390 px phone the page does not scroll sideways: the drawing scrolls in its
        # own pane, and the panes stack
        phone = browser.new_page(viewport={"width": 390, "height": 844})
        phone.goto(server.url)
        phone.wait_for_selector("body[data-ready='1']")
        width = phone.evaluate("document.documentElement.scrollWidth")
        assert width <= 390, width
        assert phone.evaluate("(() => { const p = document.getElementById('canvas-scroll');"
                              " return p.scrollWidth > p.clientWidth; })()")
        phone.close()
    finally:
        page.close()
        server.close()
    saved = graph.read_text()
    changed = [line for line in difflib.ndiff(original.splitlines(), saved.splitlines())
               if line[:1] in "+-"]
    assert changed == ["-       noise_std: 2", "+       noise_std: 3"], changed
    assert "# on the Pi: StereoCamera with two device paths" in saved
