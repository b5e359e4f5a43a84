"""Issue 11: the tuning server's gate over raw requests (http.client, raw sockets, the
aiohttp client) against a real server on 127.0.0.1: origin, content type and per-run
secret checks (item 1); the headers of the page and the API (item 3); paths, slow and
many connections, unmasked WebSocket frames, Host parsing and parser errors (item 4)."""
from __future__ import annotations

import asyncio
import base64
import http.client
import json
import os
import pty
import re
import socket
import stat
import subprocess
import sys
import threading
import time

import pytest

aiohttp = pytest.importorskip("aiohttp")

from servolink.runtime.build.compiler import compile_file  # noqa: E402
from servolink.runtime.run.pacing import RUNNING, Runner  # noqa: E402
from servolink.runtime.run.scheduler import Simulator  # noqa: E402
from servolink.runtime.tuning.server import TuningServer  # noqa: E402

GRAPH = """
servolink: 1
name: one_gain
rate: 0.01
blocks:
  src: {type: Sine, params: {amplitude: 1.0, bias: 1.0}}
  g1: {type: Gain, params: {k: 1.0}}
links:
  - src.y -> g1.u
"""
SET = json.dumps({"set": {"g1.k": 9.0}}).encode()


class Live:
    def __init__(self, graph: str, **server_options):
        self.graph = graph
        self.sim = Simulator(compile_file(graph))
        self.runner = Runner(self.sim)
        self.server = TuningServer(self.sim, self.runner, port=0, **server_options).start()
        self.port = self.server.port
        self.thread = threading.Thread(target=self.runner.run, daemon=True)
        self.thread.start()
        end = time.monotonic() + 60  # a hang guard
        while self.runner.state != RUNNING and time.monotonic() < end:
            time.sleep(0.01)
        status, _, body = self.raw("GET", "/api/secret")
        self.secret = body.get("secret") if status == 200 else None

    def raw(self, method, path, body=None, headers=None):
        """(status, headers, JSON or bytes) of one request; headers exactly as given."""
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=10)
        try:
            conn.request(method, path, body=body, headers=headers or {})
            reply = conn.getresponse()
            data = reply.read()
            kind = reply.getheader("Content-Type", "")
            return reply.status, dict(reply.getheaders()), \
                (json.loads(data) if "json" in kind else data)
        finally:
            conn.close()

    def good(self, extra=None):
        """The headers the dashboard (or the CLI client) sends."""
        headers = {"Content-Type": "application/json"}
        if self.secret:
            headers["X-Servolink-Secret"] = self.secret
        return {**headers, **(extra or {})}

    def k(self):
        return self.sim.model.by_path["g1"].block.k

    def close(self):
        self.runner.stop()
        self.thread.join(10)
        self.server.close()


@pytest.fixture
def live(write_graph):
    server = Live(write_graph(GRAPH))
    yield server
    server.close()


def _refused(status, body, code, words):
    assert status == code, body
    assert isinstance(body, dict) and words in body["error"], body


# ------------------------------------------------------------------ item 1: who may ask

def test_the_dashboards_own_requests_are_accepted(live):
    origin = {"Origin": f"http://127.0.0.1:{live.port}"}
    status, _, body = live.raw("POST", "/api/params", SET, live.good(origin))
    assert status == 200 and body["values"] == {"g1.k": 9.0}


def test_origin_null_is_refused(live):
    status, _, body = live.raw("POST", "/api/params", SET, live.good({"Origin": "null"}))
    _refused(status, body, 403, "null")
    status, _, body = live.raw("POST", "/api/run", b'{"action": "pause"}',
                               live.good({"Origin": "null"}))
    _refused(status, body, 403, "null")
    assert live.k() == 1.0 and live.runner.state == RUNNING


def test_another_origin_is_refused(live):
    for origin in ("http://evil.example", f"http://127.0.0.1:{live.port + 1}",
                   f"https://127.0.0.1:{live.port}"):
        status, _, body = live.raw("POST", "/api/params", SET, live.good({"Origin": origin}))
        _refused(status, body, 403, "refused")
    assert live.k() == 1.0


def test_a_body_that_is_not_declared_json_is_refused(live):
    for kind in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data",
                 None):
        headers = live.good({"Content-Type": kind} if kind else {})
        if kind is None:
            del headers["Content-Type"]
        status, _, body = live.raw("POST", "/api/params", SET, headers)
        _refused(status, body, 415, "Content-Type")
    assert live.k() == 1.0


