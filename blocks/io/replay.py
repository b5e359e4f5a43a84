"""Recordings: the recorder tap `servolink run --record DIR` inserts, and the Replay source.

A recording folder holds::

    recording.yaml          what was recorded (graph, base period, ticks, sources)
    signals.npz             the logged non-image signals (the --log format)
    <source>/               one folder per recorded source block ('/' in a path -> '__')
        <port>_0000.png     each image output, one lossless PNG per sample hit
        values.npz          the source's non-image outputs, one row per hit
        timestamps.csv      hit, tick, model time (s), wall time (s, Unix epoch)

The PNG names follow ImageSequence's defaults (left_0000.png, right_0000.png), so a
recorded stereo source is also an ImageSequence folder.
"""
import csv
import os
import time

import cv2
import numpy as np
import yaml
from servolink.runtime.api.block import Block, EndOfRun, In, Out
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.params import Param

from . import _files_and_pixels as c
from .background import BackgroundWriter

MANIFEST = "recording.yaml"
FORMAT = 1
FRAME_PATTERN = "{port}_{{:04d}}.png"
TIMESTAMPS_HEADER = ["hit", "tick", "model_time_s", "wall_time_s"]  # timestamps.csv


def source_folder(path):
    return path.replace("/", "__")


def save_values(folder, rows_by_output):
    """A source's values.npz: per non-image output its rows (same shapes: stacked, else
    flat with the shapes beside). TypeError for an output that is not numeric."""
    arrays = {}
    for name, rows in rows_by_output.items():
        rows = [np.asarray(v) for v in rows]
        if rows and any(r.dtype == object for r in rows):
            raise TypeError(f"output '{name}' is not numeric, so it cannot be recorded")
        if len({r.shape for r in rows}) <= 1:
            arrays[name] = np.stack(rows) if rows else np.zeros(0)
        else:
            arrays[name] = np.concatenate([r.ravel() for r in rows])
            arrays[f"shape:{name}"] = np.array([r.shape for r in rows], dtype=np.int64)
    with open(os.path.join(folder, "values.npz"), "wb") as handle:
        np.savez(handle, **arrays)


def read_manifest(folder):
    """The recording's manifest, checked; a GraphError naming the folder otherwise."""
    full = c.resolve(folder)
    name = os.path.join(full, MANIFEST)
    hint = "give the folder a `servolink run GRAPH --record DIR` wrote"
    if not os.path.isdir(full):
        raise GraphError(f"recording '{folder}' does not exist (or is not a folder)", hint=hint)
    if not os.path.isfile(name):
        raise GraphError(f"{folder} is not a recording: no {MANIFEST} in it",
                         hint=f"{hint}; {c.describe_folder(full, guess=False)}")
    try:
        with open(name) as handle:
            doc = yaml.safe_load(handle)
    except (OSError, yaml.YAMLError) as exc:
        raise GraphError(f"{name}: the recording's manifest is corrupt ({exc})",
                         hint="record again") from None
    ok = isinstance(doc, dict) and doc.get("servolink_recording") == FORMAT and \
        isinstance(doc.get("sources"), dict) and isinstance(doc.get("ticks"), int)
    if ok:
        for spec in doc["sources"].values():
            ok = ok and isinstance(spec, dict) and isinstance(spec.get("outputs"), list) \
                and isinstance(spec.get("hits"), int) and "period" in spec
    if not ok:
        raise GraphError(f"{name}: the recording's manifest is corrupt (not a servolink "
                         f"recording, format {FORMAT})", hint="record again")
    doc["folder"] = full
    return doc


