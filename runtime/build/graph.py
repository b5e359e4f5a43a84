"""The graph file format (version 1): read a file into a GraphSpec, checking its shape.

This module knows the keys and the link syntax; it does not know blocks. Everything it
returns carries the file and line it came from, so later stages can point at them.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from typing import Any

from . import yamldoc
from ..api.errors import GraphError, suggest
from .yamldoc import Map, Seq

FORMAT_VERSION = 1
TOP_KEYS = ("servolink", "name", "description", "rate", "parameters", "blocks", "links",
            "inputs", "outputs", "auto_rate_transition", "threads", "stop_time",
            "layout")  # layout: block positions the graph editor keeps; the compiler ignores it
BLOCK_KEYS = ("type", "subsystem", "params", "rate", "description", "enable", "trigger")
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
ENDPOINT = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)(?:\.([A-Za-z_][A-Za-z0-9_]*))?\s*\Z")


@dataclass
class Where:
    file: str
    line: int


@dataclass
class BlockSpec:
    name: str
    where: Where
    type: str | None = None
    type_line: int = 0
    subsystem: str | None = None  # absolute path of the subsystem file
    subsystem_line: int = 0
    params: Map = field(default_factory=Map)
    rate: Any = None
    rate_line: int = 0
    description: str = ""
    # a conditionally executed subsystem instance (runtime/build/conditional.py): the
    # 'enable' or 'trigger' key, its value (a Map, or True) and its line
    condition: str | None = None
    condition_value: Any = None
    condition_line: int = 0


@dataclass(frozen=True)
class Endpoint:
    block: str | None  # None: a port of the graph itself (a subsystem inport/outport)
    port: str

    def __str__(self) -> str:
        return self.port if self.block is None else f"{self.block}.{self.port}"


@dataclass
class LinkSpec:
    source: Endpoint
    destination: Endpoint
    where: Where


@dataclass
class GraphSpec:
    file: str
    name: str
    description: str
    rate: Any
    rate_line: int
    parameters: Map
    blocks: dict[str, BlockSpec]
    links: list[LinkSpec]
    inputs: list[str]
    outputs: list[str]
    auto_rate_transition: bool
    where: Where
    threads: int = 1
    stop_time: float = 10.0


def _expect(value: Any, kind: type | tuple, what: str, file: str, line: int, hint: str) -> Any:
    if not isinstance(value, kind):
        raise GraphError(f"{what} must be {hint}, got {type(value).__name__} {value!r:.40}",
                         file=file, line=line)
    return value


def _check_keys(mapping: Map, allowed: tuple, file: str, path: str | None, what: str) -> None:
    for key in mapping:
        if key not in allowed:
            raise GraphError(f"unknown key '{key}' in {what}", file=file,
                             line=mapping.line_of(key), path=path,
                             hint=suggest(str(key), allowed, "one of the keys"))


def _port_list(doc: Map, key: str, file: str) -> list[str]:
    if key not in doc or doc[key] is None:
        return []
    items = _expect(doc[key], Seq, f"'{key}'", file, doc.value_line(key), "a list of port names")
    names: list[str] = []
    for i, item in enumerate(items):
        if not isinstance(item, str) or not NAME.match(item):
            raise GraphError(f"'{key}' entry {item!r} is not a port name", file=file,
                             line=items.line_of(i),
                             hint="a port name is letters, digits and underscores")
        if item in names:
            raise GraphError(f"port '{item}' is listed twice in '{key}'", file=file,
                             line=items.line_of(i))
        names.append(item)
    return names


def parse_link(text: Any, file: str, line: int) -> list[LinkSpec]:
    """`source -> destination[, destination ...]`."""
    hint = "write a link as 'block.port -> block.port, other.port'"
    if not isinstance(text, str):
        raise GraphError(f"a link must be a string, got {text!r:.60}", file=file, line=line,
                         hint=hint)
    parts = text.split("->")
    if len(parts) != 2:
        raise GraphError(f"link '{text}' needs exactly one '->'", file=file, line=line,
                         hint=hint)
    source = _endpoint(parts[0], text, file, line, hint)
    targets = parts[1].split(",")
    links = []
    for target in targets:
        links.append(LinkSpec(source, _endpoint(target, text, file, line, hint),
                              Where(file, line)))
    return links


def _endpoint(text: str, link: str, file: str, line: int, hint: str) -> Endpoint:
    match = ENDPOINT.match(text)
    if not match:
        detail = "nested block paths ('a/b.port') are not visible here: use the " \
                 "subsystem's port" if "/" in text else hint
        raise GraphError(f"'{text.strip()}' in link '{link}' is not 'block.port' or a port "
                         "name", file=file, line=line, hint=detail)
    block, port = match.groups()
    if port is None:
        return Endpoint(None, block)
    return Endpoint(block, port)


def parse_file(path: str) -> GraphSpec:
    """Read and check one graph file (not the subsystems it uses)."""
    doc = yamldoc.load_file(path)
    file = doc.file if isinstance(doc, (Map, Seq)) else yamldoc.shown_path(path)
    if not isinstance(doc, Map):
        raise GraphError("a graph file must be a mapping with 'servolink: 1', 'blocks' and "
                         "'links'", file=file, line=getattr(doc, "line", 1) or 1)
    if "servolink" not in doc:
        raise GraphError("missing 'servolink:' format version", file=file, line=1,
                         hint=f"start the file with 'servolink: {FORMAT_VERSION}'")
    if doc["servolink"] != FORMAT_VERSION or isinstance(doc["servolink"], bool):
        raise GraphError(f"format version {doc['servolink']!r} is not supported", file=file,
                         line=doc.value_line("servolink"),
                         hint=f"this servolink reads 'servolink: {FORMAT_VERSION}'")
    _check_keys(doc, TOP_KEYS, file, None, "a graph file")
    name = doc.get("name") or os.path.splitext(os.path.basename(path))[0]
    _expect(name, str, "'name'", file, doc.value_line("name"), "a string")
    parameters = doc.get("parameters") or Map()
    _expect(parameters, Map, "'parameters'", file, doc.value_line("parameters"),
            "a mapping of names to values")
    for key in parameters:
        if not isinstance(key, str) or not NAME.match(key):
            raise GraphError(f"workspace parameter name {key!r} is not a name", file=file,
                             line=parameters.line_of(key),
                             hint="letters, digits and underscores, not starting with a digit")
    blocks_doc = doc.get("blocks")
    if not isinstance(blocks_doc, Map) or not blocks_doc:
        raise GraphError("'blocks' must be a mapping of block names to blocks", file=file,
                         line=doc.value_line("blocks") if "blocks" in doc else 1,
                         hint="for example 'blocks: {gain: {type: Gain}}'")
    inputs = _port_list(doc, "inputs", file)
    outputs = _port_list(doc, "outputs", file)
    blocks: dict[str, BlockSpec] = {}
    base = os.path.dirname(os.path.abspath(path))
    for block_name, body in blocks_doc.items():
        line = blocks_doc.line_of(block_name)
        blocks[block_name] = parse_block(block_name, body, file, line, base)
        if block_name in inputs or block_name in outputs:
            raise GraphError(f"'{block_name}' is both a block and a port of this graph",
                             file=file, line=line, hint="rename one of them")
    links: list[LinkSpec] = []
    links_doc = doc.get("links") or Seq()
    _expect(links_doc, Seq, "'links'", file, doc.value_line("links"),
            "a list of 'source -> destination' strings")
    for i, text in enumerate(links_doc):
        links.extend(parse_link(text, file, links_doc.line_of(i)))
    auto = doc.get("auto_rate_transition", False)
    _expect(auto, bool, "'auto_rate_transition'", file, doc.value_line("auto_rate_transition"),
            "true or false")
    threads = doc.get("threads", 1)
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 64:
        raise GraphError(f"'threads' must be a whole number from 1 to 64, got {threads!r:.40}",
                         file=file, line=doc.value_line("threads"),
                         hint="1 runs every block in one thread; 2 or more run independent "
                              "subsystems of a rate group concurrently")
    stop_time = doc.get("stop_time", 10.0)
    if isinstance(stop_time, bool) or not isinstance(stop_time, (int, float)) or \
            not 0 <= stop_time < math.inf:
        raise GraphError(f"'stop_time' must be a number of seconds >= 0, got {stop_time!r:.40}",
                         file=file, line=doc.value_line("stop_time"),
                         hint="the simulated run's length when servolink run has no --steps "
                              "or --duration (Simulink's Stop time, 10 s by default); a Stop "
                              "block may end the run sooner")
    description = doc.get("description") or ""
    return GraphSpec(file=file, name=name, description=str(description), rate=doc.get("rate"),
                     rate_line=doc.value_line("rate"), parameters=parameters, blocks=blocks,
                     links=links, inputs=inputs, outputs=outputs, auto_rate_transition=auto,
                     where=Where(file, 1), threads=threads, stop_time=float(stop_time))


def parse_block(name: Any, body: Any, file: str, line: int, base: str) -> BlockSpec:
    """One block entry of a graph file (also of a target profile)."""
    if isinstance(name, bool) or name is None:
        raise GraphError(f"block name {name!r} is not a name", file=file, line=line,
                         hint="YAML reads on/off/yes/no/true/false/null as values: quote the "
                              "name or choose another")
    if not isinstance(name, str) or not NAME.match(name):
        raise GraphError(f"block name {name!r} is not a name", file=file, line=line,
                         hint="letters, digits and underscores, not starting with a digit")
    if not isinstance(body, Map):
        raise GraphError("a block must be a mapping such as {type: Gain}", file=file,
                         line=line, path=name)
    _check_keys(body, BLOCK_KEYS, file, name, "a block")
    spec = BlockSpec(name=name, where=Where(file, line))
    has_type, has_sub = "type" in body, "subsystem" in body
    if has_type == has_sub:
        raise GraphError("a block needs exactly one of 'type' or 'subsystem'", file=file,
                         line=line, path=name,
                         hint="'type: Gain' for a library block, 'subsystem: file.yaml' for "
                              "a subsystem")
    if has_type:
        spec.type = _expect(body["type"], str, "'type'", file, body.value_line("type"),
                            "a block type name")
        spec.type_line = body.value_line("type")
    else:
        sub = _expect(body["subsystem"], str, "'subsystem'", file,
                      body.value_line("subsystem"), "a path to a graph file")
        spec.subsystem = os.path.normpath(os.path.join(base, sub))
        spec.subsystem_line = body.value_line("subsystem")
    params = body.get("params")
    if params is not None:
        spec.params = _expect(params, Map, "'params'", file, body.value_line("params"),
                              "a mapping of parameter names to values")
        for key in spec.params:
            if not isinstance(key, str):
                raise GraphError(f"parameter name {key!r} is not a name", file=file,
                                 line=spec.params.line_of(key), path=name)
    if "rate" in body:
        spec.rate, spec.rate_line = body["rate"], body.value_line("rate")
    spec.description = str(body.get("description") or "")
    keys = [k for k in ("enable", "trigger") if k in body]
    if keys and has_type:
        raise GraphError(f"'{keys[0]}:' makes a subsystem instance conditionally executed; "
                         f"'{name}' is a library block ({spec.type})", file=file,
                         line=body.line_of(keys[0]), path=name,
                         hint="enable: and trigger: go on a block with 'subsystem: file.yaml'; "
                              "to gate a library block's input, use a Switch")
    if len(keys) == 2:
        raise GraphError("a subsystem instance is either enabled or triggered, not both",
                         file=file, line=body.line_of("trigger"), path=name,
                         hint="an enabled and triggered subsystem is not supported: nest a "
                              "triggered instance in an enabled one, or the other way round")
    if keys:
        spec.condition = keys[0]
        spec.condition_value = body[keys[0]]
        spec.condition_line = body.line_of(keys[0])
    return spec
