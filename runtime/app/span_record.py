"""The console's record button: the signals of a chosen span of the run, written as
`--log` writes them (.npz, .csv or .mcap: runtime/run/signal_log.py).

POST /api/record {"action": "start", "format": "npz", "images": [...]} starts keeping,
from the next tick, every non-image signal at each hit of its producer (as --log keeps
them) and, for .mcap only, the image signals named in "images" (JPEG in the file);
{"action": "stop"} writes the file into the server's record folder and replies with its
name and the span's ticks. Format "recording" writes what `--record DIR` writes instead
(a folder: each image source's outputs at its hits, lossless PNG frames, signals.npz,
recording.yaml), which `servolink run GRAPH --replay DIR` plays back from its first tick.
The scheduler's Monitor calls `tick(k)` after each tick; it only copies values, the file
is written on the server's pool.
"""
from __future__ import annotations

import csv
import os
import threading
import time
from typing import Any

import cv2
import numpy as np
from servolink.blocks.io.replay import (FRAME_PATTERN, TIMESTAMPS_HEADER, save_values,
                                        source_folder)

from ..run.mcap_log import signal_descriptions
from ..run.scheduler import Simulator, _keep
from .recording import SIGNALS, write_manifest
from ..run.signal_log import default_signals, write_log
from ..tuning.replies import ApiError

FORMATS = ("npz", "csv", "mcap", "recording")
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
        # "recording": per image source (cb), its hits as (tick, wall time, outputs)
        self.sources: dict[Any, list[tuple[int, float, list[Any]]]] = {}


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
        sources = self._image_sources() if fmt == "recording" else []
        if fmt == "recording" and not sources:
            raise ApiError(422, "the graph has no image source to record", name="format",
                           hint="a source is a block with an image output and no connected "
                                "input; record the signals as npz, csv or mcap")
        with self._lock:
            if self.span is not None:
                raise ApiError(409, "a recording is running already", name="action",
                               hint='stop it first: {"action": "stop"}')
            first = self.sim.next_tick
            span = Span(fmt, self._entries(default_signals(self.model) + images), first)
            span.images = set(images)
            span.sources = {cb: [] for cb in sources}
            self.span = span
        return {"recording": True, "format": fmt, "from_tick": first}

    def tick(self, k: int) -> None:
        """After tick k (scheduler thread): keep the values its hits produced."""
        if self.span is None:
            return
        with self._lock:  # stop() takes the span whole, never while a tick adds to it
            span = self.span
            if span is not None and k >= span.first_tick:
                self._keep(span, k)

    def _keep(self, span: Span, k: int) -> None:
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
        for cb, hits in span.sources.items():
            if cb.output_hit is not None and cb.output_hit.hits(k):
                if len(hits) >= MAX_IMAGE_FRAMES:
                    span.images_cut = True
                    continue
                hits.append((k, time.time(), [_keep(slots[s]) for s in cb.out_slots]))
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
        name = f"{self.model.name}-ticks{span.first_tick}-{span.last_tick}"
        if span.format != "recording":
            name += "." + span.format
        path = os.path.abspath(os.path.join(self.folder, name))
        if span.format == "recording":
            self._write_recording(path, span, recorded)
        else:
            write_log(path, recorded, self.described)
        return {"recording": False, "file": path, "format": span.format,
                "from_tick": span.first_tick, "to_tick": span.last_tick,
                "signals": len(recorded), "images_cut": span.images_cut}

    def _image_sources(self) -> list[Any]:
        """The blocks --record would tap: an image output and no connected input."""
        internal = {i for i, s in enumerate(self.model.signals) if s.internal}
        return [cb for cb in self.model.blocks if not cb.inserted
                and all(slot in internal for slot in cb.in_slots)
                and any(p.kind == "image" for p in cb.block.output_ports())]

    def _write_recording(self, folder: str, span: Span, recorded: dict) -> None:
        """The --record folder (blocks/io/replay.py's format) of the span."""
        if os.path.exists(folder):
            raise ApiError(409, f"{folder} exists already", hint="record again")
        clock = self.sim.clock
        os.makedirs(folder)
        sources = {}
        for cb, hits in span.sources.items():
            ports = [[p.name, p.kind] for p in cb.block.output_ports()]
            where = os.path.join(folder, source_folder(cb.path))
            os.makedirs(where)
            with open(os.path.join(where, "timestamps.csv"), "w", newline="") as handle:
                out = csv.writer(handle)
                out.writerow(TIMESTAMPS_HEADER)
                for n, (k, wall, _) in enumerate(hits):
                    out.writerow([n, k, repr(clock.time_of(k)), repr(wall)])
            for (port, kind), column in zip(ports, zip(*[v for _, _, v in hits])):
                if kind == "image":
                    for n, image in enumerate(column):
                        file = os.path.join(where, FRAME_PATTERN.format(port=port).format(n))
                        if not cv2.imwrite(file, image, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
                            raise ApiError(409, f"cannot write {file}")
            try:
                save_values(where, {port: [v[i] for _, _, v in hits]
                                    for i, (port, kind) in enumerate(ports) if kind != "image"})
            except TypeError as exc:
                raise ApiError(409, f"{cb.path}: {exc}") from None
            sources[cb.path] = (cb.block.type_name, float(cb.block.Ts), len(hits), ports)
        write_log(os.path.join(folder, SIGNALS), recorded)
        write_manifest(folder, self.model.file, self.model.base_period,
                       span.last_tick - span.first_tick + 1, sources)

    def state(self) -> dict[str, Any] | None:
        span = self.span
        return None if span is None else {"format": span.format, "from_tick": span.first_tick,
                                          "to_tick": span.last_tick}
