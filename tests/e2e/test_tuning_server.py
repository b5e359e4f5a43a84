"""The live-tuning server (docs/tuning-api.md) over real HTTP and WebSockets on 127.0.0.1:
model listing, atomic set requests and their reply tick, 1,000 hostile requests while the
thesis graph runs, watch, preview, run control, stats; the pacer; the CLI options."""
from __future__ import annotations

import asyncio
import json
import os
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

aiohttp = pytest.importorskip("aiohttp")

from servolink.runtime.run.scheduler import Simulator  # noqa: E402
from servolink.runtime.build.compiler import compile_file  # noqa: E402
from servolink.runtime.app.cli import main  # noqa: E402
from servolink.runtime.run.pacing import PAUSED, RUNNING, STOPPED, Runner, TickStats  # noqa: E402
from servolink.runtime.tuning.server import MAX_BODY, TuningServer, plain  # noqa: E402
from tests.paths import REPO  # noqa: E402

THESIS = os.path.join(REPO, "graphs", "red_object_localization.yaml")

TWO_GAINS = """
servolink: 1
name: two_gains
rate: 0.005
blocks:
  src: {type: Sine, params: {amplitude: 0.0, bias: 1.0}}
  g1: {type: Gain, params: {k: 1.0}}
  g2: {type: Gain, params: {k: 2.0}}
links:
  - src.y -> g1.u, g2.u
"""


def _quiet_sets(tmp_path):
    return {"video.file": str(tmp_path / "o.mp4"), "snapshot.folder": str(tmp_path),
            "report.csv": str(tmp_path / "o.csv"), "report.quiet": True}


