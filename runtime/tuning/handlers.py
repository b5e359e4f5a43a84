"""The tuning API's request handlers: the page, model, parameters, stats, run, save.

A set request is checked here (names, tunability, each value), then staged whole with
Simulator.stage; the scheduler commits it between two ticks. Anything that takes the
simulator's locks runs on the server's thread pool, so the event loop never blocks
behind a running tick.
"""
from __future__ import annotations

import asyncio
import concurrent.futures
import time
from pathlib import Path
from typing import Any

from aiohttp import web

from ..api.errors import GraphError, suggest
from ..run.pacing import PAUSED, STOPPED, Runner, TickStats
from ..api.sampletime import CONSTANT
from ..run.mcap_log import signal_descriptions
from ..run.scheduler import Simulator
from .monitor import Monitor
from .names import Names
from .replies import ApiError, TooBig, json_reply, plain
from .save import save_tuned
from .security import Gate, read_body

MAX_NAMES = 256  # parameters in one request
APPLY_TIMEOUT = 2.0  # s to wait for a staged request to apply before replying 202
STATIC = Path(__file__).resolve().parent / "static"


class Api:
    def __init__(self, sim: Simulator, runner: Runner, stats: TickStats, monitor: Monitor,
                 names: Names, gate: Gate, pool: concurrent.futures.Executor,
                 recorder: Any = None):
        self.sim = sim
        self.model = sim.model
        self.runner = runner
        self.stats = stats
        self.monitor = monitor
        self.names = names
        self.gate = gate
        self.pool = pool
        self.recorder = recorder
        self.tuned: dict[str, None] = {}  # names set successfully since start, in order
        # Staging tries workspace values on the model's entries (plan_changes restores
        # them, under model.workspace_lock; blocks are checked on copies): a reply reads
        # the values under that lock, never a trial one, without waiting for a tick.
        self._validate_lock = self.model.workspace_lock

    async def _in_pool(self, fn: Any, *args: Any) -> Any:
        return await asyncio.get_running_loop().run_in_executor(self.pool, fn, *args)

    # -- the page ----------------------------------------------------------------
    async def page(self, request: web.Request) -> web.StreamResponse:
        """The dashboard, with the run's secret in a <meta> element: only a page of this
        origin can read it (docs/tuning-api.md, Security)."""
        try:
            text = (STATIC / "index.html").read_text(encoding="utf-8")
        except OSError:
            text = ("<!doctype html><title>servolink</title><p>The dashboard is not "
                    "installed (runtime/tuning/static/index.html). The API: "
                    "<a href='/api/model'>/api/model</a>.")
        text = text.replace('<meta name="servolink-secret" content="">',
                            f'<meta name="servolink-secret" content="{self.gate.secret}">')
        response = web.Response(text=text, content_type="text/html")
        gate = self.gate
        if gate.require_token and request.query.get("token"):  # for /static/* and scripts
            response.set_cookie("servolink_token", gate.token, httponly=True,
                                samesite="Strict")
        return response

    async def static(self, request: web.Request) -> web.StreamResponse:
        tail = request.match_info["tail"]
        root = STATIC.resolve()
        path = None
        if len(tail) <= 200 and "\0" not in tail:
            try:
                candidate = (root / tail).resolve()
                if candidate.is_relative_to(root) and candidate.is_file():
                    path = candidate
            except (OSError, ValueError):  # a name too long for the file system ...
                path = None
        if path is None:
            raise ApiError(404, f"no file '/static/{tail[:60]}'", hint="the dashboard's files")
        return web.FileResponse(path)

    async def get_secret(self, request: web.Request) -> web.Response:
        """The run's secret, for clients that are not a browser (the gate refuses this
        request when it carries an Origin or Sec-Fetch-* header)."""
        return json_reply({"secret": self.gate.secret, "header": "X-Servolink-Secret"})

    # -- model and parameters --------------------------------------------------------
    def _describe_model(self) -> dict:
        model, sim = self.model, self.sim
        block_params = self.names.block_params
        with sim.tick_lock, model.workspace_lock:
            current = {name: getattr(cb.block, pname)
                       for name, (cb, pname, _) in block_params.items()}
            workspace = {name: entry.value for name, entry in model.workspace.items()}
            version, tick = sim.version, sim.next_tick - 1
        blocks = []
        by_block: dict[str, list] = {}
        for name, (cb, pname, decl) in block_params.items():
            info = decl.describe(cb.block)  # bounds in force for this block
            info.pop("required", None)
            entry = {"name": pname, "full_name": name, **info}
            try:
                entry["value"] = plain(current[name], [10_000])
            except TooBig:
                entry["value"], entry["omitted"] = None, True
            try:
                entry["default"] = plain(decl.default, [10_000])
            except TooBig:
                entry["default"] = None
            by_block.setdefault(cb.path, []).append(entry)
        for cb in model.blocks:
            blocks.append({"path": cb.path, "type": cb.block.type_name,
                           "rate": "constant" if cb.rate == CONSTANT else str(cb.rate),
                           "inserted": cb.inserted, "params": by_block.get(cb.path, [])})
        entries = []
        for name, entry in model.workspace.items():
            try:
                value = plain(workspace[name], [10_000])
            except TooBig:
                value = None
            entries.append({"name": name, "value": value,
                            "tunable": model.workspace_tunable(entry) is None,
                            "used_by": [f"{cb.path}.{p}"
                                        for cb, p in model.workspace_dependents(entry)]})
        rates = [{"period": float(t.period * model.base_period),
                  "offset": float(t.offset * model.base_period),
                  "name": model.rate_of_task(t)} for t in model.tasks]
        described = signal_descriptions(model)
        signals = [{"name": s.name, "kind": s.kind,
                    "rate": "constant" if s.rate == CONSTANT else str(s.rate),
                    "units": described[s.name]["units"]}
                   for s in self.names.signals.values()]
        return {"name": model.name, "file": model.file,
                "base_period": float(model.base_period), "version": version, "tick": tick,
                "state": self.runner.state, "rates": rates, "blocks": blocks,
                "workspace": entries, "signals": signals}

    async def get_model(self, request: web.Request) -> web.Response:
        return json_reply(await self._in_pool(self._describe_model))

    def _reply_values(self, found: dict[str, tuple]) -> dict:
        with self._validate_lock:  # no trial values; a later version may show, never half
            values = {name: Names.current(f) for name, f in found.items()}
        return {name: plain(v) for name, v in values.items()}

    def _read_values(self, found: dict[str, tuple]) -> tuple[int, dict]:
        with self.sim.tick_lock, self.model.workspace_lock:  # one consistent version
            values = {name: Names.current(f) for name, f in found.items()}
            version = self.sim.version
        return version, {name: plain(v) for name, v in values.items()}

    async def get_params(self, request: web.Request) -> web.Response:
        text = request.query.get("names")
        if text is None:
            names = [name for name, _, _ in self.model.tunable_parameters()]
        else:
            names = [n.strip() for n in text.split(",") if n.strip()]
            if len(names) > MAX_NAMES:
                raise ApiError(400, f"{len(names)} names in one request",
                               hint=f"at most {MAX_NAMES}")
        found = {name: self.names.lookup(name) for name in names}
        version, values = await self._in_pool(self._read_values, found)
        return json_reply({"version": version, "values": values})

    def _check_set(self, body: Any) -> dict[str, Any]:
        shape = 'a JSON object {"set": {"name": value, ...}}'
        if not isinstance(body, dict) or set(body) != {"set"}:
            raise ApiError(400, "the body must be an object with one key, 'set'", hint=shape)
        changes = body["set"]
        if not isinstance(changes, dict) or not changes:
            raise ApiError(400, "'set' must be a non-empty object of names to values",
                           hint=shape)
        if len(changes) > MAX_NAMES:
            raise ApiError(400, f"{len(changes)} parameters in one request",
                           hint=f"at most {MAX_NAMES}")
        for name, value in changes.items():
            found = self.names.lookup(name)
            if found[0] == "workspace":
                culprit = self.model.workspace_tunable(found[1])
                if culprit:
                    raise ApiError(409, f"workspace parameter '{name}' is not tunable",
                                   name=name, hint=f"it sets {culprit}, which only changes "
                                                   "with a restart (--set or the graph file)")
                continue
            _, cb, pname, decl = found
            if not decl.tunable:
                raise ApiError(409, f"parameter '{name}' is not tunable", name=name,
                               hint="it changes the block's structure; set it in the graph "
                                    "file or with --set before the run")
            try:
                decl.validate(value)
            except GraphError as exc:
                raise ApiError(422, f"{name}: {exc.message}", name=name,
                               hint=exc.hint or decl.accepted()) from None
            except Exception as exc:  # noqa: BLE001 - a value no validator expected
                raise ApiError(422, f"{name}: {type(exc).__name__}: {str(exc)[:200]}",
                               name=name, hint=decl.accepted()) from None
        return changes
    def _stage(self, changes: dict[str, Any]) -> int:
        try:
            with self._validate_lock:
                return self.sim.stage(changes)
        except GraphError as exc:
            name = exc.path if exc.path in changes else None
            if name is None and exc.path:  # a block path: the request's name behind it
                name = next((n for n in changes if n.startswith(exc.path + ".")), None)
            if name is None and exc.path in self.model.by_path:
                cb = self.model.by_path[exc.path]
                name = next((n for n in changes if n in self.model.workspace and any(
                    b is cb for b, _ in self.model.workspace_dependents(
                        self.model.workspace[n]))), exc.path)
            raise ApiError(422, str(GraphError(exc.message, path=exc.path)), name=name,
                           hint=exc.hint) from None
        except Exception as exc:  # noqa: BLE001 - a block's check() met an odd value
            raise ApiError(422, f"refused: {type(exc).__name__}: {str(exc)[:200]}",
                           name=", ".join(list(changes)[:5]),
                           hint="see GET /api/model for what each parameter accepts") \
                from None

    def _wait_applied(self, version: int) -> int | None:
        deadline = time.monotonic() + APPLY_TIMEOUT
        while True:
            tick = self.sim.wait_applied(version, 0.05)
            if tick is not None or self.sim.version >= version:
                return tick
            if self.runner.state in (PAUSED, STOPPED) or time.monotonic() > deadline:
                return None

    async def post_params(self, request: web.Request) -> web.Response:
        changes = self._check_set(await read_body(request))
        if self.runner.state == STOPPED or self.sim.stopped:
            raise ApiError(409, "the run has stopped; nothing more can change",
                           hint="start the run again")
        version = await self._in_pool(self._stage, changes)
        for name in changes:
            self.tuned[name] = None
        tick = None
        if self.runner.state != PAUSED:
            tick = await self._in_pool(self._wait_applied, version)
        if tick is None:  # paused (applies at the next step) or not applied yet
            return json_reply({"version": version, "tick": None, "pending": True,
                               "state": self.runner.state, "values": plain(changes)}, 202)
        found = {name: self.names.lookup(name) for name in changes}
        values = await self._in_pool(self._reply_values, found)
        return json_reply({"version": version, "tick": tick, "values": values})

    # -- stats and run control ------------------------------------------------------
    def _tick_fields(self) -> dict:
        tick = self.sim.next_tick - 1
        return {"state": self.runner.state, "tick": tick,
                "time": self.sim.clock.time_of(max(tick, 0))}

    async def get_stats(self, request: web.Request) -> web.Response:
        stats = self.stats
        return json_reply({**self._tick_fields(), "fps": stats.fps(),
                           "version": self.sim.version, "ticks": stats.ticks,
                           "rolled_back": [list(r) for r in self.sim.rolled_back],
                           "skipped": stats.skipped, "rates": stats.snapshot(),
                           "devices": plain(stats.device_stats()),
                           "requests": self.gate.requests, "refused": self.gate.refused,
                           "watchers": self.monitor.watch_count(),
                           "recording": self.recorder.state() if self.recorder else None})

    async def post_run(self, request: web.Request) -> web.Response:
        body = await read_body(request)
        actions = ("pause", "resume", "step", "stop")
        if not isinstance(body, dict) or set(body) != {"action"}:
            raise ApiError(400, "the body must be an object with one key, 'action'",
                           hint='{"action": "pause" | "resume" | "step" | "stop"}')
        action = body["action"]
        if action not in actions:
            raise ApiError(422, f"unknown action {str(action)[:40]!r}", name="action",
                           hint=suggest(str(action), actions, "one of"))
        runner = self.runner
        if runner.state == STOPPED and action != "stop":
            raise ApiError(409, "the run has stopped", name="action",
                           hint="start the run again")
        if action == "pause":  # the reply's tick is the last one run: wait for its end
            await self._in_pool(runner.pause, 5.0)
        elif action == "resume":
            runner.resume()
        elif action == "step":
            if runner.state != PAUSED:
                raise ApiError(409, f"cannot step while {runner.state}", name="action",
                               hint='pause first: {"action": "pause"}')
            await self._in_pool(runner.step, 5.0)
        else:
            runner.stop()
            await self._in_pool(runner.finished.wait, 5.0)
        return json_reply(self._tick_fields())

    # -- record -------------------------------------------------------------------
    async def post_record(self, request: web.Request) -> web.Response:
        """The console's record button (runtime/app/span_record.py): start, then stop
        and write."""
        body = await read_body(request)
        shape = '{"action": "start", "format": "npz" | "csv" | "mcap", "images": [...]}' \
                ' or {"action": "stop"}'
        if not isinstance(body, dict) or body.get("action") not in ("start", "stop") \
                or set(body) - {"action", "format", "images"} or self.recorder is None:
            raise ApiError(400, "the body must say what to do", hint=shape)
        if body["action"] == "start":
            if self.runner.state == STOPPED:
                raise ApiError(409, "the run has stopped", name="action",
                               hint="start the run again")
            return json_reply(self.recorder.start(body.get("format", "npz"),
                                                  body.get("images", [])))
        try:
            return json_reply(plain(await self._in_pool(self.recorder.stop)))
        except GraphError as exc:
            raise ApiError(409, f"cannot write the recording: {exc}", hint=exc.hint) from None

    # -- save ---------------------------------------------------------------------
    async def post_save(self, request: web.Request) -> web.Response:
        body = await read_body(request, empty={})
        if not isinstance(body, dict) or set(body) - {"params_file", "preview"}:
            raise ApiError(400, "the body must be {} (or {\"preview\": true})",
                           hint="POST /api/save with {}; {\"preview\": true} gives the diff "
                                "and writes nothing")
        preview = body.get("preview", False)
        if not isinstance(preview, bool):
            raise ApiError(422, "'preview' must be true or false", name="preview")
        if "params_file" in body:
            raise ApiError(403, "the server writes only the graph file",
                           name="params_file",
                           hint="save a parameter set with the CLI client: servolink tune "
                                "URL get > FILE")
        found = {name: self.names.lookup(name) for name in self.tuned}
        _, values = await self._in_pool(self._read_values, found)

        def save() -> Any:
            return save_tuned(self.model, self.model.file, values, write=not preview)

        try:
            result = await self._in_pool(save)
        except GraphError as exc:
            where = GraphError(exc.message, file=exc.file, line=exc.line, path=exc.path)
            raise ApiError(422, f"cannot save: {where}", hint=exc.hint) from None
        except OSError as exc:
            raise ApiError(409, f"cannot save: {exc.strerror or exc}",
                           hint="check the graph file's folder is writable") from None
        return json_reply(plain(result))
