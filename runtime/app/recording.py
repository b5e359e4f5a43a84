"""Record and replay: rewrite a flattened graph before it is compiled.

`--record DIR` puts a recorder tap (blocks/io/replay.py RecordTap) beside every image
source, that is every block with an image output and no connected input (SyntheticStereo,
ImageSequence, VideoFile, the cameras); the CLI logs the non-image signals to
DIR/signals.npz and `finish` writes DIR/recording.yaml. `--replay DIR` swaps each recorded
source for a Replay block with the same path, output ports and rate, so the rest of the
graph compiles and runs unchanged. The seam is the FlatGraph between flatten() and
compile_flat(): paths are final there and nothing is scheduled yet.
"""
from __future__ import annotations

import os
import shutil
from fractions import Fraction
from typing import Any

import yaml

from servolink.blocks.io.replay import (FORMAT, FRAME_PATTERN, MANIFEST, RecordTap, Replay,
                                        read_manifest, source_folder)

from ..api.errors import GraphError
from ..build.flatten import FlatBlock, FlatGraph, Source
from ..build.graph import Where
from ..api.sampletime import INHERIT

SIGNALS = "signals.npz"


def image_sources(flat: FlatGraph) -> list[str]:
    """Paths of the blocks with an image output and no connected input."""
    fed = {path for (path, _port) in flat.drivers}
    return [path for path, fb in flat.blocks.items()
            if path not in fed and not fb.inserted
            and any(p.kind == "image" for p in fb.block.output_ports())]


class Recording:
    """One --record DIR: the taps inserted into a graph, and the manifest at the end."""

    def __init__(self, folder: str, graph: str):
        self.folder = os.path.abspath(folder)
        self.graph = os.path.abspath(graph)
        self.taps: dict[str, Any] = {}  # source path -> RecordTap
        self.types: dict[str, str] = {}

    def insert(self, flat: FlatGraph) -> None:
        sources = image_sources(flat)
        if not sources:
            raise GraphError("--record: the graph has no image source to record",
                             file=flat.top.file, line=1,
                             hint="a source is a block with an image output and no "
                                  "connected input (a camera, SyntheticStereo, ImageSequence)")
        if os.path.isfile(self.folder):
            raise GraphError(f"--record {self.folder}: is a file, not a folder")
        if os.path.isdir(self.folder) and os.listdir(self.folder):
            if not os.path.isfile(os.path.join(self.folder, MANIFEST)):
                raise GraphError(f"--record {self.folder}: the folder is not empty and is not "
                                 "a recording", hint="give a new or empty folder (an old "
                                                     "recording there is replaced)")
            for name in os.listdir(self.folder):  # replace an old recording, only that
                full = os.path.join(self.folder, name)
                shutil.rmtree(full) if os.path.isdir(full) else os.remove(full)
        for path in sources:
            fb = flat.blocks[path]
            ports = [[p.name, p.kind] for p in fb.block.output_ports()]
            tap_path = f"{path}(record)"
            tap = RecordTap(tap_path, {"folder": os.path.join(self.folder, source_folder(path)),
                                       "ports": ports})
            flat.blocks[tap_path] = FlatBlock(tap_path, fb.where, tap, INHERIT, fb.where,
                                              inserted=True)
            for name, _kind in ports:
                flat.drivers[(tap_path, name)] = Source(path, name, Where(fb.where.file,
                                                                          fb.where.line))
            self.taps[path] = tap
            self.types[path] = fb.block.type_name

    def finish(self, base_period: Fraction, ticks: int) -> str:
        """Write each source's values.npz and recording.yaml; return the manifest's path."""
        for tap in self.taps.values():
            tap.write_values()
        return write_manifest(self.folder, self.graph, base_period, ticks, {
            path: (self.types[path], float(tap.Ts), tap.hits(), tap.ports)
            for path, tap in self.taps.items()})


def write_manifest(folder: str, graph: str, base_period: Fraction | float, ticks: int,
                   sources: dict[str, tuple[str, float, int, list]]) -> str:
    """recording.yaml for sources {path: (type, period, hits, [[port, kind], ...])};
    return its path. (Also the tuning console's record button, runtime/app/span_record.py.)"""
    described = {}
    for path, (type_name, period, hits, ports) in sources.items():
        described[path] = {
            "type": type_name, "folder": source_folder(path), "period": float(period),
            "hits": int(hits),
            "outputs": [{"name": n, "kind": k, **({"files": FRAME_PATTERN.format(port=n)}
                                                   if k == "image" else {})}
                        for n, k in ports],
            "timestamps": "timestamps.csv", "values": "values.npz"}
    doc = {"servolink_recording": FORMAT, "graph": graph,
           "base_period": float(base_period), "ticks": int(ticks), "signals": SIGNALS,
           "sources": described}
    name = os.path.join(folder, MANIFEST)
    with open(name, "w") as handle:
        yaml.safe_dump(doc, handle, sort_keys=False)
    return name


def replay(flat: FlatGraph, folder: str) -> dict[str, Any]:
    """Swap every recorded source of `flat` for a Replay block; return the manifest."""
    manifest = read_manifest(folder)
    recorded = manifest["sources"]
    missing = [p for p in recorded if p not in flat.blocks]
    if missing:
        raise GraphError(f"--replay {folder}: the recording has source '{missing[0]}' but "
                         "the graph has no such block", file=flat.top.file, line=1,
                         hint=f"replay with the recorded graph ({manifest.get('graph')})")
    for path in image_sources(flat):
        if path not in recorded:
            fb = flat.blocks[path]
            raise GraphError(f"--replay {folder}: image source '{path}' is not in the "
                             "recording", file=fb.where.file, line=fb.where.line, path=path,
                             hint="recorded sources: " + ", ".join(recorded))
    for path in recorded:
        fb = flat.blocks[path]
        block = Replay(path, {"folder": manifest["folder"], "source": path})
        want = [(p.name, p.kind) for p in fb.block.output_ports()]
        have = [(p.name, p.kind) for p in block.output_ports()]
        if want != have:
            raise GraphError(f"--replay {folder}: '{path}' has outputs {want} in the graph "
                             f"but {have} in the recording", file=fb.where.file,
                             line=fb.where.line, path=path,
                             hint="replay with the recorded graph")
        flat.blocks[path] = FlatBlock(path, fb.where, block, fb.rate_decl, fb.rate_where)
    return manifest
