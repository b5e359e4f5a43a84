"""`servolink tune`: the command-line client against a real HTTP server on loopback.

The server here is a small http.server implementing the few endpoints the client uses,
per docs/tuning-api.md (the real server's own tests drive the real one); `watch` runs
against a small aiohttp WebSocket server when aiohttp is installed.
"""
import json
import socket
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit

import pytest

from servolink.runtime.app.cli import main
from tests.paths import REPO

MODEL = {
    "name": "stub", "file": "stub.yaml", "base_period": 0.1, "version": 3, "tick": 40,
    "state": "running", "rates": ["0.1 s"],
    "blocks": [
        {"path": "detect_left/threshold", "type": "HSVThreshold", "rate": "0.1 s", "params": [
            {"name": "sat", "full_name": "detect_left/threshold.sat", "kind": "vector",
             "value": [100.0, 255.0], "min": 0, "max": 255, "choices": None,
             "units": "", "tunable": True},
            {"name": "soft_weight", "full_name": "detect_left/threshold.soft_weight",
             "kind": "bool", "value": True, "min": None, "max": None, "choices": None,
             "units": "", "tunable": False}]},
        {"path": "pid", "type": "DiscretePID", "rate": "0.1 s", "params": [
            {"name": "P", "full_name": "pid.P", "kind": "float", "value": 1.2, "min": None,
             "max": None, "choices": None, "units": "", "tunable": True},
            {"name": "anti_windup", "full_name": "pid.anti_windup", "kind": "choice",
             "value": "clamping", "min": None, "max": None,
             "choices": ["none", "clamping"], "units": "", "tunable": True}]},
        {"path": "rig", "type": "SyntheticStereo", "rate": "0.1 s", "params": [
            {"name": "baseline_m", "full_name": "rig.baseline_m", "kind": "float",
             "value": 0.0509, "min": 0, "max": None, "choices": None, "units": "m",
             "tunable": True}]}],
    "workspace": [{"name": "baseline_m", "value": 0.0509, "tunable": True,
                   "used_by": ["rig.baseline_m", "localize.baseline_m"]}],
    "signals": [{"name": "localize.count", "kind": "scalar", "rate": "0.1 s"}],
}


class Stub:
    """The tuning API's parameter endpoints, on 127.0.0.1 at a free port."""

    def __init__(self, token=None):
        self.token = token
        self.values = {p["full_name"]: p["value"] for b in MODEL["blocks"] for p in b["params"]}
        self.values.update({w["name"]: w["value"] for w in MODEL["workspace"]})
        self.version, self.tick = 3, 40
        self.requests = []
        stub = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def reply(self, status, body, kind="application/json"):
                data = body if isinstance(body, bytes) else json.dumps(body).encode()
                self.send_response(status)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def authorized(self):
                query = parse_qs(urlsplit(self.path).query)
                given = self.headers.get("Authorization", "")
                if stub.token is None or given == f"Bearer {stub.token}" or \
                        query.get("token") == [stub.token]:
                    return True
                self.reply(401, {"error": "missing or wrong token", "name": None,
                                 "hint": "send Authorization: Bearer TOKEN"})
                return False

            def do_GET(self):
                parts = urlsplit(self.path)
                stub.requests.append(("GET", self.path, self.headers.get("Authorization")))
                if not self.authorized():
                    return
                if parts.path == "/api/model":
                    return self.reply(200, dict(MODEL, version=stub.version, tick=stub.tick))
                if parts.path == "/api/params":
                    names = parse_qs(parts.query).get("names", [""])[0].split(",")
                    for name in names:
                        if name not in stub.values:
                            return self.reply(404, {"error": f"no parameter '{name}'",
                                                    "name": name,
                                                    "hint": "did you mean 'pid.P'?"})
                    return self.reply(200, {"version": stub.version,
                                            "values": {n: stub.values[n] for n in names}})
                if parts.path.startswith("/text/"):
                    return self.reply(200, b"<html>hello</html>", "text/html")
                if parts.path.startswith("/plain/"):
                    return self.reply(404, b"Not Found", "text/plain")
                self.reply(404, {"error": "no such path", "name": None, "hint": None})

            def do_POST(self):
                body = self.rfile.read(int(self.headers.get("Content-Length", 0)))
                stub.requests.append(("POST", self.path, body))
                if not self.authorized():
                    return
                changes = json.loads(body)["set"]
                for name, value in changes.items():
                    if name not in stub.values:
                        return self.reply(404, {"error": f"no parameter '{name}'",
                                                "name": name, "hint": "did you mean 'pid.P'?"})
                    if name == "detect_left/threshold.sat" and max(value) > 255:
                        return self.reply(422, {"error": f"parameter 'sat': {value} is out "
                                                         "of range", "name": name,
                                                "hint": "accepted: a list of 2 numbers in "
                                                        "[0, 255]"})
                stub.values.update(changes)
                stub.version += 1
                stub.tick += 1
                self.reply(200, {"version": stub.version, "tick": stub.tick,
                                 "values": changes})

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        self.thread = threading.Thread(target=self.server.serve_forever,
                                       kwargs={"poll_interval": 0.02}, daemon=True)
        self.thread.start()

    def close(self):
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def stub():
    server = Stub()
    yield server
    server.close()


