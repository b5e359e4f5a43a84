"""The live-tuning server (docs/tuning-api.md): aiohttp on its own thread and event loop.

The scheduler never waits for it except while it reads one consistent version (values,
a preview frame) under the simulator's tick lock. Values are validated here, staged whole
with Simulator.stage (plan_changes checks them on copies of the blocks, never on the
running ones), and committed by the scheduler between two ticks; signals leave through
the Monitor hook as copies.

This module is the server's lifecycle (thread, loop, routes, start and close); the
request gate is in security.py, the replies in replies.py, the handlers in handlers.py
and the watch and preview streams in streams.py.
"""
from __future__ import annotations

import asyncio
import concurrent.futures
import threading
from collections.abc import Callable
from typing import Any

from aiohttp import web

from ..run.pacing import Runner, TickStats
from ..run.scheduler import Simulator
from .handlers import Api
from .monitor import Monitor
from .names import Names
from .protocol import HEADER_TIMEOUT, MAX_CONNECTIONS, Limits, protocol_factory
from .replies import plain
from .security import MAX_BODY, Gate, add_security_headers
from .streams import Streams

# MAX_BODY and plain are part of this module's interface (tests and tools import them
# from here), though they live with the gate and the replies.
__all__ = ["MAX_BODY", "TuningServer", "plain"]
RECORD_FOLDER = "out/console"  # the record button's files (relative: to the run's folder)


class TuningServer:
    """Serve docs/tuning-api.md for one Simulator driven by a pacing.Runner.

    `start()` binds and returns once the server listens (`port` is then the real port,
    also for port 0); `close()` shuts it down. The token is required when the host is
    not loopback, when one is given, or when require_token is True."""

    def __init__(self, sim: Simulator, runner: Runner, host: str = "127.0.0.1",
                 port: int = 8765, token: str | None = None,
                 require_token: bool | None = None, header_timeout: float = HEADER_TIMEOUT,
                 max_connections: int = MAX_CONNECTIONS, record_folder: str = RECORD_FOLDER,
                 more_routes: Callable[[web.Application, Gate], None] | None = None,
                 recorder: Callable[[Simulator, str], Any] | None = None):
        self.sim = sim
        # routes a higher layer adds behind the same gate (the graph editor at /edit,
        # runtime/app/cli.py): this layer does not import them
        self.more_routes = more_routes
        self.model = sim.model
        self.runner = runner
        self.host = host
        self.port = port
        self.gate = Gate(host, token, require_token)
        self.header_timeout = header_timeout
        self.limits = Limits(max_connections)
        if runner.stats is None:
            runner.stats = TickStats(sim)
        self.stats = runner.stats
        self.monitor = Monitor(sim, self.stats)
        sim.monitor = self.monitor
        # the record button's recorder (runtime/app/span_record.py, which writes the app
        # layer's formats): given by the caller; without one, /api/record says so
        self.monitor.recorder = recorder(sim, record_folder) if recorder else None
        self._pool = concurrent.futures.ThreadPoolExecutor(8, "servolink-tune")
        self._encoder = concurrent.futures.ThreadPoolExecutor(2, "servolink-jpeg")
        names = Names(self.model)
        self.api = Api(sim, runner, self.stats, self.monitor, names, self.gate, self._pool,
                       self.monitor.recorder)
        self.streams = Streams(sim, self.monitor, names, self._pool, self._encoder)
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._ready = threading.Event()
        self._start_error: BaseException | None = None

    @property
    def token(self) -> str | None:
        return self.gate.token

    @property
    def require_token(self) -> bool:
        return self.gate.require_token

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        base = f"http://{host}:{self.port}/"
        return base + (f"?token={self.token}" if self.token else "")

    def start(self) -> TuningServer:
        self._thread = threading.Thread(target=self._serve, name="servolink-tuning",
                                        daemon=True)
        self._thread.start()
        self._ready.wait(15)
        if self._start_error is not None:
            raise self._start_error
        return self

    def close(self) -> None:
        loop = self._loop
        if loop is not None and self._thread is not None and self._thread.is_alive():
            loop.call_soon_threadsafe(self._stopping.set)
            self._thread.join(10)
        if self.sim.monitor is self.monitor:
            self.sim.monitor = None
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._encoder.shutdown(wait=False, cancel_futures=True)

    def _serve(self) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self._loop = loop
        try:
            loop.run_until_complete(self._main())
        except BaseException as exc:  # a bind failure: reported by start()
            self._start_error = exc
        finally:
            self._ready.set()
            loop.close()

    async def _main(self) -> None:
        self._stopping = asyncio.Event()
        api, streams = self.api, self.streams
        app = web.Application(middlewares=[self.gate.middleware], client_max_size=MAX_BODY)
        app.on_response_prepare.append(self._headers)
        app.router.add_get("/", api.page)
        app.router.add_get("/api/secret", api.get_secret)
        app.router.add_get("/static/{tail:.*}", api.static)
        app.router.add_get("/api/model", api.get_model)
        app.router.add_get("/api/params", api.get_params)
        app.router.add_post("/api/params", api.post_params)
        app.router.add_get("/api/stats", api.get_stats)
        app.router.add_post("/api/run", api.post_run)
        app.router.add_get("/api/watch", streams.watch)
        app.router.add_get("/api/preview", streams.preview)
        app.router.add_get("/api/preview.jpg", streams.preview_jpg)
        app.router.add_post("/api/save", api.post_save)
        if self.more_routes is not None:
            self.more_routes(app, self.gate)
        app.router.add_post("/api/record", api.post_record)
        runner = web.AppRunner(app, access_log=None, handle_signals=False,
                               shutdown_timeout=2.0, keepalive_timeout=self.header_timeout)
        await runner.setup()
        assert runner.server is not None
        # our own listener, not web.TCPSite: its connections are protocol.GuardedHandler
        listener = await asyncio.get_running_loop().create_server(
            protocol_factory(runner.server, self.limits, self.header_timeout),
            self.host, self.port, backlog=256, reuse_address=True)
        sockets = listener.sockets or []
        if sockets:
            self.port = sockets[0].getsockname()[1]
        self._ready.set()
        try:
            await self._stopping.wait()
        finally:
            listener.close()
            await self.streams.close()
            await runner.cleanup()

    @staticmethod
    async def _headers(request: web.Request, response: web.StreamResponse) -> None:
        add_security_headers(response, request.path)
