"""Real-time pacing of a Simulator: tick k is released at start + k * base period.

`Runner(sim).run()` drives the simulator from the calling thread until it is stopped,
the run ends, or a tick limit is reached. Model time stays the scheduled tick time
(tick * base period, exact); the pacer only decides *when* each tick runs, on
time.monotonic. A tick that finishes after the next release is an overrun, counted for
every rate that hit in it; the releases it missed are skipped, never queued (the next
tick waits for the next release on the original grid, so the run does not burst to
catch up). pause(), resume(), step() and stop() may be called from any thread; SIGINT
and SIGTERM stop the run cleanly when run() is called from the main thread. The
simulator is stopped (sinks flushed) when run() returns.

`paced=False` runs the ticks back to back (as fast as possible) with the same control,
for benchmarks and tests. `TickStats` keeps the per-rate tick times, overruns, lateness
(how long after its release a tick started) and frame rate that the tuning server
reports and `servolink run --mode realtime` prints at the end; with keep_series() it
also records them per tick as the log's pseudo-signals @run.tick_time, @run.lateness and
@run.overruns (docs/realtime.md).
"""
from __future__ import annotations

import math
import signal
import threading
import time
from collections import deque
from typing import Any

import numpy as np

from ..api.block import Block
from ..api.text import counted
from .scheduler import Simulator

IDLE, RUNNING, PAUSED, STOPPED = "idle", "running", "paused", "stopped"
SERIES = ("@run.tick_time", "@run.lateness", "@run.overruns")


class Window:
    """The last `size` values of a series, in a float64 ring: 8 bytes a value where a
    deque of Python floats takes about 32, so a long real-time run's statistics stay
    small. Order is not kept once it wraps (medians and percentiles do not need it)."""

    def __init__(self, size: int):
        self._data = np.zeros(size)  # calloc: pages become resident only as they fill
        self._count = 0

    def append(self, value: float) -> None:
        self._data[self._count % self._data.size] = value
        self._count += 1

    def __len__(self) -> int:
        return min(self._count, self._data.size)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        values = self._data[:len(self)].copy()
        return values if dtype is None else values.astype(dtype)