@pytest.fixture
def secured():
    server = Stub(token="s3cret")
    yield server
    server.close()


def tune(capsys, *args):
    code = main(["tune", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_list_prints_the_tunable_parameters_as_a_table(stub, capsys):
    code, out, err = tune(capsys, stub.url, "list")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == "stub (running, tick 40, version 3): 5 tunable parameters"
    assert lines[1].split() == ["NAME", "VALUE", "RANGE", "/", "CHOICES", "UNITS"]
    rows = {line.split()[0]: line for line in lines[2:]}
    assert set(rows) == {"baseline_m", "detect_left/threshold.sat", "pid.P",
                         "pid.anti_windup", "rig.baseline_m"}  # not the structural one
    assert "[100.0, 255.0]" in rows["detect_left/threshold.sat"]
    assert "[0, 255]" in rows["detect_left/threshold.sat"]
    assert "none | clamping" in rows["pid.anti_windup"]
    assert rows["rig.baseline_m"].rstrip().endswith("m") and "[0, inf]" in rows["rig.baseline_m"]
    assert "workspace, 2 uses" in rows["baseline_m"]
    column = lines[1].index("VALUE")
    assert all(line[column - 2:column] == "  " for line in lines[2:])  # aligned


def test_get_prints_the_value(stub, capsys):
    assert tune(capsys, stub.url, "get", "detect_left/threshold.sat")[:2] == \
        (0, "[100.0, 255.0]\n")
    code, out, _ = tune(capsys, stub.url, "get", "pid.P", "pid.anti_windup")
    assert code == 0 and out == 'pid.P = 1.2\npid.anti_windup = "clamping"\n'
    assert stub.requests[-1][1] == "/api/params?names=pid.P%2Cpid.anti_windup"


def test_set_parses_values_like_run_set_and_prints_the_tick(stub, capsys):
    code, out, err = tune(capsys, stub.url, "set", "detect_left/threshold.sat=[120, 255]",
                          "pid.P=2.5", "pid.anti_windup=none")
    assert (code, out) == (0, "applied at tick 41 (version 4)\n"), err
    sent = json.loads(stub.requests[-1][2])
    assert sent == {"set": {"detect_left/threshold.sat": [120, 255], "pid.P": 2.5,
                            "pid.anti_windup": "none"}}
    assert tune(capsys, stub.url, "get", "pid.P")[1] == "2.5\n"


def test_server_refusals_print_message_and_hint_with_exit_2(stub, capsys):
    code, out, err = tune(capsys, stub.url, "set", "detect_left/threshold.sat=[120, 300]")
    assert code == 2 and out == ""
    assert err == ("error: parameter 'sat': [120, 300] is out of range; accepted: a list of "
                   "2 numbers in [0, 255]\n")
    code, _, err = tune(capsys, stub.url, "get", "pid.Q")
    assert (code, err) == (2, "error: no parameter 'pid.Q'; did you mean 'pid.P'?\n")
    assert stub.values["detect_left/threshold.sat"] == [100.0, 255.0]


def test_bad_set_items_are_refused_before_any_request(stub, capsys):
    code, _, err = tune(capsys, stub.url, "set", "pid.P")
    assert code == 2 and err.startswith("error: set 'pid.P' is not NAME=VALUE; for example")
    code, _, err = tune(capsys, stub.url, "set", "pid.P=[1,")
    assert code == 2 and "cannot read the value" in err
    assert stub.requests == []


def test_token_from_option_environment_or_url(secured, capsys, monkeypatch):
    monkeypatch.delenv("SERVOLINK_TOKEN", raising=False)
    code, _, err = tune(capsys, secured.url, "get", "pid.P")
    assert code == 2 and err.startswith("error: missing or wrong token; send Authorization")
    assert "--token T or SERVOLINK_TOKEN" in err
    assert tune(capsys, secured.url, "--token", "s3cret", "get", "pid.P")[:2] == (0, "1.2\n")
    assert tune(capsys, secured.url, "get", "pid.P", "--token", "s3cret")[0] == 0
    assert secured.requests[-1][2] == "Bearer s3cret"
    code, _, err = tune(capsys, secured.url, "--token", "wrong", "get", "pid.P")
    assert code == 2 and "wrong token" in err and "SERVOLINK_TOKEN" not in err
    monkeypatch.setenv("SERVOLINK_TOKEN", "s3cret")
    assert tune(capsys, secured.url, "set", "pid.P=3")[:2] == \
        (0, "applied at tick 41 (version 4)\n")
    monkeypatch.delenv("SERVOLINK_TOKEN")
    assert tune(capsys, secured.url + "/?token=s3cret", "list")[0] == 0


def test_connection_refused_is_a_clear_message(capsys):
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    code, out, err = tune(capsys, f"http://127.0.0.1:{port}", "list")
    assert code == 2 and out == ""
    assert err == (f"error: cannot reach the tuning server at http://127.0.0.1:{port}: "
                   "connection refused; start it with 'servolink run GRAPH --tune PORT' and "
                   "check the address\n")
    code, _, err = tune(capsys, "ftp://x", "list")
    assert code == 2 and "is not a tuning server's address" in err


def test_a_server_that_is_not_a_tuning_server(stub, capsys):
    code, _, err = tune(capsys, stub.url + "/text", "list")
    assert code == 2 and err == (f"error: {stub.url}/text/api/secret did not answer with "
                                 "JSON; is this a servolink tuning server?\n")
    code, _, err = tune(capsys, stub.url + "/plain", "get", "pid.P")
    assert code == 2 and err == ("error: the server answered 404 Not Found; is this a "
                                 "servolink tuning server?\n")


def test_watch_without_aiohttp_says_how_to_install_it(stub, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "aiohttp", None)
    code, _, err = tune(capsys, stub.url, "watch", "localize.count")
    assert code == 2
    assert err == ("error: watch needs aiohttp (the WebSocket client); install the "
                   "servolink[tune] extra from the checkout (servolink is not on PyPI): pip "
                   "install -e '.[tune]' in the checkout, or pip install aiohttp\n")


@pytest.fixture
def ws_server():
    """/api/model and /api/watch (WebSocket) on aiohttp, in a thread with its own loop."""
    aiohttp = pytest.importorskip("aiohttp")
    import asyncio

    from aiohttp import web
    seen = {}

    async def model(request):
        return web.json_response(MODEL)

    async def watch(request):
        seen["query"] = dict(request.query)
        ws = web.WebSocketResponse()
        await ws.prepare(request)
        for tick in range(10):
            await ws.send_json({"tick": tick * 5, "t": tick * 0.5,
                                "values": {"localize.count": tick % 3}})
        await ws.close()
        return ws

    app = web.Application()
    app.router.add_get("/api/model", model)
    app.router.add_get("/api/watch", watch)
    loop = asyncio.new_event_loop()
    runner = web.AppRunner(app)
    loop.run_until_complete(runner.setup())
    site = web.TCPSite(runner, "127.0.0.1", 0)
    loop.run_until_complete(site.start())
    port = site._server.sockets[0].getsockname()[1]
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{port}", seen, aiohttp
    asyncio.run_coroutine_threadsafe(runner.cleanup(), loop).result(5)
    loop.call_soon_threadsafe(loop.stop)
    thread.join(5)
    loop.close()


def test_watch_streams_signals(ws_server, capsys):
    url, seen, _ = ws_server
    code, out, err = tune(capsys, url, "--token", "tk", "watch", "localize.count",
                          "--rate", "2", "--count", "3")
    assert code == 0, err
    assert out.splitlines() == ["tick\tt\tlocalize.count", "0\t0\t0", "5\t0.5\t1", "10\t1\t2"]
    assert seen["query"] == {"signals": "localize.count", "rate_hz": "2", "token": "tk"}
    code, out, err = tune(capsys, url, "watch", "localize.count")  # until the server closes
    assert code == 0 and len(out.splitlines()) == 11 and "closed the stream" in err


def test_watch_checks_signal_names_and_arguments(ws_server, capsys):
    url, _, _ = ws_server
    code, _, err = tune(capsys, url, "watch", "localize.cnt")
    assert code == 2 and "no signal 'localize.cnt'" in err and "localize.count" in err
    code, _, err = tune(capsys, url, "watch", "localize.count", "--rate", "0")
    assert code == 2 and "--rate 0" in err


@pytest.fixture
def real_server():
    """The real tuning server (runtime/tuning/server.py) on the PID example, paced."""
    pytest.importorskip("aiohttp")
    import os

    from servolink.runtime.build.compiler import compile_file
    from servolink.runtime.run.pacing import Runner
    from servolink.runtime.run.scheduler import Simulator
    from servolink.runtime.tuning.server import TuningServer

    graph = os.path.join(REPO,
                         "graphs", "pid_first_order.yaml")
    sim = Simulator(compile_file(graph))
    runner = Runner(sim)
    server = TuningServer(sim, runner, port=0, token="tk").start()
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.port}"
    runner.stop()
    thread.join(10)
    server.close()


def test_the_client_against_the_real_server(real_server, capsys):
    url = real_server
    code, _, err = tune(capsys, url, "list")
    assert code == 2 and "token" in err
    code, out, err = tune(capsys, url, "--token", "tk", "list")
    assert code == 0, err
    assert any(line.split()[:2] == ["pid.P", "1.2"] for line in out.splitlines())
    code, out, err = tune(capsys, url, "--token", "tk", "set", "pid.P=2.5", "tau_s=0.25")
    assert code == 0, err
    assert out.startswith("applied at tick ") and "(version " in out
    assert tune(capsys, url, "--token", "tk", "get", "pid.P")[1] == "2.5\n"
    code, _, err = tune(capsys, url, "--token", "tk", "set", "pid.N=-1")
    assert code == 2 and err.startswith("error: ") and "; " in err
    code, out, err = tune(capsys, url, "--token", "tk", "watch", "plant.y", "--rate", "20",
                          "--count", "2")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == "tick\tt\tplant.y" and len(lines) == 3
