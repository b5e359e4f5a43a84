"""The multi-rate, single-tasking, fixed-step scheduler (docs/semantics.md ST-7, ST-8).

At base tick k every task (rate group) with a sample hit runs, fastest first: its output
phase over its blocks in execution order, then its update phase. The clock (which tick is
now, and when it may start) is separate from the loop: `run()` is the simulation clock
(as fast as possible); a real-time pacer calls `tick()` once per period instead.

For speed, the calls of each distinct hit pattern are generated as straight-line Python
(`s[4] = o3(s[1], s[2])`) once at start; a tick is then a table lookup and one call.
Parameter changes are staged from any thread and applied between two ticks, all the
changes of one request together.
"""
from __future__ import annotations

import copy
import math
import threading
import time
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np

from . import concurrency
from ..api.block import Block, EndOfRun
from ..api.errors import GraphError, suggest
from ..build.model import ChangePlan, CompiledBlock, Model

MAX_TABLE = 100_000  # hit-pattern table entries; longer hyperperiods are computed per tick
MAX_ROLLED_BACK = 100  # Simulator.rolled_back keeps the latest ones


class Clock:
    """The current tick, read by blocks through Block.time."""

    def __init__(self, base_period: Fraction):
        self.tick = 0
        self.stop_requested = False  # Block.request_stop: the run ends after this tick
        self.numerator = base_period.numerator
        self.denominator = base_period.denominator

    def time_of(self, tick: int) -> float:
        return tick * self.numerator / self.denominator


class RunError(Exception):
    """A block failed while the model ran; names the block, the tick and the time."""


