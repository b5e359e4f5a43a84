"""The graph editor's server: `servolink edit GRAPH` on loopback, and /edit on a running
graph's tuning server (docs/editor.md).

The page is runtime/editor/static/editor.html; its requests go to /api/edit/..., behind
the tuning server's gate (runtime/tuning/security.py: Host, Origin and the per-run secret
the page holds), since they write the graph file and start runs.
"""
from __future__ import annotations

import asyncio
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

from aiohttp import web

from ..api.errors import GraphError
from ..build import yamldoc
from ..tuning.address import is_loopback
from ..tuning.replies import ApiError, json_reply
from ..tuning.security import Gate, add_security_headers, read_body
from .layout import place
from .model import GraphDocument, connectable_kinds, palette

STATIC = Path(__file__).with_name("static")
RUN_START_TIMEOUT = 60.0  # s for a started run's dashboard to answer


def _json_safe(value: Any) -> Any:
    """JSON has no infinities (a default of max_area: inf): their YAML spelling, which
    the user may type back into a field."""
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if value != value else (".inf" if value > 0 else "-.inf")
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def _free_port(host: str) -> int:
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class Editor:
    """The documents of one editing session: the graph and the subsystems it opens."""

    def __init__(self, path: str, gate: Gate, host: str = "127.0.0.1"):
        self.document = GraphDocument(path)
        self.gate = gate
        self.host = host
        self.lock = threading.Lock()
        self.runs: list[subprocess.Popen] = []

    # -- requests ---------------------------------------------------------------------
    async def page(self, request: web.Request) -> web.Response:
        text = (STATIC / "editor.html").read_text(encoding="utf-8")
        text = text.replace('<meta name="servolink-secret" content="">',
                            f'<meta name="servolink-secret" content="{self.gate.secret}">')
        response = web.Response(text=text, content_type="text/html")
        response.headers["Cache-Control"] = "no-store"  # the page holds the secret
        gate = self.gate
        if gate.require_token and request.query.get("token"):  # for its script and style
            response.set_cookie("servolink_token", gate.token, httponly=True,
                                samesite="Strict")
        return response

    async def static(self, request: web.Request) -> web.StreamResponse:
        tail = request.match_info["tail"]
        if tail not in {p.name for p in STATIC.iterdir()}:
            raise ApiError(404, f"no file '/edit/static/{tail[:60]}'",
                           hint="the editor's files")
        return web.FileResponse(STATIC / tail)

    async def get_palette(self, request: web.Request) -> web.Response:
        return json_reply({"blocks": palette(), "kinds": connectable_kinds()})

    async def get_graph(self, request: web.Request) -> web.Response:
        view = request.query.get("view")
        return json_reply(await self._call(self._view, view))

    async def post_op(self, request: web.Request) -> web.Response:
        op = await read_body(request)
        if not isinstance(op, dict):
            raise ApiError(400, "an edit is a JSON object such as {\"op\": \"add_block\"}")
        return json_reply(await self._call(self._edit, op))

    async def post_undo(self, request: web.Request) -> web.Response:
        return json_reply(await self._call(self._history, "undo"))

    async def post_redo(self, request: web.Request) -> web.Response:
        return json_reply(await self._call(self._history, "redo"))

    async def get_diff(self, request: web.Request) -> web.Response:
        return json_reply({"diff": self.document.diff(), "file": self.document.path})

    async def post_save(self, request: web.Request) -> web.Response:
        return json_reply(await self._call(self._save))

    async def post_run(self, request: web.Request) -> web.Response:
        return json_reply(await self._call(self._run))

    # -- work (on a thread: a compile can take a moment) -------------------------------
    async def _call(self, func: Any, *args: Any) -> Any:
        try:
            return _json_safe(await asyncio.get_running_loop().run_in_executor(
                None, func, *args))
        except GraphError as exc:
            raise ApiError(400, str(exc)) from None

    def _view(self, view: str | None = None) -> dict:
        with self.lock:
            if view:
                return self._subsystem_view(view)
            self.document.refresh()
            data = self.document.view()
        data["auto_positions"] = place(data)
        data["editable"] = True
        return data

    def _subsystem_view(self, name: str) -> dict:
        """A subsystem instance's own graph, drawn read-only (its file is shared by every
        instance; edit it with `servolink edit` on that file)."""
        top = self.document.view()
        block = next((b for b in top["blocks"] if b["name"] == name and "subsystem_file"
                      in b), None)
        if block is None:
            raise GraphError(f"no subsystem instance '{name}' in the graph")
        data = GraphDocument(block["subsystem_file"]).view()
        data["messages"] = []  # the instance is compiled with the graph that holds it
        data["auto_positions"] = place(data)
        data["editable"] = False
        return data

    def _edit(self, op: dict) -> dict:
        with self.lock:
            self.document.apply(op)
        return self._view()

    def _history(self, which: str) -> dict:
        with self.lock:
            getattr(self.document, which)()
        return self._view()

    def _save(self) -> dict:
        with self.lock:
            result = self.document.save()
        return {**self._view(), "saved": result}

    def _run(self) -> dict:
        """Start `servolink run FILE --tune` on the saved file; its dashboard's address."""
        with self.lock:
            if self.document.dirty or not self.document.exists:
                raise GraphError("save the graph before running it",
                                 hint="the run reads the file")
            path = self.document.path
        port = _free_port(self.host)
        command = [sys.executable, "-m", "servolink.runtime.app.cli", "run", path,
                   "--tune", f"{self.host}:{port}"]
        log = open(os.path.join(os.path.dirname(path),  # noqa: SIM115 - kept by the run
                                "." + os.path.basename(path) + ".run.log"), "w")
        process = subprocess.Popen(command, cwd=os.path.dirname(path), stdout=log,
                                   stderr=subprocess.STDOUT)
        self.runs.append(process)
        host = f"[{self.host}]" if ":" in self.host else self.host
        url = f"http://{host}:{port}/"
        end = time.monotonic() + RUN_START_TIMEOUT
        while time.monotonic() < end:
            if process.poll() is not None:
                log.close()
                with open(log.name, encoding="utf-8", errors="replace") as handle:
                    tail = handle.read()[-600:]
                raise GraphError(f"the run ended at once (exit {process.returncode}): {tail}")
            try:
                with urllib.request.urlopen(url + "api/secret", timeout=2):
                    return {"url": url, "pid": process.pid}
            except (OSError, urllib.error.URLError):
                time.sleep(0.2)
        raise GraphError(f"the run's dashboard did not answer at {url}")

    def close(self) -> None:
        for process in self.runs:
            if process.poll() is None:
                process.terminate()
                try:
                    process.wait(10)
                except subprocess.TimeoutExpired:
                    process.kill()