class Live:
    """A simulator, its runner on a thread and a tuning server on an ephemeral port."""

    def __init__(self, model, paced=True, token=None, require_token=None,
                 start_paused=False, **server_options):
        self.sim = Simulator(model)
        self.runner = Runner(self.sim, paced=paced, start_paused=start_paused)
        self.server = TuningServer(self.sim, self.runner, port=0, token=token,
                                   require_token=require_token, **server_options).start()
        self.base = f"http://127.0.0.1:{self.server.port}"
        self.secret = self.server.gate.secret  # what the page (or GET /api/secret) gives
        self.thread = threading.Thread(target=self.runner.run, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 60  # a hang guard
        while self.runner.state not in (RUNNING, PAUSED) and time.monotonic() < deadline:
            time.sleep(0.005)

    def request(self, path, body=None, method=None, raw=None, headers=None):
        data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
        headers = dict(headers or {})
        if self.server.token and "Authorization" not in headers:
            headers["Authorization"] = f"Bearer {self.server.token}"
        headers.setdefault("X-Servolink-Secret", self.secret)
        if data is not None:
            headers.setdefault("Content-Type", "application/json")
        req = urllib.request.Request(self.base + path, data=data, headers=headers,
                                     method=method or ("POST" if data is not None else "GET"))
        try:
            with urllib.request.urlopen(req, timeout=10) as reply:
                payload = reply.read()
                status = reply.status
                kind = reply.headers.get("Content-Type", "")
        except urllib.error.HTTPError as exc:
            payload, status, kind = exc.read(), exc.code, exc.headers.get("Content-Type", "")
        return status, (json.loads(payload) if "json" in kind else payload)

    def close(self):
        self.runner.stop()
        self.thread.join(10)
        self.server.close()


@pytest.fixture(scope="module")
def thesis(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("thesis")
    live = Live(compile_file(THESIS, _quiet_sets(tmp)), require_token=True)
    yield live
    live.close()


@pytest.fixture
def gains(write_graph):
    live = Live(compile_file(write_graph(TWO_GAINS)))
    yield live
    live.close()


def _wait_tick(live, tick, timeout=5.0):
    deadline = time.monotonic() + timeout
    while live.sim.next_tick <= tick and time.monotonic() < deadline:
        time.sleep(0.01)
    assert live.sim.next_tick > tick


# ------------------------------------------------------------------------------ model

def test_model_lists_blocks_parameters_workspace_signals_and_rates(thesis):
    status, model = thesis.request("/api/model")
    assert status == 200
    assert model["name"] == "red_object_localization"
    assert model["base_period"] == pytest.approx(0.1)
    assert [r["period"] for r in model["rates"]] == [pytest.approx(0.1), pytest.approx(1.0)]
    assert model["state"] == "running"
    blocks = {b["path"]: b for b in model["blocks"]}
    sat = {p["name"]: p for p in blocks["detect_left/threshold"]["params"]}["sat"]
    assert sat["full_name"] == "detect_left/threshold.sat"
    # a [lo, hi] pair whose bounds follow scale (opencv8 by default: S in 0..255)
    assert sat["tunable"] and sat["kind"] == "pair" and not sat["wrap"]
    assert (sat["min"], sat["max"], sat["bounds_follow"]) == (0, 255, ["scale"])
    assert sat["value"] == [100, 255]
    assert blocks["detect_left/threshold"]["type"] == "HSVThreshold"
    objects = {p["name"]: p for p in blocks["rig"]["params"]}["objects"]
    assert not objects["tunable"]
    workspace = {w["name"]: w for w in model["workspace"]}
    assert workspace["baseline_m"]["tunable"]
    assert set(workspace["baseline_m"]["used_by"]) == {"rig.baseline_m", "localize.baseline_m"}
    assert not workspace["resolution"]["tunable"]
    assert workspace["detect_left.sat"]["value"] == [100, 255]
    signals = {s["name"]: s for s in model["signals"]}
    assert signals["overlay.image"]["kind"] == "image"
    assert signals["localize.count"]["kind"] == "scalar"
    status, params = thesis.request("/api/params?names=detect_left.sat,baseline_m")
    assert status == 200 and params["values"] == {"detect_left.sat": [100, 255],
                                                   "baseline_m": 0.0509}
    status, every = thesis.request("/api/params")
    assert "detect_right.sat" in every["values"] and "rig.objects" not in every["values"]


def test_plain_values_are_json_with_null_for_nan():
    assert plain(np.array([1.0, np.nan, np.inf])) == [1.0, None, None]
    assert plain({"a": (np.int64(3), np.bool_(True))}) == {"a": [3, True]}
    assert plain(float("-inf")) is None


# ---------------------------------------------------------------------- atomic set

def _log_gain_outputs(live):
    """Record (g1.y, g2.y) of every tick from the monitor hook."""
    _wait_tick(live, 2)
    log: dict[int, tuple[float, float]] = {}
    model = live.sim.model
    s1, s2 = model.slot_of["g1.y"], model.slot_of["g2.y"]
    slots, monitor = live.sim.slots, live.sim.monitor

    def hook(k, elapsed):
        log[k] = (float(slots[s1]), float(slots[s2]))
        monitor(k, elapsed)

    live.sim.monitor = hook
    return log


def test_one_request_applies_whole_and_its_tick_is_the_first_with_the_values(gains):
    log = _log_gain_outputs(gains)
    replies = []
    for i in range(40):
        v = 3.0 + i
        status, reply = gains.request("/api/params", {"set": {"g1.k": v, "g2.k": 2 * v}})
        assert status == 200, reply
        assert reply["values"] == {"g1.k": v, "g2.k": 2 * v}
        replies.append((v, reply["tick"], reply["version"]))
    _wait_tick(gains, replies[-1][1] + 1)
    for v, tick, _ in replies:
        assert log[tick] == (v, 2 * v)  # the reply's tick ran with the new values ...
        assert log.get(tick - 1, (None,))[0] != v  # ... and the tick before it did not
    assert [version for _, _, version in replies] == list(range(1, 41))
    # no tick saw one gain changed without the other
    assert all(y2 == 2 * y1 for y1, y2 in log.values())


def test_concurrent_requests_never_show_half_a_request(gains):
    log = _log_gain_outputs(gains)

    async def client(session, offset):
        for i in range(25):
            v = 10.0 * offset + i + 0.5
            async with session.post(gains.base + "/api/params",
                                    json={"set": {"g1.k": v, "g2.k": 2 * v}},
                                    headers={"X-Servolink-Secret": gains.secret}) as reply:
                assert reply.status == 200, await reply.text()

    async def run():
        async with aiohttp.ClientSession() as session:
            await asyncio.gather(*(client(session, n) for n in range(4)))

    asyncio.run(run())
    assert gains.sim.version == 100
    assert len(log) > 20
    assert all(y2 == 2 * y1 for y1, y2 in log.values())


# --------------------------------------------------------------------- hostile requests

def _hostile_requests():
    """(method, path, body bytes or None, headers) of requests that must all be refused."""
    def post(body, path="/api/params"):
        return ("POST", path, body if isinstance(body, bytes) else json.dumps(body).encode(), {})

    cases = [
        post(b"{"), post(b"nope"), post(b"[1, 2"), post(b"\xff\xfe\x00"), post(b""),
        post(b'{"set": {"baseline_m": NaN}}'), post(b'{"set": {"baseline_m": Infinity}}'),
        post(b"[" * 20000 + b"]" * 20000), post(b'{"set": {"baseline_m": 1e999999}}'),
        post([]), post("text"), post(42), post(None), post({"set": []}), post({"set": {}}),
        post({"sett": {"baseline_m": 0.05}}), post({"set": {"baseline_m": 0.05}, "x": 1}),
        post({"set": "baseline_m=0.05"}),
        # wrong types
        post({"set": {"detect_left.sat": "high"}}), post({"set": {"detect_left.sat": [1]}}),
        post({"set": {"detect_left.sat": [[1, 2], [3, 4]]}}),
        post({"set": {"detect_left.sat": [True, 255]}}),
        post({"set": {"detect_left/threshold.sat": ["a", "b"]}}),
        post({"set": {"baseline_m": {"a": 1}}}), post({"set": {"baseline_m": "fast"}}),
        post({"set": {"baseline_m": [0.05]}}), post({"set": {"baseline_m": True}}),
        post({"set": {"counter.limit": 1.5}}), post({"set": {"counter.limit": "7"}}),
        post({"set": {"detect_left/threshold.scale": "percent"}}),
        post({"set": {"detect_left/threshold.scale": 1}}),
        post({"set": {"rig.noise_std": None}}), post({"set": {"detect_left.hue": "red"}}),
        # out of range
        post({"set": {"detect_left.sat": [300, 255]}}),
        post({"set": {"detect_left.sat": [-1, 255]}}),
        post({"set": {"detect_left/threshold.sat": [0, 256]}}),
        post({"set": {"detect_left/threshold.chroma_full": 0}}),
        post({"set": {"counter.limit": -1}}), post({"set": {"baseline_m": -0.05}}),
        post({"set": {"rig.noise_std": -1}}), post({"set": {"rig.blur_sigma_px": -0.5}}),
        post({"set": {"baseline_m": 10 ** 400}}),
        # arithmetic is not code: restricted, bounded
        post({"set": {"baseline_m": "__import__('os').system('true')"}}),
        post({"set": {"baseline_m": "$baseline_m ** 100"}}),
        post({"set": {"baseline_m": "$nope * 2"}}), post({"set": {"baseline_m": "$" + "x" * 300}}),
        # one good value with one bad: nothing changes
        post({"set": {"detect_left.sat": [110, 255], "detect_right.sat": [300, 2]}}),
        post({"set": {"detect_left.sat": [110, 255], "nope": 1}}),
        post({"set": {"detect_left.sat": [110, 255], "rig.objects": []}}),
        # unknown names
        post({"set": {"nope": 1}}), post({"set": {"detect_left/threshold.nope": 1}}),
        post({"set": {"": 1}}), post({"set": {"x" * 10000: 1}}),
        post({"set": {"../../etc/passwd": 1}}), post({"set": {"detect_left.sta": [1, 2]}}),
        # structural parameters
        post({"set": {"rig.objects": []}}), post({"set": {"resolution": [640, 480]}}),
        post({"set": {"hfov_deg": 50}}), post({"set": {"rig.background": "plain"}}),
        post({"set": {"detect_left/threshold.soft_weight": False}}),
        post({"set": {"video.file": "/tmp/x.mp4"}}), post({"set": {"report.csv": "/etc/x"}}),
        # oversized bodies
        post(b'{"set": {"baseline_m": 0.05, "pad": "' + b"x" * (MAX_BODY + 10) + b'"}}'),
        post({"set": {f"n{i}": i for i in range(300)}}),
        # other requests
        *[("GET", path, None, {}) for path in (
            "/api/params?names=nope", "/api/nope", "/static/../../../etc/passwd",
            "/static/%2e%2e/server.py", "/api/watch?signals=nope",
            "/api/watch?signals=overlay.image", "/api/watch",
            "/api/watch?signals=localize.count&rate_hz=x",
            "/api/watch?signals=localize.count&rate_hz=-1",
            "/api/preview?signal=localize.count", "/api/preview?fps=1000",
            "/api/preview.jpg?signal=nope")],
        ("DELETE", "/api/params", None, {}), ("PUT", "/api/run", b"{}", {}),
        post({"action": "explode"}, "/api/run"), post({"action": "step"}, "/api/run"),
        post({"go": "stop"}, "/api/run"), post(b"stop", "/api/run"),
        post({"params_file": "/etc/cron.d/x"}, "/api/save"), post([], "/api/save"),
        ("POST", "/api/params", json.dumps({"set": {"baseline_m": 0.05}}).encode(),
         {"Origin": "http://evil.example"}),
        ("GET", "/api/model", None, {"Host": "evil.example"}),
        ("GET", "/api/model", None, {"Host": "127.0.0.1:1@evil.example"}),
        # issue 11: an opaque origin, a body not declared JSON, no or a wrong secret
        ("POST", "/api/params", json.dumps({"set": {"baseline_m": 0.05}}).encode(),
         {"Origin": "null"}),
        ("POST", "/api/run", b'{"action": "stop"}', {"Content-Type": "text/plain"}),
        ("POST", "/api/params", json.dumps({"set": {"baseline_m": 0.05}}).encode(),
         {"X-Servolink-Secret": ""}),
        ("POST", "/api/save", b"{}", {"X-Servolink-Secret": "wrong"}),
        # missing or wrong token
        ("GET", "/api/model", None, {"Authorization": ""}),
        ("POST", "/api/params", json.dumps({"set": {"baseline_m": 0.05}}).encode(),
         {"Authorization": ""}),
        ("POST", "/api/params", json.dumps({"set": {"baseline_m": 0.05}}).encode(),
         {"Authorization": "Bearer wrong"}),
        ("POST", "/api/run", b'{"action": "stop"}', {"Authorization": "Bearer "}),
        ("GET", "/api/watch?signals=localize.count&token=wrong", None, {"Authorization": ""}),
        ("GET", "/", None, {"Authorization": "Basic YTpi"}),
    ]
    return cases


@pytest.mark.parametrize("count", [1000])
def test_a_thousand_hostile_requests_are_refused_and_change_nothing(thesis, count):
    live = thesis
    cases = _hostile_requests()
    status, before = live.request("/api/params")
    version, tick0 = live.sim.version, live.sim.next_tick
    ticks_seen = []
    bad = []

    async def send(session, i):
        method, path, body, headers = cases[i % len(cases)]
        headers = {"Authorization": f"Bearer {live.server.token}",
                   "X-Servolink-Secret": live.secret, "Content-Type": "application/json",
                   **headers}
        if not headers["Authorization"]:
            del headers["Authorization"]
        async with session.request(method, live.base + path, data=body,
                                   headers=headers) as reply:
            text = await reply.text()
            try:
                error = json.loads(text).get("error")
            except (ValueError, AttributeError):
                error = None
            if not 400 <= reply.status < 500 or not isinstance(error, str) or not error:
                bad.append((method, path, (body or b"")[:80], reply.status, text[:200]))
        if i % 100 == 0:
            ticks_seen.append(live.sim.next_tick)

    async def run():
        connector = aiohttp.TCPConnector(limit=8)
        async with aiohttp.ClientSession(connector=connector, skip_auto_headers=["User-Agent"]
                                         ) as session:
            for start in range(0, count, 50):
                await asyncio.gather(*(send(session, i) for i in range(start, min(start + 50,
                                                                                   count))))

    asyncio.run(run())
    assert not bad, bad[:10]
    assert live.sim.version == version  # nothing was staged
    status, after = live.request("/api/params")
    assert after == before
    assert live.runner.state == RUNNING
    _wait_tick(live, live.sim.next_tick)  # still ticking
    assert live.sim.next_tick > tick0
    assert ticks_seen[-1] > ticks_seen[0] or len(ticks_seen) < 3


def test_a_token_server_refuses_requests_without_it(gains, write_graph):
    live = Live(compile_file(write_graph(TWO_GAINS, "token.yaml")), require_token=True)
    try:
        url = live.base + "/api/model"
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(url, timeout=5)
        assert info.value.code == 401
        assert "token" in json.loads(info.value.read())["error"]
        assert live.request("/api/model")[0] == 200  # bearer
        with urllib.request.urlopen(url + f"?token={live.server.token}&secret={live.secret}",
                                    timeout=5) as reply:
            assert reply.status == 200
        assert live.server.url.endswith(f"?token={live.server.token}")
    finally:
        live.close()


# ---------------------------------------------------------------------------- streams

def test_watch_streams_decimated_values(thesis):
    live = thesis
    url = (live.base.replace("http", "ws") + "/api/watch?signals=localize.count,localize.xyz"
           f"&rate_hz=5&token={live.server.token}&secret={live.secret}")

    async def run():
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(url) as ws:
                return [json.loads((await ws.receive(timeout=5)).data) for _ in range(3)]

    messages = asyncio.run(run())
    ticks = [m["tick"] for m in messages]
    assert all(k % 2 == 0 for k in ticks)  # 5 Hz of a 10 Hz model: every second tick
    # two ticks apart, or a multiple: the 5 Hz cap is also in wall-clock time (0.75 of
    # 0.2 s), so an even tick that comes early after a late one is left out
    assert all(b - a >= 2 and (b - a) % 2 == 0 for a, b in zip(ticks, ticks[1:]))
    for m in messages:
        assert m["t"] == pytest.approx(m["tick"] * 0.1)
        assert m["values"]["localize.count"] == 5
        assert len(m["values"]["localize.xyz"]) == 5 and len(m["values"]["localize.xyz"][0]) == 3


def test_preview_jpeg_and_mjpeg_stream(thesis):
    import cv2
    live = thesis
    status, data = live.request("/api/preview.jpg?signal=overlay.image")
    assert status == 200 and data[:2] == b"\xff\xd8" and data[-2:] == b"\xff\xd9"
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (240, 320, 3)

    # Three frames of a stream asked for at 2 fps. The server sends a frame at most every
    # half interval (it schedules the next one 0.75 interval after a send and sends up to
    # 0.25 interval early), so three frames take at least one interval, 0.5 s, from the
    # request, however slow the machine is; the 10 Hz model alone would give a new frame
    # every 0.1 s. The 10 s timeout of each read only guards against a hang.
    def frames(buffer):
        """The whole frames in buffer: (X-Tick, JPEG bytes)."""
        whole = []
        for part in buffer.split(b"--frame\r\n")[1:]:
            head, _, body = part.partition(b"\r\n\r\n")
            if b"Content-Length: " not in head:
                break
            length = int(head.split(b"Content-Length: ")[1].split(b"\r\n")[0])
            if len(body) < length:
                break
            whole.append((int(head.split(b"X-Tick: ")[1].split(b"\r\n")[0]), body[:length]))
        return whole

    async def run():
        async with aiohttp.ClientSession() as session:
            start = time.monotonic()
            async with session.get(live.base + f"/api/preview?fps=2&token={live.server.token}"
                                   f"&secret={live.secret}") as reply:
                assert reply.status == 200
                assert reply.headers["Content-Type"].startswith("multipart/x-mixed-replace")
                buffer = b""
                while len(frames(buffer)) < 3:
                    chunk = await asyncio.wait_for(reply.content.read(65536), 10.0)
                    assert chunk, "the stream ended"
                    buffer += chunk
                return frames(buffer)[:3], time.monotonic() - start

    received, elapsed = asyncio.run(run())
    assert elapsed >= 0.5  # never more than 2 frames a second: 2 half-intervals at least
    for _, jpeg in received:
        assert jpeg[:2] == b"\xff\xd8" and jpeg[-2:] == b"\xff\xd9"
    ticks = [tick for tick, _ in received]
    assert ticks == sorted(set(ticks))  # a newer frame each time, never one twice


def test_stats_fields(thesis):
    _wait_tick(thesis, 3)
    status, stats = thesis.request("/api/stats")
    assert status == 200
    assert stats["state"] == "running" and stats["tick"] >= 3
    assert stats["time"] == pytest.approx(stats["tick"] * 0.1)
    assert isinstance(stats["fps"], float) and stats["fps"] >= 0  # its value: test_pacing
    assert [r["period"] for r in stats["rates"]] == [pytest.approx(0.1), pytest.approx(1.0)]
    fast = stats["rates"][0]
    assert 0 < fast["median_ms"] <= fast["p99_ms"] and fast["overruns"] >= 0
    assert stats["version"] == thesis.sim.version
    assert stats["devices"] == {}  # the synthetic rig is no device


def test_stats_list_each_device_with_its_counters(write_graph):
    live = Live(compile_file(write_graph("""
        servolink: 1
        rate: 0.01
        blocks:
          t: {type: Clock}
          servo: {type: ServoSerial, params: {port: "loop://", template: "{angle:.2f}\\n"}}
        links:
          - t.y -> servo.angle_deg
        """)))
    try:
        _wait_tick(live, 5)
        deadline = time.monotonic() + 60  # a hang guard
        while time.monotonic() < deadline:
            status, stats = live.request("/api/stats")
            if stats["devices"]["servo"]["commands"] >= 1:
                break
            time.sleep(0.02)
        servo = stats["devices"]["servo"]
        assert servo["url"] == "loop://" and servo["connected"] is True
        assert servo["state"] == "up" and servo["faults"] == 0 and servo["commands"] >= 1
        assert servo["bytes_written"] >= 5  # at least one "0.00\n"
    finally:
        live.close()


# ------------------------------------------------------------------------ run control

def test_run_control_pause_step_resume_stop(gains):
    live = gains
    status, reply = live.request("/api/run", {"action": "pause"})
    assert status == 200 and reply["state"] == "paused"
    paused_at = live.sim.next_tick
    time.sleep(0.1)
    assert live.sim.next_tick == paused_at
    status, reply = live.request("/api/params", {"set": {"g1.k": 5.0, "g2.k": 10.0}})
    assert status == 202 and reply["pending"] and reply["tick"] is None
    assert live.sim.version == 0
    status, reply = live.request("/api/run", {"action": "step"})
    assert status == 200 and reply["tick"] == paused_at and reply["state"] == "paused"
    assert live.sim.version == 1 and live.sim.applied_at[1] == paused_at
    assert live.request("/api/params?names=g1.k")[1]["values"] == {"g1.k": 5.0}
    status, reply = live.request("/api/run", {"action": "resume"})
    assert status == 200 and reply["state"] == "running"
    _wait_tick(live, paused_at + 5)
    status, reply = live.request("/api/run", {"action": "stop"})
    assert status == 200 and reply["state"] == "stopped"
    live.thread.join(5)
    assert not live.thread.is_alive() and live.sim.stopped
    status, reply = live.request("/api/params", {"set": {"g1.k": 1.0}})
    assert status == 409 and "stopped" in reply["error"]


def test_save_calls_the_save_module_or_says_it_is_missing(gains):
    status, reply = gains.request("/api/save", {})
    assert status in (200, 422, 501)
    assert status != 501 or "save" in reply["error"]


# ---------------------------------------------------------------------------- pacing

def test_pacer_releases_ticks_on_the_base_period(write_graph):
    sim = Simulator(compile_file(write_graph(TWO_GAINS)))
    stats = TickStats(sim)
    sim.monitor = stats.record
    runner = Runner(sim, stats, steps=41)
    start = time.monotonic()  # the pacer's first release is later than this
    assert runner.run() == 41
    elapsed = time.monotonic() - start
    # tick 40 is released 40 periods of 5 ms after the first, or later after skipped
    # releases on a busy machine, never earlier (the exact schedule: test_pacing.py)
    assert elapsed >= 40 * 0.005
    assert runner.state == STOPPED and sim.stopped and stats.ticks == 41
    assert len(stats.lateness) == 41 and min(np.array(stats.lateness)) >= 0


def test_pacer_counts_overruns_and_skips_late_releases(write_graph):
    sim = Simulator(compile_file(write_graph(TWO_GAINS)))
    stats = TickStats(sim)
    slow = {12}

    def monitor(k, elapsed):
        stats.record(k, elapsed)
        if k in slow:
            time.sleep(0.023)  # ends 18 ms after the next release: 4 releases missed

    sim.monitor = monitor
    runner = Runner(sim, stats, steps=30)
    start = time.monotonic()
    runner.run()
    elapsed = time.monotonic() - start
    assert stats.overruns[0] >= 1 and stats.skipped >= 4  # (>=: a shared machine hiccups)
    assert elapsed >= 0.005 * (29 + 4) - 0.003  # skipped, not queued: no burst to catch up


# ------------------------------------------------------------------------------- CLI

def test_cli_tune_runs_for_its_steps_and_prints_the_url(write_graph, tmp_path, capsys):
    graph = write_graph(TWO_GAINS)
    assert main(["run", graph, "--tune", "127.0.0.1:0", "--steps", "10"]) == 0
    err = capsys.readouterr().err
    assert "tuning server: http://127.0.0.1:" in err and "ran 10 ticks" in err
    assert "real time: 10 ticks" in err  # the statistics, as with --mode realtime
    log = tmp_path / "tuned.npz"
    assert main(["run", graph, "--tune", "127.0.0.1:0", "--steps", "5", "--log", str(log)]) == 0
    with np.load(log) as data:
        assert data["@run.tick_time"].shape == (5,)
    assert main(["run", graph, "--tune", "0", "--token", "s3cret", "--steps", "2"]) == 0
    err = capsys.readouterr().err  # not a terminal: the token is not printed (issue 11)
    assert "s3cret" not in err and "a token is required: given with --token" in err
    assert main(["run", graph, "--tune", "nope:port"]) == 2
    assert main(["run", graph, "--token", "x"]) == 2


def test_cli_params_file_overrides_like_set(write_graph, tmp_path, capsys):
    graph = write_graph(TWO_GAINS)
    params = tmp_path / "tuned.yaml"
    params.write_text("# saved\ng1.k: 4.0\ng2.k: 8.0\n")
    log = tmp_path / "run.csv"
    assert main(["run", graph, "--params", str(params), "--steps", "2", "--log", str(log),
                 "--signals", "g1.y,g2.y"]) == 0
    assert "g1.y,0.005,4.0" in log.read_text() and "g2.y,0.005,8.0" in log.read_text()
    params.write_text("[1, 2]\n")
    assert main(["run", graph, "--params", str(params), "--steps", "1"]) == 2
    assert "mapping" in capsys.readouterr().err
    params.write_text("g1.nope: 1\n")
    assert main(["run", graph, "--params", str(params), "--steps", "1"]) == 2


def test_cli_tune_without_aiohttp_says_how_to_install(write_graph, monkeypatch, capsys):
    import sys
    monkeypatch.setitem(sys.modules, "aiohttp", None)
    assert main(["run", write_graph(TWO_GAINS), "--tune", "0", "--steps", "1"]) == 2
    assert "pip install -e '.[tune]' in the checkout" in capsys.readouterr().err
