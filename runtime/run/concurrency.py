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
over its first ticks it runs in turn on the threads, one unit after another on this
thread, and (where blocks say they release the GIL, `Block.releases_gil`) with only each
unit's GIL-releasing part on the threads, and keeps the fastest way (medians of
`Layer.PROBE` ticks each). Every `Layer.EVERY` ticks it compares the kept way's recent
median with its measurement and measures again only when it has slowed by a quarter (the
machine's load changed), so a steady real-time run does not spend ticks in slower ways.
The results do not depend on the choice.
"""
from __future__ import annotations

import statistics
import threading
import time
from collections import deque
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


def split(unit: list[CompiledBlock]) -> tuple[list[CompiledBlock], list[CompiledBlock]]:
    """A unit's blocks up to its last one that releases the GIL, and the rest."""
    n = max((i + 1 for i, cb in enumerate(unit) if type(cb.block).releases_gil), default=0)
    return unit[:n], unit[n:]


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
    """A parallel layer, run each tick in whichever of its ways its last measurement
    found fastest (module doc). The ways, by name:
      "one thread":  the units one after another on this thread;
      "threads":     the units on the runner's threads;
      "split":       (when `split` is given and differs) each unit's part up to its last
                     block that releases the GIL on the threads, then the rest of every
                     unit one after another here: the Python-bound tail of a camera branch
                     (blob statistics) then does not trade the GIL with the other branch
                     call by call.
    """

    PROBE = 8  # ticks each way per measurement
    EVERY = 1000  # ticks between checks of the kept way against its measurement
    DRIFT = 1.25  # a kept way this much slower than measured: measure the ways again
    RECENT = 64  # ticks of the kept way that a check looks at

    def __init__(self, runner: Runner, functions: Sequence[Callable[[int], None]],
                 split: tuple[Sequence[Callable[[int], None]],
                              Sequence[Callable[[int], None]]] | None = None,
                 clock: Callable[[], float] = time.perf_counter):
        units = tuple(functions)

        def one_thread(k: int) -> None:
            for fn in units:
                fn(k)

        self.ways: dict[str, Callable[[int], None]] = {
            "one thread": one_thread, "threads": lambda k: runner.run(units, k)}
        if split is not None:
            heads, tails = tuple(split[0]), tuple(split[1])

            def heads_then_tails(k: int) -> None:
                runner.run(heads, k)
                for fn in tails:
                    fn(k)

            self.ways["split"] = heads_then_tails
        self.clock = clock
        self.way = "threads"
        self.measured: list[dict[str, float]] = []  # per measurement: way -> median, s
        self._order = tuple(self.ways.values())
        self._names = tuple(self.ways)
        self._run = self.ways[self.way]
        self._probe = 0  # ticks of the measurement under way; None: keeping self.way
        self._times: list[list[float]] = [[] for _ in self._order]
        self._recent: deque[float] = deque(maxlen=self.RECENT)
        self._kept = 0

    def __call__(self, k: int) -> None:
        clock = self.clock
        if self._probe is None:
            t0 = clock()
            self._run(k)
            self._recent.append(clock() - t0)
            self._kept += 1
            if self._kept >= self.EVERY:
                # measuring costs ticks in the slower ways: only when the load has changed
                self._kept = 0
                if statistics.median(self._recent) > \
                        self.DRIFT * self.measured[-1][self.way]:
                    self._probe = 0
            return
        n = len(self._order)
        i = self._probe % n
        t0 = clock()
        self._order[i](k)
        self._times[i].append(clock() - t0)
        self._probe += 1
        if self._probe == n * self.PROBE:
            medians = {name: statistics.median(t) for name, t in zip(self._names, self._times)}
            self.measured.append(medians)
            self.way = min(medians, key=medians.__getitem__)
            self._run = self.ways[self.way]
            self._times = [[] for _ in self._order]
            self._recent.clear()
            self._probe = None
