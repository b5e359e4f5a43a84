"""Multi-tasking (`servolink run --tasking multi`): each rate group in its own thread.

After docs/semantics.md ST-9..ST-12 and RT-5..RT-12. Task 0 (the fastest rate group) runs in
the calling thread, the *driver*, which is also the base-rate clock: a real-time Runner
(runtime/pacing.py) paces it exactly as it paces the single-tasking Simulator. Every
slower task has its own thread, released by the driver at its sample hits, as
`rt_OneStep` does (ST-10); its work then runs beside the following fast ticks.

What "priority" means here. Python threads have no priorities, so rate-monotonic
priority is obtained by *who waits for whom*: a faster task never waits for a slower one
except where the semantics require it (the release rule below); a slower task waits for
the faster tasks of its own instant. A slow task's time is spent concurrently with the
fast ticks: OpenCV and numpy release the GIL, so a slow vision group truly runs beside
the frame-rate group; pure-Python slow work shares the interpreter with it (and may make
the fast ticks later: that shows up as lateness and overruns, never as wrong values).

Ordering rules (k is a base tick; "task i hits k" per its rate):

1. At tick k, before anything of tick k runs, the driver checks every slower task that
   hits k. One whose previous instance is still running is in overrun (ST-10 step 3,
   ST-12): in real time (`realtime=True`) the overrun is counted for that rate and the
   release at k is skipped (never queued); in simulation (as fast as possible) the driver
   waits for that instance to finish instead, so a simulation never overruns.
2. The driver then runs task 0's work for tick k (if task 0 hits k): its blocks, the
   output part of every Rate Transition that runs "at the slow rate in the fast task"
   (RT-6, RT-7), its logs and its updates.
3. Then it releases the slower tasks hitting k, fastest first. A released task i waits,
   before it runs instance k, for every faster released task that hits k to finish its
   instance k (a medium task computes the ZOH value a slow task reads at the same
   instant). Then it runs and marks instance k done.

Why this gives the single-tasking numbers (ST-11), for graphs whose cross-rate
connections all go through deterministic Rate Transitions (others are rejected):

- fast -> slow (ZOH): the RT's output runs in the fast task at the slow hit and writes
  the slot the slow task reads; it is written again only at the next slow hit, and by
  rule 1 the slow instance that reads it has finished by then. The slow task reads a
  value that does not change under it: u(j*T_slow).
- slow -> fast (1/z): double buffered. The RT's update runs in the slow task and writes a
  *back* buffer; the RT's output runs in the fast task at the slow hit and first *flips*
  (the back buffer becomes the front one the output reads). By rule 1 the slow instance
  j-1 has finished and written the back buffer before the flip at hit j, and the slow
  instance j (released after the fast work of tick j) writes only after it: the fast side
  reads u((j-1)*T_slow), as in single-tasking.
- Each signal is written by one task, logged by the task that writes it, and each block's
  `self.time` reads its own task's clock.

After an overrun (real time only) determinism is given up for that release (the counts
say so), integrity is not: a buffer flip and a slot write are single reference
assignments. Live tuning (`--tune`) needs single-tasking.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from ..api.block import EndOfRun
from ..api.errors import GraphError
from ..api.text import counted
from ..build.model import CompiledBlock, Model
from ..api.sampletime import TickRate, hit_subset
from .scheduler import Clock, RunError, Simulator

_NOTHING = object()


class _Task:
    """One slower rate group: its thread, its clock, its release and done counters."""

    def __init__(self, owner: MultiTaskSimulator, index: int, rate: TickRate):
        self.owner = owner
        self.index = index
        self.rate = rate
        self.clock = Clock(owner.model.base_period)
        self.released = -1  # the last instance (tick) released
        self.done = -1  # the last instance finished
        self.thread = threading.Thread(target=self._loop, daemon=True,
                                       name=f"servolink task {index} "
                                            f"({counted(rate.period, 'tick')})")

    @property
    def busy(self) -> bool:
        return self.released > self.done

    def _loop(self) -> None:
        owner = self.owner
        cond = owner._cond
        faster = owner._tasks[:self.index - 1]  # the slower tasks faster than this one
        while True:
            with cond:
                while not self.busy and not owner._closing:
                    cond.wait()
                if not self.busy:
                    return
                k = self.released
                # rule 3: the faster tasks released at k finish instance k first
                while any(t.released == k and t.done < k for t in faster):
                    cond.wait()
            try:
                self.clock.tick = k
                owner._task_fn(self.index, k)(k)
            except BaseException as exc:  # reported by the driver at its next tick
                with cond:
                    if owner._failure is None:
                        owner._failure = (exc, k)
            with cond:
                self.done = k
                cond.notify_all()


class MultiTaskSimulator:
    """Runs a compiled model with one thread per rate group (see the module docstring).

    The interface is the Simulator's that runtime/pacing.Runner and the command line use:
    start, tick, advance, run, stop, next_tick, recorded, steps_for, clock, monitor.
    `realtime`: overrunning releases of slower tasks are skipped and counted (True), or
    waited for (False: simulation as fast as possible). `on_overrun(task_index)` is
    called for each skipped release."""

    def __init__(self, model: Model, log: list[str] | None = None,
                 threads: int | None = None, realtime: bool = False):
        self.sim = sim = Simulator(model, log=log, threads=threads)
        self.model = model
        self.clock = sim.clock
        self.realtime = realtime
        self.monitor: Callable[[int, float], None] | None = None
        self.on_overrun: Callable[[int], None] | None = None
        self.tick_lock = sim.tick_lock
        self.overruns = [0] * len(model.tasks)
        self._cond = threading.Condition()
        self._closing = False
        self._failure: tuple[BaseException, int] | None = None
        self._tasks = [_Task(self, i, rate) for i, rate in enumerate(model.tasks) if i > 0]
        self._fns: dict[tuple[int, frozenset], Callable] = {}
        self._build_lock = threading.Lock()
        self._check_transfers()
        self._buffers()
        for cb in model.blocks:
            index = model.task_index(cb.output_task)
            if index:
                cb.block._clock = self._tasks[index - 1].clock

    # -- build ------------------------------------------------------------------------
    def _check_transfers(self) -> None:
        """Every value read across tasks must come through a deterministic transfer."""
        model = self.model
        for entry in model.conditionals.values():  # COND-12: the control's flag, one task
            task = entry.control.output_task
            for cb in entry.members:
                if {cb.output_task, cb.update_task} - {None, task}:
                    raise GraphError(
                        f"multi-tasking: it is in conditional subsystem '{entry.path}' but "
                        f"runs in another rate group than its {entry.spec.kind} signal "
                        f"({entry.signal})", path=cb.path,
                        hint="give the blocks of a conditional subsystem the rate of its "
                             "control signal, or run with --tasking single")
        for cb in model.blocks:
            readers = {cb.update_task} if _split(cb) else {cb.output_task, cb.update_task}
            for reader in readers - {None}:
                for slot in cb.in_slots:
                    producer = model.by_path[model.signals[slot].producer]
                    writer = producer.output_task
                    if producer.output_hit is None or writer == reader:
                        continue
                    if model.task_index(writer) < model.task_index(reader) and \
                            hit_subset(producer.output_hit, reader):
                        continue  # a ZOH written in a faster task at this task's hits
                    raise GraphError(
                        f"multi-tasking: it reads '{model.signals[slot].name}' from another "
                        f"rate group without a deterministic Rate Transition",
                        path=cb.path, hint="put a RateTransition (transfer: deterministic) "
                                           "between the rates, or run with --tasking single")

    def _buffers(self) -> None:
        """Double buffers for the 1/z transitions: write (slow task) and flip (fast)."""
        namespace = self.sim._namespace
        self._index = {id(cb): i for i, cb in enumerate(self.model.blocks)}
        for cb in self.model.blocks:
            if not _split(cb):
                continue
            box = [_NOTHING]
            block = cb.block

            def write(u: Any, box: list = box) -> None:
                box[0] = u

            def flip(block: Any = block, box: list = box) -> None:
                value = box[0]
                if value is not _NOTHING:
                    block.buffer = value

            i = self._index[id(cb)]
            namespace[f"w{i}"] = write
            namespace[f"f{i}"] = flip

    def _task_fn(self, index: int, k: int) -> Callable:
        hits = self.sim._hits(k)
        fn = self._fns.get((index, hits))
        if fn is None:
            with self._build_lock:  # code generation shares the Simulator's namespace
                fn = self._fns.get((index, hits))
                if fn is None:
                    fn = self._build_task(index, hits)
                    self._fns[(index, hits)] = fn
        return fn

    def _build_task(self, index: int, hits: frozenset) -> Callable:
        """Task `index`'s share of the single-tasking pattern for `hits`, with the 1/z
        transitions split into flip (before the outputs) and write (as the update)."""
        sim, model = self.sim, self.model
        task = model.tasks[index]
        members = [cb for cb in model.blocks if cb.output_task == task
                   and cb.output_hit in hits]
        lines = [(f"f{self._index[id(cb)]}()", cb.path) for cb in members if _split(cb)]
        if index == 0:  # parallel layers (threads:) in the driver's task only
            lines += sim._output_phase(members)
        else:
            lines += sim._calls(members, "output")
        logged = [cb for cb in sim._producer_of_log if cb.output_task == task
                  and cb.tick_rate in hits]
        lines += sim._log_calls(logged)
        for cb in model.blocks:
            if cb.update_task != task or cb.update_hit not in hits:
                continue
            if _split(cb):
                args = ", ".join(f"s[{slot}]" for slot in cb.in_slots)
                lines.append((f"w{self._index[id(cb)]}({args})", cb.path))
            else:
                lines += sim._calls([cb], "update")
        return sim._compile(f"task{index} {len(self._fns)}", lines)

    # -- running ----------------------------------------------------------------------
    @property
    def next_tick(self) -> int:
        return self.sim.next_tick

    @property
    def started(self) -> bool:
        return self.sim.started

    @property
    def stopped(self) -> bool:
        return self.sim.stopped

    def steps_for(self, duration: float) -> int:
        return self.sim.steps_for(duration)

    def recorded(self) -> dict[str, Any]:
        return self.sim.recorded()

    def start(self) -> None:
        if self.sim.started:
            return
        self.sim.start()
        for task in self._tasks:
            task.thread.start()

    def stop(self) -> None:
        """Let the running instances finish, end the task threads, stop the blocks."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        for task in self._tasks:
            if task.thread.is_alive():
                task.thread.join()
        self.sim.stop()
        self._raise_failure()  # a slower task that failed after the driver's last tick

    def run(self, steps: int | None = None, duration: float | None = None) -> int:
        if steps is None:
            steps = self.steps_for(duration) if duration is not None else 1
        try:
            self.start()
            return self.advance(steps)
        finally:
            self.stop()

    def advance(self, steps: int) -> int:
        """Run `steps` ticks, then wait until every released instance has finished."""
        done = 0
        try:
            while done < steps and self.tick():
                done += 1
        finally:
            self._drain()
        self._raise_failure()
        return done

    def tick(self) -> int:
        """Run the next base tick (rules 1-3); 0 if the run ended."""
        if self.stopped:
            raise RunError("this simulation has ended (its blocks are stopped); compile the "
                           "graph again for another run")
        self._raise_failure()
        sim, cond = self.sim, self._cond
        if sim.clock.stop_requested:  # Block.request_stop, in this task or a slower one
            return 0
        k = sim.next_tick
        due = [t for t in self._tasks if t.rate.hits(k)]
        release = []
        with cond:
            for task in due:  # rule 1
                if task.busy and self.realtime:
                    self.overruns[task.index] += 1
                    if self.on_overrun is not None:
                        self.on_overrun(task.index)
                    continue
                while task.busy:
                    cond.wait()
                release.append(task)
        self._raise_failure()
        start = time.perf_counter()
        sim.clock.tick = k
        try:
            if self.model.tasks[0].hits(k):
                self._task_fn(0, k)(k)  # rule 2
        except EndOfRun:
            return 0
        except (RunError, GraphError):
            raise
        except Exception as exc:
            raise sim._locate(exc, k) from exc
        if release:
            with cond:  # rule 3: fastest first (each waits for the faster ones of k)
                for task in release:
                    task.released = k
                cond.notify_all()
        sim.next_tick = k + 1
        if self.monitor is not None:
            self.monitor(k, time.perf_counter() - start)
        return 1

    def _drain(self) -> None:
        with self._cond:
            while any(t.busy for t in self._tasks if t.thread.is_alive()):
                self._cond.wait()

    def _raise_failure(self) -> None:
        failure = self._failure
        if failure is None:
            return
        self._failure = None  # reported once
        exc, k = failure
        if isinstance(exc, EndOfRun):
            raise RunError(f"a source of a slower rate group ran out at tick {k}; "
                           "with --tasking multi only the fastest group may end the run")
        if isinstance(exc, RunError):
            raise exc
        if isinstance(exc, GraphError):
            raise RunError(f"{exc} (at tick {k}, t = {self.clock.time_of(k):g} s)") from exc
        raise self.sim._locate(exc, k) from exc

    def stage(self, changes: dict[str, Any]) -> int:
        raise GraphError("live tuning needs single-tasking", hint="run with --tasking single")


def _split(cb: CompiledBlock) -> bool:
    """A 1/z Rate Transition: output in the fast task, update (its buffer) in the slow."""
    return cb.update_task is not None and cb.update_task != cb.output_task