class TickStats:
    """Tick times per rate (median, 99th percentile over a window), overruns, ticks/s.

    record() is called from the scheduler's thread after each tick; snapshot() from any
    thread."""

    def __init__(self, sim: Simulator, window: int = 1000):
        model = sim.model
        self.tasks = list(model.tasks)
        self.periods = [float(t.period * model.base_period) for t in self.tasks]
        self.offsets = [float(t.offset * model.base_period) for t in self.tasks]
        self.times = [Window(window) for _ in self.tasks]
        self.overruns = [0] * len(self.tasks)
        self.skipped = 0  # releases skipped after overruns
        self.ticks = 0
        self.lateness = Window(window)  # release -> tick start, s
        self.max_lateness = 0.0
        self._late = 0.0
        # keep_series(): per-tick values for the log's @run.* pseudo-signals
        self.series: dict[str, tuple[list[int], list[Any]]] | None = None
        self._stamps: deque[float] = deque(maxlen=50)
        self._lock = threading.Lock()
        # the blocks that report device counters (cameras, serial links), by path
        self.devices = {cb.path: cb.block for cb in model.blocks
                        if type(cb.block).stats is not Block.stats}

    def keep_series(self) -> None:
        """Record @run.tick_time, @run.lateness (s) and @run.overruns (per rate, fastest
        first, counted so far) at every tick, for the signal log."""
        self.series = {name: ([], []) for name in SERIES}

    def late(self, lateness: float) -> None:
        """How long after its release the next tick starts (the pacer calls this)."""
        with self._lock:
            self._late = lateness
            self.lateness.append(lateness)
            self.max_lateness = max(self.max_lateness, lateness)

    def record(self, k: int, elapsed: float) -> None:
        with self._lock:
            self.ticks += 1
            self._stamps.append(time.monotonic())
            for i, task in enumerate(self.tasks):
                if task.hits(k):
                    self.times[i].append(elapsed)
            if self.series is not None:
                values = (elapsed, self._late, np.array(self.overruns, dtype=float))
                for name, value in zip(SERIES, values):
                    ticks, kept = self.series[name]
                    ticks.append(k)
                    kept.append(value)

    def subrate_overrun(self, index: int) -> None:
        """Task `index` was still running at its next release, which was skipped."""
        with self._lock:
            self.overruns[index] += 1
            self.skipped += 1

    def recorded(self, time_of: Any) -> dict[str, tuple[np.ndarray, list[Any]]]:
        """The @run.* series in Simulator.recorded() form (empty without keep_series)."""
        with self._lock:
            series = dict(self.series or {})
        return {name: (np.array([time_of(k) for k in ticks], dtype=float), list(values))
                for name, (ticks, values) in series.items()}

    def summary(self) -> str:
        """Tick time median / p99 and overruns per rate, lateness: the end-of-run report."""
        lines = [f"real time: {counted(self.ticks, 'tick')}, "
                 f"{counted(self.skipped, 'release')} skipped"]
        for rate in self.snapshot():
            timing = ("no ticks" if rate["median_ms"] is None else
                      f"tick median {rate['median_ms']:.3f} ms, p99 {rate['p99_ms']:.3f} ms")
            lines.append(f"  rate {rate['period']:g} s: {timing}, "
                         f"{counted(rate['overruns'], 'overrun')}")
        with self._lock:
            late = np.array(self.lateness, dtype=float)
        if late.size:
            lines.append(f"  lateness median {np.median(late) * 1e3:.3f} ms, p99 "
                         f"{np.percentile(late, 99) * 1e3:.3f} ms, max "
                         f"{self.max_lateness * 1e3:.3f} ms")
        for path, counters in self.device_stats().items():
            text = ", ".join(f"{name} {value}" for name, value in counters.items()
                             if value is not None and value != "")
            lines.append(f"  {path}: {text}")
        return "\n".join(lines)

    def device_stats(self) -> dict[str, dict[str, Any]]:
        """Each device block's counters (Block.stats()), by path, as the blocks give them;
        a block whose stats() fails is listed with the failure instead of hiding the
        others."""
        report = {}
        for path, block in self.devices.items():
            try:
                counters = block.stats() or {}
            except Exception as exc:  # noqa: BLE001 -- a report must not end the run
                counters = {"stats_error": f"{type(exc).__name__}: {exc}"}
            report[path] = dict(counters)
        return report

    def overrun(self, k: int, skipped: int = 0) -> None:
        with self._lock:
            self.skipped += skipped
            for i, task in enumerate(self.tasks):
                if task.hits(k):
                    self.overruns[i] += 1

    def fps(self) -> float:
        """Ticks per second over the last ticks (0 when none ran in the last 2 s), counted
        from the last pause: a gap of more than four typical intervals (a pause, a step)
        ends the window, so the rate right after a resume is the run's, not an average
        that still spans the pause."""
        with self._lock:
            stamps = list(self._stamps)
        if len(stamps) < 2 or time.monotonic() - stamps[-1] > 2.0:
            return 0.0
        gaps = np.diff(stamps)
        breaks = np.nonzero(gaps > 4.0 * float(np.median(gaps)) + 0.05)[0]
        if breaks.size:
            stamps = stamps[breaks[-1] + 1:]
        if len(stamps) < 2:
            return 0.0
        return (len(stamps) - 1) / max(stamps[-1] - stamps[0], 1e-9)

    def snapshot(self) -> list[dict[str, Any]]:
        with self._lock:
            times = [np.array(t, dtype=float) for t in self.times]
            overruns = list(self.overruns)
        rates = []
        for i, values in enumerate(times):
            has = values.size > 0
            rates.append({
                "period": self.periods[i], "offset": self.offsets[i],
                "median_ms": float(np.median(values)) * 1e3 if has else None,
                "p99_ms": float(np.percentile(values, 99)) * 1e3 if has else None,
                "overruns": overruns[i], "samples": int(values.size)})
        return rates


