"""End to end: the live-tuning dashboard in a real headless Chromium (issue 5).

`servolink run graphs/red_object_localization.yaml --tune 127.0.0.1:PORT` runs the thesis
model in a subprocess (in a copy of graphs/, so saving and the model's own output files
stay out of the repository); Playwright drives Debian's chromium package. The test moves
the saturation lower bound of both cameras' threshold (the linked `detect_left.sat` /
`detect_right.sat` control) to 250, above the red balls' saturation (about 220), sees the
reply's tick in #last-ack and the object count in the page fall from 5 to 0, saves the
tuned value back into the graph's YAML, moves the bound back, and pauses, steps and
resumes the run from the page. A second test opens the page with ?token=T on a server
that requires it.

Kept out of the default run (marker `browser`); CI runs `pytest -m browser`. Needs
`pip install -e '.[browser]'` (Playwright's Python package only: never `playwright
install`) and Chromium (`apt-get install chromium`). Without them the tests skip, unless
SERVOLINK_REQUIRE_BROWSER=1 (as in CI), where they fail.
"""
from __future__ import annotations

import json
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from tests.paths import REPO

pytestmark = pytest.mark.browser

REPO = Path(REPO)
GRAPH = "graphs/red_object_localization.yaml"
SAT_ROW = '.param[data-names~="detect_left.sat"]'  # the linked sat control (both cameras)