class Simulator:
    """Runs a compiled model. `log` names signals to record ('block.port')."""

    def __init__(self, model: Model, log: list[str] | None = None, threads: int | None = None):
        self.model = model
        self.threads = model.threads if threads is None else threads
        if not 1 <= self.threads <= 64:
            raise GraphError(f"threads = {self.threads}", hint="a number of threads from 1 to 64")
        self._runner = concurrency.Runner(self.threads) if self.threads > 1 else None
        self.clock = Clock(model.base_period)
        self.slots: list[Any] = [sig.initial for sig in model.signals]
        self.next_tick = 0
        self.started = False
        self.stopped = False
        self._started: list[CompiledBlock] = []
        self.version = 0  # of the parameters in force; bumped by every commit
        self._staged: list[tuple[int, ChangePlan]] = []
        self._stage_lock = threading.Lock()
        self._staged_version = 0
        # Live tuning and monitoring seams (runtime/tuning, runtime/pacing); unused, they
        # cost advance() one attribute test per call.
        self.monitor: Callable[[int, float], None] | None = None  # called after tick k
        self.applied_at: dict[int, int] = {}  # version -> the first tick it was in force
        self._applied = threading.Condition()
        # Held around each monitored tick, and by the tuning server around a read that must
        # see one version (values, a preview frame), so no read sees half a tick. Staging
        # does not take it: plan_changes validates on copies of the blocks and never
        # touches the running ones; _commit sets the values between two ticks.
        self.tick_lock = threading.Lock()
        # Commits on probation: (version, undo plan, first tick past it, affected paths)
        # until every block downstream of the change has run with it; a failure of one of
        # those blocks in that window rolls the change back (_roll_back).
        self._probation: list[tuple[int, ChangePlan, int, frozenset[str]]] = []
        self.rolled_back: list[tuple[int, str]] = []  # (version, the failure), latest last
        self.recorders: dict[str, tuple[list[int], list[Any]]] = {}
        self._log = self._check_log(log or [])
        owner = model.simulation
        if owner is not None and owner.started and not owner.stopped:
            raise GraphError("this model is running in another simulation (its blocks, "
                             "states and clocks are one set of objects)",
                             hint="stop that simulation first, or compile the graph again "
                                  "for two simulations at once")
        model.simulation = self  # an older, unstarted Simulator of the model is retired
        for cb in model.blocks:
            cb.block._clock = self.clock
        self._lines: dict[str, dict[int, str]] = {}
        self._build()

    # -- logging ----------------------------------------------------------------------
    def _check_log(self, names: list[str]) -> list[str]:
        for name in names:
            if name not in self.model.slot_of:
                raise GraphError(f"no signal '{name}' to log",
                                 hint=suggest(name, self.model.slot_of, "'block.port'"))
        for name in names:
            self.recorders[name] = ([], [])
        return names

    def recorded(self) -> dict[str, tuple[np.ndarray, list[Any]]]:
        """name -> (times in s, values)."""
        return {name: (np.array([self.clock.time_of(k) for k in ticks], dtype=float), values)
                for name, (ticks, values) in self.recorders.items()}

    # -- code generation --------------------------------------------------------------
    def _build(self) -> None:
        model = self.model
        namespace: dict[str, Any] = {"s": self.slots, "copy": np.array}
        self.layers: list[concurrency.Layer] = []  # each parallel layer and its measurements
        self._layer_names: dict[tuple, str] = {}
        self._producer_of_log: dict[CompiledBlock, list[str]] = {}
        for name in self._log:
            producer = model.by_path[model.signals[model.slot_of[name]].producer]
            self._producer_of_log.setdefault(producer, []).append(name)
        for i, cb in enumerate(model.blocks):
            namespace[f"o{i}"] = cb.block.output
            namespace[f"u{i}"] = cb.block.update
        self._guard_of: dict[int, str] = {}  # id(cb) -> "if c3.on: " (conditional.py)
        if model.conditionals:
            index = {id(cb): i for i, cb in enumerate(model.blocks)}
            for entry in model.conditionals.values():
                entry.control.block.slots = self.slots
                namespace[f"c{index[id(entry.control)]}"] = entry.control.block
            for cb in model.blocks:
                if cb.guards and cb.output_hit is not None:  # constants: at start (COND-13)
                    test = " and ".join(f"c{index[id(g)]}.on" for g in cb.guards)
                    self._guard_of[id(cb)] = f"if {test}: "
        for j, name in enumerate(self._log):
            ticks, values = self.recorders[name]
            namespace[f"t{j}"] = ticks.append
            namespace[f"v{j}"] = values.append
        self._namespace = namespace
        self._log_index = {name: j for j, name in enumerate(self._log)}
        constant = [cb for cb in model.blocks if cb.output_hit is None]
        constant_logs = [cb for cb in constant if cb in self._producer_of_log]
        self._constant_step = self._compile(
            "constant", self._calls(constant, "output") + self._log_calls(constant_logs))
        rates = sorted({r for cb in model.blocks for r in (cb.output_hit, cb.output_task,
                                                           cb.update_hit, cb.update_task)
                        if r is not None}, key=lambda r: (r.period, r.offset))
        self._rates = rates
        period = math.lcm(*(r.period for r in rates))
        self._settle = max((r.offset for r in rates), default=0)
        self._period = period
        patterns: dict[frozenset, Callable] = {}
        self._pattern_fn = patterns
        if self._settle + period <= MAX_TABLE:
            self._table = [self._pattern(k) for k in range(self._settle + period)]
        else:
            self._table = None

    def _hits(self, k: int) -> frozenset:
        return frozenset(r for r in self._rates if r.hits(k))

    def _pattern(self, k: int) -> Callable:
        hits = self._hits(k)
        fn = self._pattern_fn.get(hits)
        if fn is None:
            lines: list[str] = []
            for task in self.model.tasks:
                if task not in hits:
                    continue
                members = [cb for cb in self.model.blocks if cb.output_task == task
                           and cb.output_hit in hits]
                lines += self._output_phase(members)
                # A signal is logged at its block's own sample time (a 1/z transition's
                # output is a fast signal, though the block computes it at slow hits).
                logged = [cb for cb in self._producer_of_log if cb.output_task == task
                          and cb.tick_rate in hits]
                lines += self._log_calls(logged)
                updates = [cb for cb in self.model.blocks if cb.update_task == task
                           and cb.update_hit in hits]
                lines += self._calls(updates, "update")
            fn = self._compile(f"hits{len(self._pattern_fn)}", lines)
            self._pattern_fn[hits] = fn
        return fn

    def _output_phase(self, members: list[CompiledBlock]) -> list[tuple[str, str]]:
        if self._runner is None:
            return self._calls(members, "output")
        lines = []
        for layer in concurrency.layers(members, self.model):
            if len(layer) == 1:
                lines += self._calls(layer[0], "output")
                continue
            # one Layer, and one measurement, for these units in every pattern of hits
            key = tuple(tuple(cb.path for cb in unit) for unit in layer)
            name = self._layer_names.get(key)
            if name is None:
                name = self._layer_names[key] = f"_layer{len(self.layers)}"
                self.layers.append(self._layer(name, layer))
                self._namespace[name] = self.layers[-1]
            lines.append((f"{name}(k)", "(parallel layer)"))
        return lines

    def _layer(self, name: str, layer: list[list[CompiledBlock]]) -> concurrency.Layer:
        functions = [self._compile(f"{name}_unit{i}", self._calls(unit, "output"))
                     for i, unit in enumerate(layer)]
        parts = [concurrency.split(unit) for unit in layer]
        split = None
        if any(head for head, _ in parts) and any(tail for _, tail in parts):
            split = ([self._compile(f"{name}_head{i}", self._calls(head, "output"))
                      for i, (head, _) in enumerate(parts) if head],
                     [self._compile(f"{name}_tail{i}", self._calls(tail, "output"))
                      for i, (_, tail) in enumerate(parts) if tail])
        return concurrency.Layer(self._runner, functions, split)

    def _calls(self, members: list[CompiledBlock], phase: str) -> list[tuple[str, str]]:
        index = {id(cb): i for i, cb in enumerate(self.model.blocks)}
        guard_of = self._guard_of
        lines = []
        for cb in members:
            i = index[id(cb)]
            args = ", ".join(f"s[{slot}]" for slot in cb.in_slots)
            guard = guard_of.get(id(cb), "")  # inside a conditional subsystem: when it runs
            if phase == "update":
                lines.append((f"{guard}u{i}({args})", cb.path))
                continue
            outs = cb.out_slots
            target = "" if not outs else ", ".join(f"s[{o}]" for o in outs) + " = "
            lines.append((f"{guard}{target}o{i}({args})", cb.path))
        return lines

    def _log_calls(self, producers: list[CompiledBlock]) -> list[tuple[str, str]]:
        lines = []
        for cb in producers:
            for name in self._producer_of_log[cb]:
                j = self._log_index[name]
                slot = self.model.slot_of[name]
                kind = self.model.signals[slot].kind
                value = f"s[{slot}]" if kind == "scalar" else f"_keep(s[{slot}])"
                lines.append((f"t{j}(k); v{j}({value})", cb.path))
        return lines

    def _compile(self, tag: str, lines: list[tuple[str, str]]) -> Callable:
        filename = f"<servolink {self.model.name} {tag}>"
        body = "\n".join(f"    {code}" for code, _ in lines) or "    pass"
        source = f"def step(k):\n{body}\n"
        self._lines[filename] = {n + 2: path for n, (_, path) in enumerate(lines)}
        namespace = dict(self._namespace)
        namespace["_keep"] = _keep
        exec(compile(source, filename, "exec"), namespace)  # our own generated calls only
        return namespace["step"]

    # -- running ----------------------------------------------------------------------
    def start(self) -> None:
        """Initial states, then the constant blocks once. If a block fails to start, the
        blocks already started are stopped again before the error is raised."""
        if self.started:
            return
        self._check_owner()
        self.started = True
        try:
            for cb in self.model.blocks:
                try:
                    self._guard(cb.block.start, cb.path, "start")
                except GraphError as exc:  # a device that cannot open: where it is written
                    where = cb.param_sources.get(exc.param, (None, None, cb.where))[2] \
                        if exc.param else cb.where
                    raise exc.located(where.file, where.line, cb.path) from None
                self._started.append(cb)
            if self._staged:  # staged before the start: in force for the first step too
                self._commit(constants=False)
            self._run_guarded(self._constant_step, 0)
        except BaseException:
            self._stop_started(report=False)
            raise

    def _check_owner(self) -> None:
        if self.model.simulation is not self:
            raise RunError("a newer Simulator of this model has taken its blocks (their "
                           "clocks and states are its own now); run that one, or compile "
                           "the graph again for a second simulation")

    def stop(self) -> None:
        """Stop every started block once (files flushed, devices released)."""
        if self._runner is not None:
            self._runner.close()
        self._stop_started(report=True)

    def _stop_started(self, report: bool) -> None:
        self.stopped = True
        with self._applied:  # wake anyone waiting for a version that will never apply
            self._applied.notify_all()
        errors = []
        started, self._started = self._started, []
        for cb in started:  # actuators to their safe value first, while devices are open
            if type(cb.block).safe is not Block.safe:
                try:
                    cb.block.safe()
                except Exception as exc:
                    errors.append(RunError(f"{cb.path}: safe failed: "
                                           f"{type(exc).__name__}: {exc}"))
        for cb in started:
            try:
                cb.block.stop()
            except Exception as exc:  # keep stopping the others; report the first
                errors.append(RunError(f"{cb.path}: stop failed: {type(exc).__name__}: {exc}"))
        if errors and report:
            raise errors[0]

    def steps_for(self, duration: float) -> int:
        """Ticks whose time is within [0, duration] (the end time included, as Simulink)."""
        span = Fraction(repr(float(duration)))
        return math.floor(span / self.model.base_period) + 1

    def run(self, steps: int | None = None, duration: float | None = None) -> int:
        """Start (if needed), run, and stop; return the number of ticks run."""
        if steps is None:
            steps = self.steps_for(duration) if duration is not None else 1
        if self.stopped:
            raise RunError("this simulation has ended (its blocks are stopped); compile the "
                           "graph again for another run")
        try:
            self.start()
            return self.advance(steps)
        finally:
            self.stop()

    def advance(self, steps: int) -> int:
        """Run `steps` ticks from the current one as fast as possible."""
        if self.monitor is not None:
            return self._advance_monitored(steps)
        return self._advance(steps)

    def _advance_monitored(self, steps: int) -> int:
        """One tick at a time under tick_lock, timed; the monitor runs after each."""
        perf = time.perf_counter
        lock = self.tick_lock
        done = 0
        while done < steps:
            monitor = self.monitor
            if monitor is None:
                return done + self._advance(steps - done)
            k = self.next_tick
            with lock:
                start = perf()
                ran = self._advance(1)
                elapsed = perf() - start
            if not ran:
                return done
            done += 1
            monitor(k, elapsed)
        return done

    def _advance(self, steps: int) -> int:
        first = self.next_tick
        table, settle, period = self._table, self._settle, self._period
        limit = settle + period
        clock = self.clock
        if clock.stop_requested:
            return 0
        if self.model.simulation is not self:
            self._check_owner()
        k = first
        try:
            for k in range(first, first + steps):
                clock.tick = k
                try:
                    if self._staged:
                        self._commit()
                    if table is None:
                        self._pattern(k)(k)
                    elif k < limit:
                        table[k](k)
                    else:
                        table[settle + (k - settle) % period](k)
                except EndOfRun:
                    raise
                except Exception as exc:
                    if not self._probation or not self._roll_back(exc, k):
                        raise
                if clock.stop_requested:
                    self.next_tick = k + 1
                    return k + 1 - first
        except EndOfRun:
            self.next_tick = k
            return k - first
        except RunError:
            raise
        except GraphError as exc:  # bad data met while running: a run failure, with its time
            raise RunError(f"{exc} (at tick {k}, t = {clock.time_of(k):g} s)") from exc
        except Exception as exc:
            raise self._locate(exc, k) from exc
        self.next_tick = first + steps
        return steps

    def tick(self) -> int:
        """Run exactly the next tick (for a real-time pacer); 0 if the run ended."""
        return self.advance(1)

    # -- tuning -----------------------------------------------------------------------
    def stage(self, changes: dict[str, Any]) -> int:
        """Validate a change request now; it takes effect between two ticks, whole.

        Returns the parameter version that will be in force once it is applied."""
        # checks and the trial tick run on copies: the tick lock is held only to take them
        plan = self.model.plan_changes(changes, trial_inputs=self._trial_inputs)
        with self._stage_lock:
            self._staged_version += 1
            self._staged.append((self._staged_version, plan))
            return self._staged_version

    def _trial_inputs(self, blocks: list[CompiledBlock], slots: set[int]
                      ) -> tuple[dict[CompiledBlock, Block], dict[int, Any]] | None:
        """For Model.trial: deep copies of the blocks and copies of the slots' values, taken
        between two ticks (under tick_lock, which a monitored run holds around each tick;
        an unmonitored run stages from its own thread). None before the first tick."""
        with self.tick_lock:
            if self.next_tick == 0 or self.stopped:
                return None
            values = {slot: _keep(self.slots[slot]) for slot in slots}
            memo: dict[int, Any] = {}
            copies = {}
            for cb in blocks:
                try:
                    copies[cb] = copy.deepcopy(cb.block, memo)
                except Exception:  # noqa: BLE001 - a handle, a lock: not tried
                    continue
            return copies, values

    def _undo(self, plan: ChangePlan) -> ChangePlan:
        """The plan that puts back the values a plan changes (taken before applying it)."""
        undo = ChangePlan()
        undo.workspace = {entry: entry.raw for entry in plan.workspace}
        undo.blocks = {cb: {name: getattr(cb.block, name) for name in values}
                       for cb, values in plan.blocks.items()}
        return undo

    def _window(self, affected: list[CompiledBlock]) -> int:
        """Ticks until every affected block has had an output and an update hit."""
        rates = [r for cb in affected for r in (cb.output_hit, cb.update_hit) if r is not None]
        return max((r.period + r.offset for r in rates), default=1)

    def _roll_back(self, exc: Exception, k: int) -> bool:
        """A block failed at tick k: if it is downstream of a commit still on probation,
        put back the values of that commit and of every later one (newest first), record
        them in rolled_back and return True: the run goes on with the previous values. The
        failed tick is skipped, not re-run: the blocks before the failing one have already
        run it (a frame written, a count taken, a state advanced), so running it again
        would do those twice; the blocks after it keep their previous outputs for one
        tick, as for a missed frame. Constant blocks are recomputed with the restored
        values."""
        self._probation = [p for p in self._probation if k < p[2]]
        path = self._path_of(exc, k)
        hit = [i for i, (_v, _u, _end, paths) in enumerate(self._probation)
               if path == "?" or path in paths]
        if not hit:
            return False
        message = str(exc if isinstance(exc, RunError) else
                      RunError(f"{exc} (at tick {k})") if isinstance(exc, GraphError) else
                      self._locate(exc, k))
        undone, self._probation = self._probation[hit[0]:], self._probation[:hit[0]]
        for version, undo, _end, _paths in reversed(undone):
            self.model.apply(undo)
            self.rolled_back.append((version, message))
        del self.rolled_back[:-MAX_ROLLED_BACK]
        self._run_guarded(self._constant_step, k)
        return True

    def _path_of(self, exc: Exception, k: int) -> str:
        """The path of the block that raised exc ('?' when unknown)."""
        if isinstance(exc, GraphError) and exc.path:
            return exc.path
        cause = exc.__cause__ if isinstance(exc, RunError) and exc.__cause__ else exc
        if isinstance(cause, GraphError) and cause.path:
            return cause.path
        return str(self._locate(cause, k)).split(": ", 1)[0]

    def _commit(self, constants: bool = True) -> None:
        with self._stage_lock:
            staged, self._staged = self._staged, []
        tick = self.clock.tick
        for version, plan in staged:
            affected = self.model.downstream(plan.blocks)
            self._probation.append((version, self._undo(plan),
                                    tick + self._window(affected),
                                    frozenset(cb.path for cb in affected)))
            self.model.apply(plan)
            self.version = version
            self.applied_at[version] = tick
        if len(self.applied_at) > 4096:
            for old in sorted(self.applied_at)[:-2048]:
                del self.applied_at[old]
        with self._applied:
            self._applied.notify_all()
        if constants:
            self._run_guarded(self._constant_step, tick)

    def wait_applied(self, version: int, timeout: float | None = None) -> int | None:
        """Wait until parameter version `version` is in force; return the first tick that
        ran with it, or None on timeout (or if the run ended first)."""
        with self._applied:
            self._applied.wait_for(lambda: self.version >= version or self.stopped, timeout)
        if self.version < version:
            return None
        return self.applied_at.get(version)

    # -- errors -----------------------------------------------------------------------
    def _guard(self, fn: Callable, path: str, what: str) -> None:
        try:
            fn()
        except GraphError as exc:
            raise exc.located(path=path) from None
        except Exception as exc:
            raise RunError(f"{path}: {what} failed: {type(exc).__name__}: {exc}") from exc

    def _run_guarded(self, fn: Callable, k: int) -> None:
        try:
            fn(k)
        except GraphError:
            raise
        except Exception as exc:
            raise self._locate(exc, k) from exc

    def _locate(self, exc: Exception, k: int) -> RunError:
        path = "?"
        tb = exc.__traceback__
        while tb is not None:
            lines = self._lines.get(tb.tb_frame.f_code.co_filename)
            if lines is not None:
                path = lines.get(tb.tb_lineno, path)
            tb = tb.tb_next
        t = self.clock.time_of(k)
        return RunError(f"{path}: failed at tick {k} (t = {t:g} s): "
                        f"{type(exc).__name__}: {exc}")


def _keep(value: Any) -> Any:
    """A copy of a value that its producer may overwrite next tick."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, (list, dict, tuple)):
        return copy.deepcopy(value)
    return value