class RecordTap(Block):
    """The recorder `--record` puts beside each image source (not a block type to use).

    Its inputs are every output of the source; each hit writes the image outputs as
    lossless PNGs (on the block's own thread, off the tick), keeps the other outputs for
    values.npz and adds a timestamps.csv row.
    """

    states = ("_hits",)
    folder = Param("str", doc="this source's folder inside the recording")
    ports = Param("list", items=Param("list", items=Param("str"), length=2),
                  doc="[[name, kind], ...] of the source's outputs")

    def input_ports(self):
        return tuple(In(name, kind) for name, kind in self.ports)

    def configure(self):
        os.makedirs(self.folder, exist_ok=True)
        self._times = open(os.path.join(self.folder, "timestamps.csv"), "w", newline="")
        self._csv = csv.writer(self._times)
        self._csv.writerow(TIMESTAMPS_HEADER)
        self._values = {name: [] for name, kind in self.ports if kind != "image"}

    def start(self):
        self._hits = 0
        if getattr(self, "_background", None) is None:
            self._background = BackgroundWriter(self.path)

    def output(self, *values):
        hit = self._hits
        for (name, kind), value in zip(self.ports, values):
            if kind == "image":
                self._write_image(name, hit, value)
            else:
                self._values[name].append(value)
        self._csv.writerow([hit, self._clock.tick, repr(self.time), repr(time.time())])
        self._times.flush()

    def _write_image(self, name, hit, image):
        if not isinstance(image, np.ndarray) or image.dtype not in (np.uint8, np.uint16):
            kind = getattr(image, "dtype", type(image).__name__)
            raise self.error(f"output '{name}' is {kind}, which PNG cannot keep exactly",
                             hint="recordable images are uint8 or uint16")
        file = os.path.join(self.folder, FRAME_PATTERN.format(port=name).format(hit))
        pixels = image.copy()  # written after this tick, when the source may reuse its array

        def write():
            if not cv2.imwrite(file, pixels, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
                raise self.error(f"cannot write {file}")
        self._background.submit(write)

    def update(self, *values):
        self._hits += 1

    def stop(self):
        background, self._background = getattr(self, "_background", None), None
        try:
            if background is not None:
                background.close()
        finally:
            if getattr(self, "_times", None) is not None and not self._times.closed:
                self._times.close()

    def hits(self):
        return self._hits if hasattr(self, "_hits") else 0

    def write_values(self):
        try:
            save_values(self.folder, {name: rows[:self.hits()]
                                      for name, rows in self._values.items()})
        except TypeError as exc:
            raise self.error(str(exc)) from None


class Replay(Block):
    """A recorded source played back in simulation time, one recorded hit per sample hit.

    `servolink run GRAPH --replay DIR` puts a Replay in place of every source block the
    recording holds (same path, same output ports, same rate), so the rest of the graph
    runs unchanged and, with the same parameters, tick for tick as recorded: images come
    from the recording's lossless PNGs, the other outputs (a rig's truth, a frame index)
    from its values.npz. The block can also be written in a graph by hand.

    At build time the recording is checked: its recording.yaml, every frame file of
    every hit, values.npz with one row per hit; a missing or corrupt part is an error
    naming it. The block's period must be the recorded one (tick for tick). After the last
    recorded hit the run ends cleanly (EndOfRun): a 20-tick recording replays 20 ticks.

    Its outputs are the recorded source's (for example left, right, truth, visible of a
    SyntheticStereo).

        rig: {type: Replay, params: {folder: recordings/run1, source: rig}}
    """

    states = ("_position",)
    folder = Param("str", doc="the recording folder (servolink run --record DIR)")
    source = Param("str", doc="the recorded source block's path in the recording")

    def check(self):
        manifest = read_manifest(self.folder)
        sources = manifest["sources"]
        if self.source not in sources:
            raise self.error(f"no source '{self.source}' in the recording {self.folder}",
                             param="source",
                             hint="recorded sources: " + (", ".join(sources) or "none"))
        self._spec = sources[self.source]
        self._dir = os.path.join(manifest["folder"], source_folder(self.source))
        self._outputs = tuple(Out(o["name"], o["kind"], initial=None if o["kind"] == "image"
                                  else 0.0) for o in self._spec["outputs"])

    def output_ports(self):
        return self._outputs

    def configure(self):
        spec, hits = self._spec, self._spec["hits"]
        if abs(float(spec["period"]) - self.Ts) > 1e-12 * max(1.0, self.Ts):
            raise self.error(f"the recording has one hit every {spec['period']:g} s but this "
                             f"block runs every {self.Ts:g} s", param="source",
                             hint="replay at the recorded rate (tick for tick)")
        if hits < 1:
            raise self.error(f"the recording of '{self.source}' has no frames",
                             param="folder", hint="record at least one tick")
        for out in self._outputs:
            if out.kind != "image":
                continue
            pattern = FRAME_PATTERN.format(port=out.name)
            found = c.numbers_on_disk(self._dir, pattern)
            missing = [n for n in range(hits) if n not in found]
            if missing:
                raise self.error(f"the recording is incomplete: no {pattern.format(missing[0])} "
                                 f"in {self._dir} ({len(missing)} of {hits} frames missing)",
                                 param="folder", hint="record again")
        self._values = self._load_values(hits)
        for out in self._outputs:  # the first frames decode
            if out.kind == "image":
                self._image(out.name, 0)

    def _load_values(self, hits):
        name = os.path.join(self._dir, "values.npz")
        try:
            with np.load(name, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError, EOFError) as exc:
            raise self.error(f"cannot read {name}: {exc}", param="folder",
                             hint="the recording is corrupt; record again") from None
        values = {}
        for out in self._outputs:
            if out.kind == "image":
                continue
            if out.name not in arrays:
                raise self.error(f"{name} has no '{out.name}'", param="folder",
                                 hint="the recording is corrupt; record again")
            data, shapes = arrays[out.name], arrays.get(f"shape:{out.name}")
            if shapes is None:
                rows = list(data) if data.ndim else []
            else:
                sizes = [int(np.prod(s)) for s in shapes]
                ends = np.cumsum(sizes)
                rows = [data[e - n:e].reshape(s) for n, e, s in zip(sizes, ends, shapes)]
            if len(rows) < hits:
                raise self.error(f"{name}: '{out.name}' has {len(rows)} rows for {hits} hits",
                                 param="folder", hint="the recording is corrupt; record again")
            values[out.name] = [r.item() if r.ndim == 0 else r for r in rows[:hits]]
        return values

    def _image(self, port, n):
        file = os.path.join(self._dir, FRAME_PATTERN.format(port=port).format(n))
        image = cv2.imread(file, cv2.IMREAD_UNCHANGED)
        if image is None:
            raise self.error(f"cannot read {file}: the recording is corrupt", param="folder",
                             hint="record again")
        return image

    def start(self):
        self._position = 0
        c.notice(self, f"replaying {self._spec['hits']} recorded hits of "
                       f"{self._spec.get('type', 'a source')} from {self._dir}")

    def output(self):
        n = self._position
        if n >= self._spec["hits"]:
            raise EndOfRun
        outs = tuple(self._image(o.name, n) if o.kind == "image" else self._values[o.name][n]
                     for o in self._outputs)
        return outs[0] if len(outs) == 1 else outs

    def update(self):
        self._position += 1
