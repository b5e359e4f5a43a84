"""Target profiles (`servolink run GRAPH --target FILE`): a graph's hardware binding.

One graph file runs on the desktop (the synthetic rig, plant models) and on the Pi (the
cameras, the servo board). What differs is kept in a small YAML file beside the graph
rather than in a copy of it (docs/graph-format.md, "Target profiles")::

    servolink_target: 1
    description: Raspberry Pi 4, two C270 webcams, an Arduino with StandardFirmata
    remove: [report]        # blocks with no meaning on the robot, with their links
    bind:                   # replace blocks of the graph, by name, with these
      rig:
        type: StereoCamera
        params: {left_device: /dev/v4l/by-id/..., right_device: /dev/v4l/by-id/...}
    add:                    # blocks the graph does not have
      pan: {type: ServoSerial, params: {port: /dev/ttyACM0, protocol: firmata, channel: 9}}
    links:                  # links to and from the added blocks
      - aim.y -> pan.angle_deg      # aim: a block of the graph

Applied in that order. A bound or added block is written exactly as in a graph file and
is parsed by the same code, so its mistakes are reported at the profile's file and line.
`$name` references read the graph's top-level workspace, and `--set` reaches bound and
added blocks like any other. A link of the graph that meets a bound block must still fit
its ports; a mismatch is reported at that link, naming the profile's line.
"""
from __future__ import annotations

import os

from . import yamldoc
from ..api.errors import GraphError, suggest
from .graph import GraphSpec, Where, parse_block, parse_link
from .yamldoc import Map, Seq

FORMAT = 1
KEYS = ("servolink_target", "description", "remove", "bind", "add", "links")


def load_profile(path: str) -> Map:
    """Read and check the profile's outer shape; the entries are checked when applied."""
    if not os.path.isfile(path):
        raise GraphError(f"--target {path}: no such file",
                         hint="give a target profile such as targets/pi.yaml")
    doc = yamldoc.load_file(path)
    file = getattr(doc, "file", None) or yamldoc.shown_path(path)
    if not isinstance(doc, Map) or "servolink_target" not in doc:
        raise GraphError("a target profile is a mapping that starts with "
                         f"'servolink_target: {FORMAT}'", file=file,
                         line=getattr(doc, "line", 1) or 1,
                         hint="then 'bind:' (blocks replaced), 'add:' (blocks added) and "
                              "'links:' (links to the added blocks)")
    if doc["servolink_target"] != FORMAT or isinstance(doc["servolink_target"], bool):
        raise GraphError(f"target profile format {doc['servolink_target']!r} is not "
                         "supported", file=file, line=doc.value_line("servolink_target"),
                         hint=f"this servolink reads 'servolink_target: {FORMAT}'")
    for key in doc:
        if key not in KEYS:
            raise GraphError(f"unknown key {key!r} in a target profile", file=file,
                             line=doc.line_of(key), hint=suggest(str(key), KEYS))
    for key, kind, what in (("remove", Seq, "a list of block names"),
                            ("bind", Map, "a mapping of block names to blocks"),
                            ("add", Map, "a mapping of block names to blocks"),
                            ("links", Seq, "a list of 'source -> destination' strings")):
        if doc.get(key) is not None and not isinstance(doc[key], kind):
            raise GraphError(f"'{key}' must be {what}", file=file, line=doc.value_line(key))
    return doc


def apply_profile(spec: GraphSpec, path: str) -> dict[str, Where]:
    """Rewrite the top-level graph `spec` with the profile at `path`; return where each
    bound block was bound (for errors at the graph's links)."""
    doc = load_profile(path)
    file = doc.file
    base = os.path.dirname(os.path.abspath(path))
    removed = doc.get("remove") or Seq()
    for i, name in enumerate(removed):
        if name not in spec.blocks:
            raise GraphError(f"remove: the graph {spec.file} has no block {name!r}",
                             file=file, line=removed.line_of(i),
                             hint=suggest(str(name), spec.blocks, "a block of the graph"))
        del spec.blocks[name]
        spec.links = [link for link in spec.links
                      if name not in (link.source.block, link.destination.block)]
    bind = doc.get("bind") or Map()
    bound: dict[str, Where] = {}
    for name, body in bind.items():
        line = bind.line_of(name)
        if name not in spec.blocks:
            raise GraphError(f"bind: the graph {spec.file} has no block {name!r}", file=file,
                             line=line, hint=suggest(str(name), spec.blocks, "a block of the "
                                                     "graph (or put a new block under add:)"))
        spec.blocks[name] = parse_block(name, body, file, line, base)
        bound[name] = Where(file, line)
    add = doc.get("add") or Map()
    for name, body in add.items():
        line = add.line_of(name)
        if name in spec.blocks:
            raise GraphError(f"add: the graph {spec.file} already has a block {name!r}",
                             file=file, line=line, path=str(name),
                             hint="put it under bind: to replace it, or choose another name")
        spec.blocks[name] = parse_block(name, body, file, line, base)
    links = doc.get("links") or Seq()
    for i, text in enumerate(links):
        spec.links.extend(parse_link(text, file, links.line_of(i)))
    return bound
