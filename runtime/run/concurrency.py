"""Running independent parts of one rate group at the same time, on a thread pool.

The unit of concurrent work is a top-level block or a top-level subsystem instance (the
two cameras' `detect_left` and `detect_right`). Within one task's output phase, units
are layered by their data dependencies; the units of one layer run concurrently, each
calling its blocks in execution order, and the next layer starts when all of them are
done. Every block still sees exactly the inputs it would see sequentially, so results
are identical to single-threaded order; only the wall-clock time changes. OpenCV and
large numpy operations release the GIL, which is where the gain comes from.

Whether a layer gains depends on the frame size, the machine and its load: small frames
mean many short OpenCV calls, and each one hands the GIL between the threads (a few
microseconds each), which can cost more than the overlap saves. So each layer measures:
for its first ticks, and again every `Layer.EVERY` ticks, it runs alternately on the
threads and one unit after another on this thread, and keeps the faster way (medians of
`Layer.PROBE` ticks each). The results do not depend on the choice.
"""
from __future__ import annotations

import statistics
import threading
import time
from collections.abc import Callable, Sequence

from ..build.model import CompiledBlock, Model


def unit_of(path: str) -> str:
    return path.split("/", 1)[0]


def layers(members: list[CompiledBlock], model: Model) -> list[list[list[CompiledBlock]]]:
    """Layers of units (each a list of blocks in execution order) for one output phase.

    Falls back to one sequential unit when contracting blocks into units makes a cycle.
    """
    units: dict[str, list[CompiledBlock]] = {}
    for cb in members:
        units.setdefault(unit_of(cb.path), []).append(cb)
    if len(units) < 2:
        return [[members]] if members else []
    present = {cb.path for cb in members}
    preds: dict[str, set[str]] = {name: set() for name in units}
    for cb in members:
        for slot in cb.in_slots:
            producer = model.signals[slot].producer
            if producer in present and unit_of(producer) != unit_of(cb.path):
                preds[unit_of(cb.path)].add(unit_of(producer))
    level: dict[str, int] = {}
    visiting: set[str] = set()

    def depth(name: str) -> int | None:
        if name in level:
            return level[name]
        if name in visiting:
            return None  # a cycle between units: run this phase sequentially
        visiting.add(name)
        deps = [depth(p) for p in preds[name]]
        visiting.discard(name)
        if any(d is None for d in deps):
            return None
        level[name] = 1 + max(deps, default=-1)
        return level[name]

    for name in units:
        if depth(name) is None:
            return [[members]]
    result: list[list[list[CompiledBlock]]] = [[] for _ in range(max(level.values()) + 1)]
    for name, blocks in units.items():  # units appear in execution order of their first block
        result[level[name]].append(blocks)
    return result


class _Worker:
    """One persistent thread; a job is handed over and waited for by two locks (the
    cheapest handoff CPython has: no Future, no queue, no condition variable)."""

    def __init__(self, name: str):
        self._go = threading.Lock()
        self._go.acquire()
        self._done = threading.Lock()
        self._done.acquire()
        self._jobs: Sequence[Callable[[int], None]] | None = None
        self._k = 0
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while True:
            self._go.acquire()
            jobs = self._jobs
            if jobs is None:
                return
            try:
                for fn in jobs:
                    fn(self._k)
            except BaseException as exc:  # noqa: BLE001 - reported by the caller
                self.error = exc
            self._done.release()

    def start(self, jobs: Sequence[Callable[[int], None]], k: int) -> None:
        self._jobs, self._k, self.error = jobs, k, None
        self._go.release()

    def wait(self) -> BaseException | None:
        self._done.acquire()
        return self.error

    def close(self) -> None:
        self._jobs = None
        self._go.release()
        self.thread.join()


class Runner:
    """Runs a layer's unit functions on `threads` threads: this one and threads - 1
    persistent workers, unit i on thread i mod threads."""

    def __init__(self, threads: int):
        self.threads = threads
        self.workers: list[_Worker] = []  # started at the first parallel layer

    def run(self, functions: Sequence[Callable[[int], None]], k: int) -> None:
        t = self.threads
        if not self.workers:
            self.workers = [_Worker(f"servolink_{i}") for i in range(1, t)]
        busy = []
        for i, worker in enumerate(self.workers, start=1):
            if i >= len(functions):
                break
            worker.start(functions[i::t], k)
            busy.append(worker)
        error: BaseException | None = None
        try:
            for fn in functions[::t]:
                fn(k)
        except BaseException as exc:  # wait for the others before reporting
            error = exc
        for worker in busy:
            failed = worker.wait()
            error = error or failed
        if error is not None:
            raise error

    def close(self) -> None:
        workers, self.workers = self.workers, []
        for worker in workers:
            worker.close()


class Layer:
    """A parallel layer's unit functions, run on the runner's threads or one after the
    other on this thread, whichever its last measurement found faster (module doc)."""

    PROBE = 8  # ticks each way per measurement
    EVERY = 1000  # ticks from one measurement to the next

    def __init__(self, runner: Runner, functions: Sequence[Callable[[int], None]],
                 clock: Callable[[], float] = time.perf_counter):
        self.runner = runner
        self.functions = tuple(functions)
        self.clock = clock
        self.parallel = True
        self.measured: list[tuple[float, float]] = []  # (one thread, threads) medians, s
        self._calls = 0
        self._times: tuple[list[float], list[float]] = ([], [])

    def _one_thread(self, k: int) -> None:
        for fn in self.functions:
            fn(k)

    def __call__(self, k: int) -> None:
        phase = self._calls % self.EVERY
        self._calls += 1
        if phase >= 2 * self.PROBE:
            if self.parallel:
                self.runner.run(self.functions, k)
            else:
                self._one_thread(k)
            return
        on_threads = phase % 2 == 1
        t0 = self.clock()
        if on_threads:
            self.runner.run(self.functions, k)
        else:
            self._one_thread(k)
        self._times[on_threads].append(self.clock() - t0)
        if phase == 2 * self.PROBE - 1:
            one, many = (statistics.median(t) for t in self._times)
            self.measured.append((one, many))
            self.parallel = many < one
            self._times = ([], [])
