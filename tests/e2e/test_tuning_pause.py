"""POST /api/run pause while a tick is running, over a real server on 127.0.0.1: the reply
comes once the running tick has finished and carries its count, the same as /api/stats."""
from __future__ import annotations

import json
import threading
import urllib.request

import pytest

pytest.importorskip("aiohttp")

from servolink.runtime.api import registry  # noqa: E402
from servolink.runtime.api.block import Block, In  # noqa: E402
from servolink.runtime.build.compiler import compile_file  # noqa: E402
from servolink.runtime.run.pacing import PAUSED, RUNNING, Runner  # noqa: E402
from servolink.runtime.run.scheduler import Simulator  # noqa: E402
from servolink.runtime.tuning.server import TuningServer  # noqa: E402

HOLD_AT = 3  # the tick (0-based) inside which the block waits
ENTERED = threading.Event()  # the block is inside tick HOLD_AT
RELEASE = threading.Event()  # lets tick HOLD_AT finish


class HoldBlock(Block):
    """Waits inside its output at tick HOLD_AT until RELEASE is set."""

    inputs = (In("u"),)

    def start(self):
        self.calls = 0

    def output(self, u):
        if self.calls == HOLD_AT:
            ENTERED.set()
            RELEASE.wait(30)
        self.calls += 1


@pytest.fixture
def hold_block():
    registry.register(HoldBlock)
    ENTERED.clear()
    RELEASE.clear()
    yield
    RELEASE.set()
    registry._registry.pop(HoldBlock.type_name, None)


def _until(condition, tries=30_000):
    """Poll `condition` (a guard against a hang, not a time bound on the code)."""
    for _ in range(tries):
        if condition():
            return
        threading.Event().wait(0.001)
    pytest.fail("the condition never held")


def _request(base, path, body=None):
    data = None if body is None else json.dumps(body).encode()
    with urllib.request.urlopen(base + "/api/secret", timeout=30) as reply:
        secret = json.loads(reply.read())["secret"]  # what a client that is no browser reads
    req = urllib.request.Request(base + path, data=data,
                                 headers={"Content-Type": "application/json",
                                          "X-Servolink-Secret": secret},
                                 method="GET" if data is None else "POST")
    with urllib.request.urlopen(req, timeout=30) as reply:
        return json.loads(reply.read())


def test_pause_mid_tick_replies_after_the_tick_with_its_count(hold_block, write_graph):
    sim = Simulator(compile_file(write_graph("""
        servolink: 1
        rate: 0.01
        blocks:
          c: {type: Clock}
          hold: {type: HoldBlock}
        links: [c.y -> hold.u]
    """)))
    runner = Runner(sim, paced=False)
    server = TuningServer(sim, runner, port=0).start()
    base = f"http://127.0.0.1:{server.port}"
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    replies: list[dict] = []
    try:
        assert ENTERED.wait(30)  # ticks 0, 1, 2 done; tick 3 is running
        assert runner.state == RUNNING and sim.next_tick == HOLD_AT
        pauser = threading.Thread(
            target=lambda: replies.append(_request(base, "/api/run", {"action": "pause"})))
        pauser.start()
        # /api/stats is served by the same event loop: once it says paused, the pause
        # request has been taken up; the tick is still held, so no reply may have come.
        _until(lambda: _request(base, "/api/stats")["state"] == PAUSED)
        stats = _request(base, "/api/stats")
        assert stats["tick"] == HOLD_AT - 1 and stats["ticks"] == HOLD_AT
        assert not replies, f"pause replied while tick {HOLD_AT} was running: {replies}"
        RELEASE.set()
        pauser.join(30)
        assert replies and replies[0]["state"] == PAUSED
        # ticks 0..3 have run: the last is tick 3, four ticks counted, none started after
        assert replies[0]["tick"] == HOLD_AT
        stats = _request(base, "/api/stats")
        assert stats["tick"] == HOLD_AT and stats["ticks"] == HOLD_AT + 1
        assert sim.next_tick == HOLD_AT + 1
        stepped = _request(base, "/api/run", {"action": "step"})
        assert stepped["tick"] == replies[0]["tick"] + 1
    finally:
        RELEASE.set()
        runner.stop()
        thread.join(10)
        server.close()


def test_pause_from_another_thread_returns_at_a_tick_boundary(hold_block, write_graph):
    """Runner.pause() itself: it returns only once the running tick is over."""
    sim = Simulator(compile_file(write_graph("""
        servolink: 1
        rate: 0.01
        blocks:
          c: {type: Clock}
          hold: {type: HoldBlock}
        links: [c.y -> hold.u]
    """)))
    runner = Runner(sim, paced=False)
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    done: list[tuple[bool, int]] = []
    try:
        assert ENTERED.wait(30)
        pauser = threading.Thread(target=lambda: done.append((runner.pause(),
                                                              sim.next_tick)))
        pauser.start()
        _until(lambda: runner.state == PAUSED)  # registered while the tick is held
        assert not done
        RELEASE.set()
        pauser.join(30)
        assert done == [(True, HOLD_AT + 1)]
    finally:
        RELEASE.set()
        runner.stop()
        thread.join(10)
