"""A sink's own writer thread: encoding and disk writes off the tick thread.

A PNG of a noisy 640x480 frame takes 8-27 ms to encode, most of a 33 ms tick at 30 Hz,
and a write can stall for as long as the kernel flushes dirty pages. OpenCV releases the
GIL while it encodes, so a thread beside the scheduler takes that time out of the tick.

Nothing is dropped to keep up: when `depth` jobs wait, `submit` blocks until one is done,
so a disk slower than the graph slows the graph instead of losing frames. The one
exception is a job submitted with `replace=True` (a file that every job overwrites, such
as a live snapshot): it takes the place of a waiting job of the same kind, whose file the
newer one would have overwritten anyway. A failed job's exception is raised on the tick
thread by the next `submit`, `flush` or `close`, so the block reports it as its own
error (and the run ends there); the jobs queued behind the failed one are discarded.
The thread runs at a lower priority (nice +5) where the system allows, so it takes the
cores when the ticks leave them idle.
"""
from __future__ import annotations

import os
import threading
from collections import deque
from typing import Any, Callable

NICE_INCREMENT = 5


class BackgroundWriter:
    """One worker thread running submitted jobs in order."""

    def __init__(self, name: str, depth: int = 8):
        self.depth = depth
        self._jobs: deque[tuple[Callable[[], Any], bool]] = deque()
        self._cond = threading.Condition()
        self._busy = False
        self._closing = False
        self._failure: BaseException | None = None
        self.done = 0  # jobs finished
        self._thread = threading.Thread(target=self._work, name=f"writer:{name}",
                                        daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], Any], replace: bool = False) -> None:
        """Queue `job`; blocks while `depth` jobs wait. Raises a failed job's exception."""
        with self._cond:
            self._raise_failure()
            if replace and self._jobs and self._jobs[-1][1]:
                self._jobs[-1] = (job, True)
                return
            while len(self._jobs) >= self.depth and self._failure is None:
                self._cond.wait()
            self._raise_failure()
            self._jobs.append((job, replace))
            self._cond.notify_all()

    def flush(self) -> None:
        """Wait until every submitted job has run; raises a failed job's exception."""
        with self._cond:
            while (self._jobs or self._busy) and self._failure is None:
                self._cond.wait()
            self._raise_failure()

    def close(self) -> None:
        """Run what is queued, end the thread; raises a failed job's exception (once)."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join()
        with self._cond:
            self._raise_failure()

    def _raise_failure(self) -> None:
        failure, self._failure = self._failure, None
        if failure is not None:
            self._jobs.clear()
            raise failure

    def _work(self) -> None:
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(),
                           os.getpriority(os.PRIO_PROCESS, 0) + NICE_INCREMENT)
        except (AttributeError, OSError):  # not Linux, or not allowed: same priority
            pass
        while True:
            with self._cond:
                while not self._jobs and not self._closing:
                    self._cond.wait()
                if not self._jobs:
                    return
                job, _ = self._jobs.popleft()
                self._busy = True
                self._cond.notify_all()
            try:
                job()
            except BaseException as exc:  # noqa: BLE001 -- handed to the tick thread
                with self._cond:
                    self._failure = exc
                    self._busy = False
                    self._jobs.clear()
                    self._cond.notify_all()
                    continue
            with self._cond:
                self._busy = False
                self.done += 1
                self._cond.notify_all()