def _servolink() -> list[str]:
    script = Path(sys.executable).with_name("servolink")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "servolink.runtime.app.cli"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """`servolink run GRAPH --tune 127.0.0.1:PORT` in a copy of the graphs."""

    def __init__(self, workdir: Path, token: str | None = None, port: int | None = None):
        if not (workdir / "graphs").exists():  # a restart on the same folder keeps it
            shutil.copytree(REPO / "graphs", workdir / "graphs")
            (workdir / "out").mkdir()
        self.workdir = workdir
        self.port = port or _free_port()
        self.token = token
        self.url = f"http://127.0.0.1:{self.port}"
        # with --tune the run goes on until stopped
        command = _servolink() + ["run", GRAPH, "--tune", f"127.0.0.1:{self.port}"]
        if token:
            command += ["--token", token]
        self.log = open(workdir / "server.log", "a+")
        self.process = subprocess.Popen(command, cwd=workdir, stdout=self.log,
                                        stderr=subprocess.STDOUT)
        self._wait_ready()

    def output(self) -> str:
        self.log.flush()
        return (self.workdir / "server.log").read_text()

    def request(self, path: str, body: dict | None = None) -> dict:
        """GET path, or POST the JSON body, as a client that is not a browser."""
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        if path != "/api/secret":  # the run's secret, as a client that is no browser reads it
            headers["X-Servolink-Secret"] = self.request("/api/secret")["secret"]
        data = None
        if body is not None:
            data = json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        with urllib.request.urlopen(urllib.request.Request(self.url + path, data=data,
                                                           headers=headers),
                                    timeout=5) as reply:
            return json.load(reply)

    def _wait_ready(self, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.process.poll() is not None:
                raise AssertionError(f"the server exited ({self.process.returncode}):\n"
                                     f"{self.output()}")
            try:
                if self.request("/api/stats")["tick"] > 0:
                    return
            except (OSError, urllib.error.URLError, ValueError, KeyError):
                pass
            time.sleep(0.2)
        self.close()
        raise AssertionError(f"the server did not answer in {timeout:g} s:\n{self.output()}")

    def close(self) -> None:
        stop(self.process)
        self.log.close()


def stop(process: subprocess.Popen) -> None:
    """End a server process: SIGTERM, and SIGKILL if it has not ended 10 s later."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture
def server(tmp_path):
    srv = Server(tmp_path)
    yield srv
    srv.close()


def _open(browser, url: str):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    problems: list[str] = []
    page.on("pageerror", lambda exc: problems.append(f"page error: {exc}"))
    # (a refused request is logged by Chromium as "Failed to load resource": expected)
    page.on("console", lambda msg: problems.append(f"console error: {msg.text}")
            if msg.type == "error" and not msg.text.startswith("Failed to load resource")
            else None)
    page.set_default_timeout(15_000)
    page.goto(url)
    return page, problems


def _count(page, signal: str = "localize.count") -> str:
    return page.locator("#signal-" + re.sub(r"[^A-Za-z0-9_]+", "-", signal)).inner_text()


def _wait_count(page, expected: str, signal: str = "localize.count", timeout: float = 15.0):
    ident = "signal-" + re.sub(r"[^A-Za-z0-9_]+", "-", signal)
    page.wait_for_function(
        "([id, want]) => { const n = document.getElementById(id);"
        " return n && n.textContent.trim() === want; }",
        arg=[ident, expected], timeout=timeout * 1000)


def _set_sat_low(page, value: int) -> dict:
    """Move the lower handle of the linked sat slider; return the request and its reply."""
    with page.expect_response(lambda r: r.url.endswith("/api/params")
                              and r.request.method == "POST") as info:
        page.locator(f"{SAT_ROW} input.lo[type=range]").fill(str(value))
    response = info.value
    assert response.status == 200, response.text()
    return {"sent": json.loads(response.request.post_data), "reply": response.json()}


def _run(page, button: str) -> dict:
    """Click a run-control button; return the server's reply."""
    with page.expect_response(lambda r: r.url.endswith("/api/run")) as info:
        page.locator(button).click()
    assert info.value.status == 200, info.value.text()
    return info.value.json()


def test_dashboard_tunes_the_threshold_and_the_count_drops(browser, server):
    page, problems = _open(browser, server.url + "/")
    try:
        # the model loads, the controls are generated, the watch stream feeds the count
        page.wait_for_selector(SAT_ROW)
        _wait_count(page, "5")
        assert _count(page, "detect_left/blobs.count") == "5"
        row = page.locator(SAT_ROW)
        assert row.get_attribute("data-names").split() == ["detect_left.sat", "detect_right.sat"]
        assert row.locator("input.lo.num").input_value() == "100"
        assert row.locator("input.hi.num").input_value() == "255"
        assert page.locator("#preview").get_attribute("src").startswith(
            "/api/preview?signal=overlay.image")

        # saturation lower bound to 250: the balls (S ~ 220) stop passing the threshold
        exchange = _set_sat_low(page, 250)
        assert exchange["sent"] == {"set": {"detect_left.sat": [250, 255],
                                            "detect_right.sat": [250, 255]}}
        tick = exchange["reply"]["tick"]
        assert isinstance(tick, int) and tick > 0
        page.wait_for_function("t => document.querySelector('#last-ack').textContent"
                               ".includes('applied at tick ' + t)", arg=tick)
        _wait_count(page, "0")
        _wait_count(page, "0", "detect_left/blobs.count")
        values = server.request("/api/params?names=detect_left.sat,detect_right.sat")["values"]
        assert values == {"detect_left.sat": [250, 255], "detect_right.sat": [250, 255]}

        # an out-of-range value is refused, shown inline, and nothing changes
        hfov = page.locator('.param[data-names="localize.hfov_deg"]')
        page.locator('details[data-block="localize"] > summary').click()
        with page.expect_response(lambda r: r.url.endswith("/api/params")
                                  and r.request.method == "POST") as info:
            hfov.locator("input.num").fill("500")
            hfov.locator("input.num").press("Enter")
        assert 400 <= info.value.status < 500
        page.wait_for_function("() => { const e = document.querySelector("
                               "'.param[data-names=\"localize.hfov_deg\"] .param-error');"
                               " return e && !e.classList.contains('hidden')"
                               " && e.textContent.length > 0; }")
        assert "refused" in page.locator("#last-ack").inner_text()
        page.wait_for_function("() => document.querySelector("
                               "'.param[data-names=\"localize.hfov_deg\"] input.num')"
                               ".value === '60'")
        assert server.request("/api/params?names=localize.hfov_deg")["values"] == \
            {"localize.hfov_deg": 60}

        # save: the diff first, then the tuned value goes into the graph's YAML (the
        # instances' params:)
        page.locator("#btn-save").click()
        page.locator("#btn-save-confirm").click()
        page.wait_for_function("() => document.querySelector('#save-result')"
                               ".textContent.startsWith('Saved to')")
        saved = (server.workdir / GRAPH).read_text()
        assert re.search(r"sat:\s*\[250, 255\]", saved), saved
        assert (server.workdir / (GRAPH + ".bak")).exists()
        assert "# the two cameras' branches run concurrently" in saved  # comments kept

        # and back: the balls are found again
        exchange = _set_sat_low(page, 100)
        assert exchange["reply"]["tick"] > tick
        _wait_count(page, "5")

        # run control: pause, one step (exactly one tick), resume
        paused = _run(page, "#btn-pause")
        assert paused["state"] == "paused"
        page.wait_for_function("() => document.querySelector('#run-state').textContent"
                               " === 'paused'")
        stepped = _run(page, "#btn-step")
        assert stepped["tick"] == paused["tick"] + 1
        assert page.locator("#stat-tick").inner_text() == str(stepped["tick"])
        assert _run(page, "#btn-resume")["state"] == "running"
        page.wait_for_function("() => document.querySelector('#run-state').textContent"
                               " === 'running'")
        assert not problems, problems
    finally:
        page.close()


def test_dashboard_sends_the_token_everywhere(browser, tmp_path):
    """With ?token=T in the page's address, fetch, the WebSocket and the preview carry it."""
    srv = Server(tmp_path, token="e2e-secret-token")
    try:
        page, problems = _open(browser, srv.url + "/?token=e2e-secret-token")
        refused: list[str] = []
        page.on("response", lambda r: refused.append(r.url) if r.status == 401 else None)
        try:
            page.wait_for_selector(SAT_ROW)
            _wait_count(page, "5")  # the watch stream (a WebSocket) is open and authorised
            assert "token=e2e-secret-token" in page.locator("#preview").get_attribute("src")
            exchange = _set_sat_low(page, 250)
            assert exchange["reply"]["tick"] > 0
            _wait_count(page, "0")
            assert not refused, refused
            assert not problems, problems
        finally:
            page.close()
    finally:
        srv.close()