class Runner:
    """Run a Simulator in real time (or back to back with paced=False), controllable
    from other threads. `steps`: stop after this many ticks (None: until stopped)."""

    def __init__(self, sim: Simulator, stats: TickStats | None = None, *,
                 paced: bool = True, steps: int | None = None, start_paused: bool = False,
                 follow: Any = None):
        self.sim = sim
        # An externally paced rate: `follow(timeout) -> bool` blocks until the source has a
        # new frame (a camera's wait_frame). A frame releases the tick; without one within
        # half a second (or two periods, if longer) the tick runs anyway on the last frame
        # (stale), so the graph keeps ticking when a camera drops out.
        self.follow = follow
        self.stats = stats
        self.paced = paced
        self.steps = steps
        self.period = float(sim.model.base_period)
        self.state = IDLE
        self._start_paused = start_paused
        self._cond = threading.Condition(threading.RLock())  # RLock: signal handlers
        self._stop = False
        self._pending_steps = 0
        self._stepped = 0  # single steps completed (for step() waiters)
        self._anchor = True  # re-anchor the release grid before the next tick
        self._ticking = False  # a tick is running (pause() waits for its end)
        self._thread: threading.Thread | None = None  # the thread in run()
        self.error: BaseException | None = None
        self.finished = threading.Event()

    # -- control (any thread) -----------------------------------------------------------
    def pause(self, timeout: float | None = 5.0) -> bool:
        """Pause at the next tick boundary: no tick starts after this returns, and a
        running tick has finished (waited for up to `timeout`; False if it had not)."""
        with self._cond:
            if self.state in (RUNNING, IDLE) and not self._stop:
                self._start_paused = self.state == IDLE
                if self.state == RUNNING:
                    self.state = PAUSED
            self._cond.notify_all()
            if threading.current_thread() is self._thread:  # from inside a tick
                return not self._ticking
            return self._cond.wait_for(lambda: not self._ticking or self.state == STOPPED,
                                       timeout)

    def resume(self) -> None:
        with self._cond:
            self._start_paused = False
            if self.state == PAUSED:
                self.state = RUNNING
                self._anchor = True
            self._cond.notify_all()

    def step(self, timeout: float | None = 5.0) -> bool:
        """Run one tick while paused; wait (up to timeout) until it has run."""
        with self._cond:
            if self.state != PAUSED:
                return False
            self._pending_steps += 1
            target = self._stepped + self._pending_steps
            self._cond.notify_all()
            self._cond.wait_for(lambda: self._stepped >= target or self.state == STOPPED,
                                timeout)
            return self._stepped >= target

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()

    @property
    def tick(self) -> int:
        """The last tick that ran (-1 before the first)."""
        return self.sim.next_tick - 1

    # -- the loop -------------------------------------------------------------------
    def run(self) -> int:
        """Run until stopped; return the number of ticks run. Stops the simulator."""
        handlers = self._install_signal_handlers()
        self._thread = threading.current_thread()
        ran = 0
        try:
            self.sim.start()
            with self._cond:
                self.state = PAUSED if self._start_paused else RUNNING
                self._cond.notify_all()
            ran = self._loop()
        except BaseException as exc:
            self.error = exc
            raise
        finally:
            with self._cond:
                self.state = STOPPED
                self._cond.notify_all()
            try:
                self.sim.stop()
            finally:
                self._restore_signal_handlers(handlers)
                self.finished.set()
        return ran

    def _loop(self) -> int:
        sim, period, cond = self.sim, self.period, self._cond
        ran = 0
        origin = 0.0  # monotonic time of the release of tick `first`
        first = sim.next_tick
        while self.steps is None or ran < self.steps:
            single = False
            with cond:
                while self.state == PAUSED and not self._pending_steps and not self._stop:
                    cond.wait()
                if self._stop:
                    break
                if self.state == PAUSED:
                    single = True
                    self._pending_steps -= 1
                elif self._anchor or not self.paced or self.follow is not None:
                    origin, first = time.monotonic(), sim.next_tick
                    self._anchor = False
                    if self.stats is not None:
                        self.stats.late(0.0)
                else:
                    release = origin + (sim.next_tick - first) * period
                    delay = release - time.monotonic()
                    if delay > 0:
                        cond.wait(delay)  # woken early by pause/stop: decide again
                        if time.monotonic() < release:
                            continue
                    if self.stats is not None:
                        self.stats.late(time.monotonic() - release)
            if self.follow is not None and not single:
                self.follow(max(2 * period, 0.5))
            with cond:
                if not single and (self.state == PAUSED or self._stop):
                    continue  # paused or stopped while waiting for the release or a frame
                self._ticking = True
            k = sim.next_tick
            try:
                more = sim.tick()
            finally:
                with cond:
                    self._ticking = False
                    cond.notify_all()
            if not more:
                break  # a source ran out (EndOfRun)
            ran += 1
            if single:
                with cond:
                    self._stepped += 1
                    self._anchor = True
                    cond.notify_all()
                continue
            if self.paced and self.follow is None:
                now = time.monotonic()
                late = now - (origin + (k + 1 - first) * period)
                if late > 0:  # finished after the next release: skip the missed ones
                    missed = math.floor(late / period) + 1
                    if self.stats is not None:
                        self.stats.overrun(k, missed)
                    first -= missed  # the next tick waits for the next release on the grid
        return ran

    # -- signals --------------------------------------------------------------------
    def _install_signal_handlers(self) -> list:
        if threading.current_thread() is not threading.main_thread():
            return []
        saved = []
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                saved.append((sig, signal.signal(sig, self._on_signal)))
            except (ValueError, OSError):
                pass
        return saved

    def _restore_signal_handlers(self, saved: list) -> None:
        for sig, handler in saved:
            try:
                signal.signal(sig, handler)
            except (ValueError, OSError):
                pass

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.interrupted = signum
        self.stop()
