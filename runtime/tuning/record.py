"""The console's record button: the signals of a chosen span of the run, written as
`--log` writes them (.npz, .csv or .mcap: runtime/run/signal_log.py).

POST /api/record {"action": "start", "format": "npz", "images": [...]} starts keeping,
from the next tick, every non-image signal at each hit of its producer (as --log keeps
them) and, for .mcap only, the image signals named in "images" (JPEG in the file);
{"action": "stop"} writes the file into the server's record folder and replies with its
name and the span's ticks. The scheduler's Monitor calls `tick(k)` after each tick; it
only copies values, the file is written on the server's pool.
"""
from __future__ import annotations

import os
import threading
from typing import Any

import numpy as np

from ..run.mcap_log import signal_descriptions
from ..run.scheduler import Simulator, _keep
from ..run.signal_log import default_signals, write_log
from .replies import ApiError

FORMATS = ("npz", "csv", "mcap")
MAX_IMAGE_FRAMES = 600  # per image signal (a minute at 10 Hz): the frames stay in memory


class Span:
    """What one recording keeps: per signal its ticks and values."""

    def __init__(self, fmt: str, entries: list[tuple[str, int, Any]], first_tick: int):
        self.format = fmt
        self.entries = entries  # (name, slot, output rate or None for a constant)
        self.first_tick = first_tick
        self.last_tick = first_tick - 1
        self.kept: dict[str, tuple[list[int], list[Any]]] = {n: ([], []) for n, _, _ in entries}
        self.images: set[str] = set()
        self.images_cut = False


class SpanRecorder:
    def __init__(self, sim: Simulator, folder: str):
        self.sim = sim
        self.model = sim.model
        self.folder = folder
        self.described = signal_descriptions(self.model)
        self._lock = threading.Lock()
        self.span: Span | None = None

    def _entries(self, names: list[str]) -> list[tuple[str, int, Any]]:
        model = self.model
        entries = []
        for name in names:
            producer = model.by_path[model.signals[model.slot_of[name]].producer]
            entries.append((name, model.slot_of[name], producer.output_hit))
        return entries

    def start(self, fmt: Any, images: Any) -> dict[str, Any]:
        if fmt not in FORMATS:
            raise ApiError(422, f"unknown format {str(fmt)[:20]!r}", name="format",
                           hint="one of " + ", ".join(FORMATS))
        if not isinstance(images, list) or not all(isinstance(n, str) for n in images):
            raise ApiError(400, "'images' must be a list of image signal names",
                           name="images")
        for name in images:
            if self.described.get(name, {}).get("kind") != "image":
                raise ApiError(422, f"'{name}' is not an image signal", name=name,
                               hint="images: " + ", ".join(
                                   n for n, d in self.described.items()
                                   if d["kind"] == "image"))
        if images and fmt != "mcap":
            raise ApiError(422, f"images go into .mcap only, not .{fmt}", name="images",
                           hint='{"format": "mcap"} (or no images)')
        with self._lock:
            if self.span is not None:
                raise ApiError(409, "a recording is running already", name="action",
                               hint='stop it first: {"action": "stop"}')
            first = self.sim.next_tick
            span = Span(fmt, self._entries(default_signals(self.model) + images), first)
            span.images = set(images)
            self.span = span
        return {"recording": True, "format": fmt, "from_tick": first}

    def tick(self, k: int) -> None:
        """After tick k (scheduler thread): keep the values its hits produced."""
        span = self.span
        if span is None or k < span.first_tick:
            return
        slots = self.sim.slots
        for name, slot, hit in span.entries:
            if hit is None and k != span.first_tick:
                continue  # a constant: once
            if hit is not None and not hit.hits(k):
                continue
            ticks, values = span.kept[name]
            if name in span.images:
                if len(ticks) >= MAX_IMAGE_FRAMES:
                    span.images_cut = True
                    continue
            ticks.append(k)
            values.append(_keep(slots[slot]))
        span.last_tick = k

    def stop(self) -> dict[str, Any]:
        with self._lock:
            span, self.span = self.span, None
        if span is None:
            raise ApiError(409, "no recording is running", name="action",
                           hint='start one: {"action": "start", "format": "npz"}')
        clock = self.sim.clock
        recorded = {name: (np.array([clock.time_of(k) for k in ticks], dtype=float), values)
                    for name, (ticks, values) in span.kept.items()}
        name = f"{self.model.name}-ticks{span.first_tick}-{span.last_tick}.{span.format}"
        path = os.path.abspath(os.path.join(self.folder, name))
        write_log(path, recorded, self.described)
        return {"recording": False, "file": path, "format": span.format,
                "from_tick": span.first_tick, "to_tick": span.last_tick,
                "signals": len(recorded), "images_cut": span.images_cut}

    def state(self) -> dict[str, Any] | None:
        span = self.span
        return None if span is None else {"format": span.format, "from_tick": span.first_tick,
                                          "to_tick": span.last_tick}
