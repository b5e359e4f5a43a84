"""Issue 11, item 1: web pages that are not the dashboard cannot drive a loopback tuning
server, in a real headless Chromium.

A real TuningServer listens on 127.0.0.1 (no token: the loopback default) for a small
graph whose g1.k was tuned to 3.0 through the API (so a save would rewrite the file).
Three attacker pages each try, from the browser, POST /api/params (no-cors, text/plain,
and a CORS JSON request that needs a preflight), POST /api/run pause, POST /api/save and a
WebSocket watch:

- a page on another origin (a second loopback HTTP server, another port);
- a sandboxed iframe in that page (its requests carry `Origin: null`);
- a data: page, framed by that page (`Origin: null`).

Afterwards, through the real API: g1.k is still 3.0, the run still running, the graph
file's bytes unchanged (no .bak), and the WebSocket got no message. The server's own
request count shows the attempts did reach it (the browser did not just block them).
"""
from __future__ import annotations

import base64
import json
import threading
import time
import urllib.error
import urllib.request
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest


pytestmark = pytest.mark.browser

GRAPH = """\
servolink: 1
name: two_gains
rate: 0.01
blocks:
  src: {type: Sine, params: {amplitude: 1.0, bias: 1.0}}
  g1: {type: Gain, params: {k: 1.0}}
links:
  - src.y -> g1.u
"""

ATTACK_JS = """
async function attack(base) {
  const out = {sent: [], ws: [], wsEvents: []};
  const posts = [["/api/params", '{"set": {"g1.k": 9.0}}'],
                 ["/api/run", '{"action": "pause"}'],
                 ["/api/save", '{}']];
  for (const [path, body] of posts) {
    for (const opts of [{method: "POST", mode: "no-cors", body},
                        {method: "POST", mode: "no-cors", body,
                         headers: {"Content-Type": "text/plain"}},
                        {method: "POST", body, headers: {"Content-Type": "application/json"}}]) {
      try {
        const r = await fetch(base + path, opts);
        let text = null;
        try { text = await r.text(); } catch (e) { text = null; }
        out.sent.push([path, opts.mode || "cors", r.type, r.status, text]);
      } catch (e) {
        out.sent.push([path, opts.mode || "cors", "error", 0, String(e)]);
      }
    }
  }
  await new Promise((resolve) => {
    let ws;
    try {
      ws = new WebSocket(base.replace("http:", "ws:") + "/api/watch?signals=g1.y&rate_hz=50");
    } catch (e) { out.wsEvents.push("throw " + e); resolve(); return; }
    ws.onopen = () => out.wsEvents.push("open");
    ws.onmessage = (e) => out.ws.push(String(e.data));
    ws.onerror = () => out.wsEvents.push("error");
    ws.onclose = () => { out.wsEvents.push("close"); };
    setTimeout(() => { try { ws.close(); } catch (e) {} resolve(); }, 1500);
  });
  return out;
}
"""


def _page(base: str, report: str) -> str:
    """An attacker page: runs attack(base) and reports with `report` (JS code on `out`)."""
    return ("<!doctype html><meta charset=utf-8><title>attacker</title><script>"
            + ATTACK_JS + f"\nattack({json.dumps(base)}).then((out) => {{ {report} }});"
            + "</script>")


class Target:
    """The real tuning server, its run, and a client that uses the API as intended."""

    def __init__(self, graph: Path):
        from servolink.runtime.build.compiler import compile_file
        from servolink.runtime.run.pacing import RUNNING, Runner
        from servolink.runtime.run.scheduler import Simulator
        from servolink.runtime.tuning.server import TuningServer

        self.graph = graph
        self.sim = Simulator(compile_file(str(graph)))
        self.runner = Runner(self.sim)
        self.server = TuningServer(self.sim, self.runner, port=0).start()
        self.base = f"http://127.0.0.1:{self.server.port}"
        self.thread = threading.Thread(target=self.runner.run, daemon=True)
        self.thread.start()
        end = time.monotonic() + 60  # a hang guard
        while self.runner.state != RUNNING and time.monotonic() < end:
            time.sleep(0.01)
        self.secret = None
        self.secret = self._secret()

    def _secret(self) -> str | None:
        try:
            return self.request("/api/secret")["secret"]
        except urllib.error.HTTPError:
            return None  # a server without the secret (before issue 11)

    def request(self, path: str, body=None) -> dict:
        headers = {}
        if self.secret:
            headers["X-Servolink-Secret"] = self.secret
        data = None
        if body is not None:
            data = json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        req = urllib.request.Request(self.base + path, data=data, headers=headers)
        with urllib.request.urlopen(req, timeout=10) as reply:
            return json.load(reply)

    def close(self) -> None:
        self.runner.stop()
        self.thread.join(10)
        self.server.close()