def add_routes(app: web.Application, editor: Editor) -> None:
    """The editor's page at /edit and its requests at /api/edit/... (also on a tuning
    server, whose gate covers them)."""
    router = app.router
    router.add_get("/edit", editor.page)
    router.add_get("/edit/static/{tail}", editor.static)
    router.add_get("/api/edit/palette", editor.get_palette)
    router.add_get("/api/edit/graph", editor.get_graph)
    router.add_post("/api/edit/op", editor.post_op)
    router.add_post("/api/edit/undo", editor.post_undo)
    router.add_post("/api/edit/redo", editor.post_redo)
    router.add_get("/api/edit/diff", editor.get_diff)
    router.add_post("/api/edit/save", editor.post_save)
    router.add_post("/api/edit/run", editor.post_run)


async def _headers(request: web.Request, response: web.StreamResponse) -> None:
    add_security_headers(response, "/" if request.path == "/edit" else request.path)


def serve(path: str, host: str = "127.0.0.1", port: int = 8766,
          ready: Any = print) -> None:
    """Serve the editor for one graph file until interrupted."""
    if not is_loopback(host):
        raise GraphError(f"the editor serves loopback only, not {host}",
                         hint="it writes files and starts runs: use 127.0.0.1 (or an SSH "
                              "tunnel)")
    gate = Gate(host)
    editor = Editor(path, gate, host)
    app = web.Application(middlewares=[gate.middleware])
    app.on_response_prepare.append(_headers)
    add_routes(app, editor)

    async def root(request: web.Request) -> web.Response:
        raise web.HTTPFound("/edit")

    app.router.add_get("/", root)

    async def main() -> None:
        runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await runner.setup()
        site = web.TCPSite(runner, host, port)
        await site.start()
        bound = site._server.sockets[0].getsockname()[1] if site._server else port
        shown = f"[{host}]" if ":" in host else host
        ready(f"editing {yamldoc.shown_path(path)} at http://{shown}:{bound}/edit "
              "(Ctrl-C to stop)")
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):  # either: stop the runs started here
            loop.add_signal_handler(sig, stop.set)
        try:
            await stop.wait()
        finally:
            await runner.cleanup()

    try:
        asyncio.run(main())
    finally:
        editor.close()


__all__ = ["Editor", "add_routes", "serve"]