def test_a_request_without_the_secret_is_refused(live):
    assert live.secret and len(live.secret) >= 20
    headers = {"Content-Type": "application/json"}
    for method, path, body in (("POST", "/api/params", SET), ("GET", "/api/params", None),
                               ("POST", "/api/run", b'{"action": "pause"}'),
                               ("POST", "/api/save", b"{}"), ("GET", "/api/model", None),
                               ("GET", "/api/preview.jpg", None)):
        status, _, reply = live.raw(method, path, body, headers)
        _refused(status, reply, 403, "secret")
        assert "X-Servolink-Secret" in reply["hint"]
        status, _, reply = live.raw(method, path, body,
                                    {**headers, "X-Servolink-Secret": "wrong"})
        _refused(status, reply, 403, "secret")
    assert live.k() == 1.0 and live.runner.state == RUNNING


def test_the_page_holds_the_secret_and_the_secret_endpoint_is_not_for_browsers(live):
    status, headers, page = live.raw("GET", "/")
    assert status == 200 and f'content="{live.secret}"'.encode() in page
    for browser_header in ({"Origin": f"http://127.0.0.1:{live.port}"},
                           {"Sec-Fetch-Mode": "no-cors", "Sec-Fetch-Site": "cross-site"},
                           {"Sec-Fetch-Site": "same-origin"}):
        status, _, body = live.raw("GET", "/api/secret", headers=browser_header)
        _refused(status, body, 403, "browser")
    status, _, body = live.raw("GET", "/api/secret", headers={"Origin": "null"})
    _refused(status, body, 403, "refused")


def test_preflight_is_never_granted(live):
    status, headers, _ = live.raw("OPTIONS", "/api/params", headers={
        "Origin": "http://evil.example", "Access-Control-Request-Method": "POST",
        "Access-Control-Request-Headers": "content-type,x-servolink-secret"})
    assert status >= 400
    assert not any(h.lower().startswith("access-control-allow") for h in headers)


def _ws_status(live, origin=None, secret=True):
    async def go():
        query = "?signals=g1.y&rate_hz=20" + (f"&secret={live.secret}" if secret else "")
        async with aiohttp.ClientSession() as session:
            try:
                ws = await session.ws_connect(f"ws://127.0.0.1:{live.port}/api/watch{query}",
                                              origin=origin)
            except aiohttp.WSServerHandshakeError as exc:
                return exc.status
            message = await ws.receive(timeout=5)
            await ws.close()
            return 101 if message.type == aiohttp.WSMsgType.TEXT else -1

    return asyncio.run(go())


def test_websocket_upgrades_are_checked_like_requests(live):
    assert _ws_status(live, origin=f"http://127.0.0.1:{live.port}") == 101
    assert _ws_status(live, origin="http://evil.example") == 403
    assert _ws_status(live, origin="null") == 403
    assert _ws_status(live, origin=f"http://127.0.0.1:{live.port}", secret=False) == 403
    assert live.server.monitor.watch_count() == 0


# ------------------------------------------------------------------ item 3: headers

def test_the_page_and_the_api_send_the_security_headers(live):
    for path in ("/", "/static/app.js", "/api/stats", "/api/nope"):
        status, headers, _ = live.raw("GET", path, headers=live.good())
        assert headers["Referrer-Policy"] == "no-referrer", path
        assert headers["X-Frame-Options"] == "DENY", path
        assert headers["X-Content-Type-Options"] == "nosniff", path
        csp = headers["Content-Security-Policy"]
        assert "frame-ancestors 'none'" in csp and "script-src 'self'" in csp, path
    for path in ("/", "/api/stats", "/api/nope"):
        assert live.raw("GET", path, headers=live.good())[1]["Cache-Control"] == "no-store"


# ------------------------------------------------------------------ item 4: limits

def test_a_long_static_path_is_a_404_without_paths(live):
    from servolink.runtime.tuning import handlers

    install = str(handlers.STATIC.parent.parent)
    for tail in ("a" * 4000, "a/" * 2000, "%00x", "..%2f" * 10 + "etc/passwd"):
        status, _, body = live.raw("GET", "/static/" + tail)
        assert status == 404 and isinstance(body, dict), (tail[:20], status, body)
        assert install not in json.dumps(body), body