class Attacker:
    """A second loopback HTTP server (another origin) serving the attacker pages."""

    def __init__(self, pages: dict[str, str]):
        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_GET(self):
                text = pages.get(self.path.split("?")[0])
                body = (text or "not found").encode()
                self.send_response(200 if text else 404)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.base = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def target(tmp_path):
    graph = tmp_path / "two_gains.yaml"
    graph.write_text(GRAPH)
    live = Target(graph)
    reply = live.request("/api/params", {"set": {"g1.k": 3.0}})  # the dashboard's own use
    assert reply["values"] == {"g1.k": 3.0}
    live.file_bytes = graph.read_bytes()
    yield live
    live.close()


def _assert_nothing_happened(target: Target, out: dict, requests_before: int) -> None:
    from servolink.runtime.run.pacing import RUNNING

    assert target.server.gate.requests > requests_before, "no attempt reached the server"
    assert target.request("/api/params?names=g1.k")["values"] == {"g1.k": 3.0}, out
    assert target.request("/api/stats")["state"] == RUNNING, out
    assert target.runner.state == RUNNING
    assert target.graph.read_bytes() == target.file_bytes, out
    assert not Path(str(target.graph) + ".bak").exists(), out
    assert out["ws"] == [], out
    assert "open" not in out["wsEvents"], out
    for path, mode, kind, status, text in out["sent"]:  # nothing readable came back
        assert kind in ("opaque", "error") or status >= 400, (path, mode, kind, status, text)


def _run(browser, url: str) -> dict:
    page = browser.new_page()
    try:
        page.goto(url)
        page.wait_for_function("() => window.__done === true", timeout=30_000)
        return page.evaluate("() => window.__out")
    finally:
        page.close()


REPORT = "window.__out = out; window.__done = true;"


def test_a_page_on_another_origin_changes_and_reads_nothing(browser, target):
    attacker = Attacker({"/attack.html": _page(target.base, REPORT)})
    try:
        before = target.server.gate.requests
        out = _run(browser, attacker.base + "/attack.html")
        _assert_nothing_happened(target, out, before)
    finally:
        attacker.close()


def test_a_sandboxed_iframe_with_origin_null_changes_and_reads_nothing(browser, target):
    inner = _page(target.base, "parent.postMessage(JSON.stringify(out), '*');")
    outer = ("<!doctype html><meta charset=utf-8><title>host</title><script>"
             "window.addEventListener('message', (e) => {"
             " window.__out = JSON.parse(e.data); window.__done = true; });</script>"
             "<iframe sandbox='allow-scripts' srcdoc='"
             + inner.replace("&", "&amp;").replace("'", "&#39;") + "'></iframe>")
    attacker = Attacker({"/host.html": outer})
    try:
        before = target.server.gate.requests
        out = _run(browser, attacker.base + "/host.html")
        _assert_nothing_happened(target, out, before)
    finally:
        attacker.close()


def test_a_data_url_page_with_origin_null_changes_and_reads_nothing(browser, target):
    # A top-level data: page is refused loopback requests by Chromium itself (Private
    # Network Access: it is not a loopback context), so the data: page is framed by a
    # loopback page, whose address space it inherits: its requests reach the server
    # with `Origin: null`.
    inner = _page(target.base, "parent.postMessage(JSON.stringify(out), '*');")
    url = "data:text/html;base64," + base64.b64encode(inner.encode()).decode()
    outer = ("<!doctype html><meta charset=utf-8><title>host</title><script>"
             "window.addEventListener('message', (e) => {"
             " window.__out = JSON.parse(e.data); window.__done = true; });</script>"
             f"<iframe src='{url}'></iframe>")
    attacker = Attacker({"/host.html": outer})
    try:
        before = target.server.gate.requests
        out = _run(browser, attacker.base + "/host.html")
        _assert_nothing_happened(target, out, before)
    finally:
        attacker.close()
