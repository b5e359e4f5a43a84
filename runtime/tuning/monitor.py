"""The scheduler-side half of live tuning: the Simulator.monitor hook.

Called in the scheduler's thread after every tick. It records the tick time, copies the
watched signals at their decimation into bounded drop-oldest queues, and copies preview
images at most at the preview rate (wall clock). Everything else (JSON, JPEG, sockets)
happens on the server's thread; the hook only copies and wakes it.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from ..run.pacing import TickStats
from ..run.scheduler import Simulator, _keep

QUEUE_LENGTH = 64  # messages held per watch client before the oldest is dropped


class Watch:
    """One watch subscription: signals, decimation (every `every` ticks), a queue."""

    def __init__(self, names: list[str], slots: list[int], every: int, wake: Callable[[], None],
                 interval: float = 0.0):
        self.names = names
        self.slots = slots
        self.every = every
        # The rate a client asks for is also a cap in wall-clock time: a run faster than
        # real time (a simulation) must not flood a scope with hundreds of messages.
        self.interval = interval
        self.due = 0.0
        self.queue: deque = deque(maxlen=QUEUE_LENGTH)
        self.dropped = 0
        self.wake = wake
        self.pending = False  # a wake-up is on its way to the server; no need for another


class PreviewSource:
    """The latest copy of one image signal, shared by every preview client of it."""

    def __init__(self, name: str, slot: int):
        self.name = name
        self.slot = slot
        self.fps: list[float] = []  # one per client; the source copies at the highest
        self.interval = 0.1
        self.due = 0.0
        self.seq = 0
        self.frame: tuple[int, int, np.ndarray] | None = None  # (seq, tick, image)
        self.wakes: list[Callable[[], None]] = []
        self.encoded: tuple[int, Any] | None = None  # (seq, future of JPEG bytes)


class Monitor:
    def __init__(self, sim: Simulator, stats: TickStats):
        self.sim = sim
        self.slots = sim.slots
        self.stats = stats
        self.errors = 0
        self._lock = threading.Lock()
        self._watches: tuple[Watch, ...] = ()  # replaced whole: the tick reads it unlocked
        self._previews: tuple[PreviewSource, ...] = ()
        self._sources: dict[int, PreviewSource] = {}
        self.recorder: Any = None  # app/span_record.SpanRecorder: the record button

    # -- the hook (scheduler thread) --------------------------------------------------
    def __call__(self, k: int, elapsed: float) -> None:
        try:
            self.stats.record(k, elapsed)
            slots = self.slots
            now = time.monotonic()
            for watch in self._watches:
                if k % watch.every == 0 and now >= watch.due:
                    watch.due = now + 0.75 * watch.interval  # jitter-tolerant wall-clock cap
                    values = [_keep(slots[i]) for i in watch.slots]
                    queue = watch.queue
                    if len(queue) == queue.maxlen:
                        watch.dropped += 1
                    queue.append((k, values))
                    if not watch.pending:
                        watch.pending = True
                        watch.wake()
            if self._previews:
                for source in self._previews:
                    if now < source.due - 0.25 * source.interval:
                        continue  # a quarter-interval tolerance for tick jitter
                    image = slots[source.slot]
                    if not isinstance(image, np.ndarray):
                        continue
                    # on average at most 1/interval copies a second, never two closer
                    # than half an interval
                    source.due = max(source.due + source.interval,
                                     now + 0.75 * source.interval)
                    source.seq += 1
                    source.frame = (source.seq, k, image.copy())
                    for wake in source.wakes:
                        wake()
            if self.recorder is not None:
                self.recorder.tick(k)
        except Exception:  # the monitor must never stop the run
            self.errors += 1

    # -- registration (server thread) -------------------------------------------------
    def add_watch(self, watch: Watch) -> None:
        with self._lock:
            self._watches = self._watches + (watch,)

    def remove_watch(self, watch: Watch) -> None:
        with self._lock:
            self._watches = tuple(w for w in self._watches if w is not watch)

    def add_preview(self, name: str, slot: int, fps: float,
                    wake: Callable[[], None]) -> PreviewSource:
        with self._lock:
            source = self._sources.get(slot)
            if source is None:
                source = self._sources[slot] = PreviewSource(name, slot)
            source.fps.append(fps)
            source.wakes.append(wake)
            source.interval = 1.0 / max(source.fps)
            self._previews = tuple(self._sources.values())
            return source

    def remove_preview(self, source: PreviewSource, fps: float,
                       wake: Callable[[], None]) -> None:
        with self._lock:
            if fps in source.fps:
                source.fps.remove(fps)
            if wake in source.wakes:
                source.wakes.remove(wake)
            if not source.fps:
                self._sources.pop(source.slot, None)
            else:
                source.interval = 1.0 / max(source.fps)
            self._previews = tuple(self._sources.values())

    def watch_count(self) -> int:
        return len(self._watches)
