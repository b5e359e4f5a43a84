"""Issue 11's fuzz of the tuning API itself: hypothesis draws values for every tunable
parameter of the thesis graph from its declaration (tests/integration/test_tuning_fuzz.py's
strategies) and POSTs them to a real tuning server on loopback, as JSON text (NaN and
Infinity included, which Python's JSON reader accepts). Whatever the reply, the server
never answers 500 and the run never ends or stalls: after every request the tick count
goes on increasing and the run's state is not stopped."""
import json
import time

import pytest
from hypothesis import HealthCheck, given, settings

from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.pacing import STOPPED
from tests.e2e.test_tuning_server import Live
from tests.integration.test_tuning_fuzz import NAMES, THESIS, _declaration, _sets, values_for

ANSWERS = {200, 202, 400, 404, 409, 413, 415, 422}  # never 500; refusals say why


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    server = Live(compile_file(THESIS, _sets(str(folder))), paced=False)
    yield server
    server.close()


def _ticks_go_on(live, since: int) -> int:
    """Wait (a hang guard, not a time bound on the run) until the run has ticked past
    `since`; return the tick."""
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        status, stats = live.request("/api/stats")
        assert status == 200 and stats["state"] != STOPPED, stats
        if stats["tick"] > since:
            return stats["tick"]
        time.sleep(0.01)
    raise AssertionError(f"the run stalled at tick {since}")


@pytest.mark.parametrize("name", NAMES)
def test_no_request_ends_or_stalls_the_run(live, name):
    model = live.sim.model
    found = {n: d for n, d, _v in model.tunable_parameters()}[name]
    decl, owner = _declaration(model, name, found)

    @settings(max_examples=4, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(value=values_for(decl, owner))
    def post(value):
        _, before = live.request("/api/stats")
        text = json.dumps({"set": {name: value}}, allow_nan=True).encode()
        status, reply = live.request("/api/params", raw=text)
        assert status in ANSWERS, (status, reply)
        _ticks_go_on(live, before["tick"])

    post()
    assert live.runner.state != STOPPED