def _closed_within(sock: socket.socket, seconds: float) -> bytes | None:
    """What the server sent before closing, or None if it was still open after `seconds`."""
    sock.settimeout(0.2)
    end = time.monotonic() + seconds
    got = b""
    while time.monotonic() < end:
        try:
            chunk = sock.recv(4096)
        except socket.timeout:
            continue
        except ConnectionError:
            return got
        if not chunk:
            return got
        got += chunk
    return None


@pytest.fixture
def strict(write_graph):
    server = Live(write_graph(GRAPH, "strict.yaml"), header_timeout=1.0, max_connections=4)
    yield server
    server.close()


def test_slow_and_partial_request_heads_are_closed(strict):
    socks = []
    try:
        for data in (b"", b"GET / HTTP/1.1\r\n", b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-a"):
            sock = socket.create_connection(("127.0.0.1", strict.port), timeout=5)
            sock.sendall(data)
            socks.append(sock)
        start = time.monotonic()
        for sock in socks:
            assert _closed_within(sock, 5.0) is not None, "held open"
        assert time.monotonic() - start < 5.0
    finally:
        for sock in socks:
            sock.close()
    assert strict.raw("GET", "/api/stats", headers=strict.good())[0] == 200


def test_connections_beyond_the_limit_are_refused(strict):
    socks = []
    try:
        for _ in range(4):  # the limit: held (partial heads)
            sock = socket.create_connection(("127.0.0.1", strict.port), timeout=5)
            sock.sendall(b"GET / HTTP/1.1\r\n")
            socks.append(sock)
        time.sleep(0.2)
        extra = socket.create_connection(("127.0.0.1", strict.port), timeout=5)
        socks.append(extra)
        got = _closed_within(extra, 3.0)
        assert got is not None, "the fifth connection was kept"
        assert got.startswith(b"HTTP/1.1 503") and b"application/json" in got, got
    finally:
        for sock in socks:
            sock.close()
    time.sleep(0.3)
    assert strict.raw("GET", "/api/stats", headers=strict.good())[0] == 200


def test_an_unmasked_client_websocket_frame_is_refused(live):
    key = base64.b64encode(os.urandom(16)).decode()
    sock = socket.create_connection(("127.0.0.1", live.port), timeout=5)
    try:
        sock.sendall((f"GET /api/watch?signals=g1.y&rate_hz=1&secret={live.secret} HTTP/1.1\r\n"
                      f"Host: 127.0.0.1:{live.port}\r\nUpgrade: websocket\r\n"
                      f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                      "Sec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            head += sock.recv(4096)
        assert head.startswith(b"HTTP/1.1 101"), head
        rest = head.split(b"\r\n\r\n", 1)[1]
        sock.sendall(b"\x81\x05hello")  # a text frame, MASK bit 0 (RFC 6455 5.1: refuse)
        got = _closed_within(sock, 5.0)
        assert got is not None, "the server kept the connection"
        frames = rest + got
        close = frames.find(b"\x88")  # a close frame, status 1002 (protocol error)
        assert close >= 0 and frames[close + 2:close + 4] == b"\x03\xea", frames
    finally:
        sock.close()


def test_a_host_is_loopback_only_when_it_is_exactly_a_loopback_name(live):
    for host in (f"127.0.0.1:{live.port}@evil.example", "127.0.0.1.evil.example",
                 f"localhost:{live.port}:80", "evil.example:80", "[::1]x", "127.0.0.1 x",
                 f"127.0.0.1:{live.port}/x"):
        status, _, body = live.raw("GET", "/api/stats", headers=live.good({"Host": host}))
        _refused(status, body, 403, "is not this server")
    for host in (f"127.0.0.1:{live.port}", "localhost", f"localhost:{live.port}",
                 "[::1]:9000", "127.0.0.2"):
        assert live.raw("GET", "/api/stats", headers=live.good({"Host": host}))[0] == 200


def test_parser_errors_are_json(live):
    for data in (b"GARBAGE\r\n\r\n", b"GET / HTTP/1.1\r\nBad Header\r\n\r\n",
                 b"GET /" + b"a" * 10000 + b" HTTP/1.1\r\n\r\n"):
        sock = socket.create_connection(("127.0.0.1", live.port), timeout=5)
        try:
            sock.sendall(data)
            got = _closed_within(sock, 5.0) or b""
        finally:
            sock.close()
        head, _, body = got.partition(b"\r\n\r\n")
        assert head[:9] in (b"HTTP/1.0 ", b"HTTP/1.1 ") and head[9:10] == b"4", got[:300]
        assert b"application/json" in head, got[:300]
        assert "error" in json.loads(body), body


# ------------------------------------------------------------------ item 3: the token

def _servolink() -> list[str]:
    script = os.path.join(os.path.dirname(sys.executable), "servolink")
    if os.path.exists(script):
        return [script]
    return [sys.executable, "-m", "servolink.runtime.app.cli"]


def _run_cli(args, tty=False, env=None, cwd=None):
    """`servolink run ...` in a subprocess; its standard error a pseudo-terminal or a
    pipe; returns (exit status, standard error)."""
    command = _servolink() + ["run", *args]
    environment = {**os.environ, **(env or {})}
    if "SERVOLINK_TOKEN" not in (env or {}):
        environment.pop("SERVOLINK_TOKEN", None)
    if not tty:
        done = subprocess.run(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True, env=environment, cwd=cwd,
                              timeout=120)
        return done.returncode, done.stderr
    leader, follower = pty.openpty()
    try:
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL,
                                   stdout=subprocess.DEVNULL, stderr=follower,
                                   env=environment, cwd=cwd)
        os.close(follower)
        chunks = []
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # EIO: the child closed its side
                break
            if not chunk:
                break
            chunks.append(chunk)
        return process.wait(timeout=120), b"".join(chunks).decode(errors="replace")
    finally:
        os.close(leader)


def test_the_token_is_printed_only_to_a_terminal(write_graph):
    graph = write_graph(GRAPH, "cli.yaml")
    args = [graph, "--tune", "127.0.0.1:0", "--token", "tty-secret-123", "--steps", "3"]
    code, err = _run_cli(args, tty=False)
    assert code == 0, err
    assert "tty-secret-123" not in err
    assert "tuning server: http://127.0.0.1:" in err and "given with --token" in err
    code, err = _run_cli(args, tty=True)
    assert code == 0, err
    assert err.count("tty-secret-123") == 1 and "?token=tty-secret-123" in err, err


def test_a_generated_token_is_not_printed_to_a_pipe(write_graph):
    graph = write_graph(GRAPH, "cli.yaml")
    # off loopback (the token the server generates): 0.0.0.0 on a free port
    code, err = _run_cli([graph, "--tune", "0.0.0.0:0", "--steps", "2"], tty=False)
    assert code == 0, err
    assert re.search(r"token=[A-Za-z0-9_-]{20,}", err) is None, err
    assert "not shown: standard error is not a terminal" in err


def test_token_file_is_written_0600_then_read(write_graph, tmp_path):
    graph = write_graph(GRAPH, "cli.yaml")
    path = tmp_path / "state" / "tune.token"
    code, err = _run_cli([graph, "--tune", "127.0.0.1:0", "--token-file", str(path),
                          "--steps", "2"])
    assert code == 0, err
    token = path.read_text().strip()
    assert len(token) >= 20 and token not in err
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert f"written to {path} (mode 0600)" in err
    code, err = _run_cli([graph, "--tune", "127.0.0.1:0", "--token-file", str(path),
                          "--steps", "2"])
    assert code == 0 and f"in {path}" in err and token not in err, err
    assert path.read_text().strip() == token


def test_the_token_file_or_environment_is_what_the_server_wants(write_graph, tmp_path):
    sim = Simulator(compile_file(write_graph(GRAPH, "env.yaml")))
    from servolink.runtime.app.cli import _tune_token

    path = tmp_path / "t.token"
    path.write_text("from-the-file\n")
    assert _tune_token(None, str(path))[0] == "from-the-file"
    os.environ["SERVOLINK_TOKEN"] = "from-the-environment"
    try:
        assert _tune_token(None, str(path))[0] == "from-the-environment"
    finally:
        del os.environ["SERVOLINK_TOKEN"]
    server = TuningServer(sim, Runner(sim), port=0, token=_tune_token(None, str(path))[0])
    server.start()
    try:
        conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
        conn.request("GET", "/api/secret")
        assert conn.getresponse().status == 401
        conn.close()
        conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
        conn.request("GET", "/api/secret", headers={"Authorization": "Bearer from-the-file"})
        assert conn.getresponse().status == 200
        conn.close()
    finally:
        server.close()
