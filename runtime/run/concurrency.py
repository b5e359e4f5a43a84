"""Running independent parts of one rate group at the same time, on a thread pool.

The unit of concurrent work is a top-level block or a top-level subsystem instance (the
two cameras' `detect_left` and `detect_right`). Within one task's output phase, units
are layered by their data dependencies; the units of one layer run concurrently, each
calling its blocks in execution order, and the next layer starts when all of them are
done. Every block still sees exactly the inputs it would see sequentially, so results
are identical to single-threaded order; only the wall-clock time changes. OpenCV and
large numpy operations release the GIL, which is where the gain comes from.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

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


class Runner:
    """Runs a layer's unit functions: all but the first on the pool, the first here."""

    def __init__(self, threads: int):
        self.pool = ThreadPoolExecutor(max_workers=threads - 1, thread_name_prefix="servolink")

    def run(self, functions: Sequence[Callable[[int], None]], k: int) -> None:
        futures = [self.pool.submit(fn, k) for fn in functions[1:]]
        error: BaseException | None = None
        try:
            functions[0](k)
        except BaseException as exc:  # wait for the others before reporting
            error = exc
        for future in futures:
            try:
                future.result()
            except BaseException as exc:
                error = error or exc
        if error is not None:
            raise error

    def close(self) -> None:
        self.pool.shutdown(wait=True)
