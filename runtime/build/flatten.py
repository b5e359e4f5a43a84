"""Flatten a graph and its subsystems into block instances and resolved connections.

Subsystem instances become path prefixes (`detect_left/threshold`); their ports vanish:
every block input ends up holding the (block, port) of the real output that drives it.
Workspace references are resolved here, each instance in its own scope.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from . import conditional as cond
from . import graph as graphfile
from ..api import registry, sampletime
from ..api.block import Block
from ..api.errors import GraphError, suggest
from .graph import BlockSpec, Endpoint, GraphSpec, Where
from .changes import ParameterNames
from .target import apply_profile
from .workspace import Entry, Scope
from .yamldoc import Map, Seq

MAX_SUBSYSTEM_DEPTH = 32
MAX_BLOCKS = 200_000  # after subsystem expansion; compiling takes about 50 us a block
MAX_PORTS = 1000  # inputs of one block, and outputs (Sum signs, Product ops, Demux count)


@dataclass
class FlatBlock:
    path: str
    where: Where
    block: Block
    rate_decl: Any  # Rate, "inherit" or "constant"
    rate_where: Where
    param_sources: dict[str, tuple[Any, Scope, Where]] = field(default_factory=dict)
    param_deps: dict[str, set[Entry]] = field(default_factory=dict)
    inserted: bool = False  # put in by the compiler (an automatic rate transition)


@dataclass(frozen=True)
class Source:
    path: str
    port: str
    where: Where  # the link that made this connection (the innermost one)


@dataclass
class FlatGraph:
    top: GraphSpec
    blocks: dict[str, FlatBlock]
    drivers: dict[tuple[str, str], Source]  # (block path, input port) -> real output
    workspace: dict[str, Entry]  # full name -> entry, every scope
    base_rate: Any  # the top-level `rate:` (Rate) or None
    files: list[str]
    instance_ports: dict = field(default_factory=dict)  # see _Flattener.instance_ports
    # conditional subsystem instances (conditional.py), outermost first
    conditionals: dict[str, cond.CondSpec] = field(default_factory=dict)
    # blocks that take their rate from these blocks instead of their drivers (the blocks
    # of a triggered subsystem run at the rate of its trigger signal: COND-11)
    rate_sources: dict[str, list[str]] = field(default_factory=dict)
    # extra execution-order edges (source path, destination path, where): a control block
    # runs before every block of its instance (COND-1)
    order_edges: list[tuple[str, str, Where]] = field(default_factory=list)
    members: dict[str, list[str]] = field(default_factory=dict)  # instance -> block paths


# Virtual nodes: ("in"|"out", block path, port) are real ports; ("sin"|"sout", instance
# path, port) are a subsystem instance's inport and outport, seen alike from both sides.
Node = tuple[str, str, str]


class _Flattener:
    def __init__(self, overrides: dict[str, Any]):
        self.specs: dict[str, GraphSpec] = {}
        self.blocks: dict[str, FlatBlock] = {}
        self.links: dict[Node, tuple[Node, Where]] = {}
        self.instances: dict[str, tuple[GraphSpec, Where]] = {}
        self.workspace: dict[str, Entry] = {}
        self.overrides = dict(overrides)  # full name -> value; consumed as they are used
        self.used_overrides: set[str] = set()
        self.bound: dict[str, Where] = {}  # block path -> where a target profile bound it
        self.sizes: dict[str, int] = {}  # graph file -> blocks it expands to (see size)
        self.conditionals: dict[str, cond.CondSpec] = {}

    def spec(self, path: str) -> GraphSpec:
        if path not in self.specs:
            self.specs[path] = graphfile.parse_file(path)
        return self.specs[path]

    def size(self, path: str, within: tuple[str, ...] = ()) -> int:
        """How many blocks an instance of the graph file `path` expands to, known before
        expanding it (a few files including each other several times multiply). A file
        that cannot be read, or includes itself, counts what it has so far: expansion
        reports those mistakes where they are."""
        if path in self.sizes:
            return self.sizes[path]
        if path in within or len(within) > MAX_SUBSYSTEM_DEPTH:
            return 0
        try:
            spec = self.spec(path)
        except GraphError:
            return 0
        total = 0
        for bspec in spec.blocks.values():
            if bspec.type is not None:
                total += 1
            elif bspec.subsystem is not None and os.path.isfile(bspec.subsystem):
                total += self.size(bspec.subsystem, within + (path,))
            total = min(total, MAX_BLOCKS + 1)  # enough to know it is too many
        self.sizes[path] = total
        return total

    # -- one level --------------------------------------------------------------------
    def expand(self, spec: GraphSpec, prefix: str, scope: Scope, stack: list[str]) -> None:
        for name, bspec in spec.blocks.items():
            path = prefix + name
            if bspec.type is not None:
                if len(self.blocks) >= MAX_BLOCKS:
                    raise GraphError(f"this block brings the graph to {len(self.blocks) + 1} "
                                     "blocks after subsystem expansion",
                                     file=bspec.where.file, line=bspec.where.line, path=path,
                                     hint=f"a graph holds at most {MAX_BLOCKS} blocks")
                self.blocks[path] = self.instantiate(bspec, path, scope)
            else:
                self.subsystem(bspec, path, scope, stack)
        self.connect(spec, prefix)

    def instantiate(self, bspec: BlockSpec, path: str, scope: Scope) -> FlatBlock:
        file = bspec.where.file
        try:
            cls = registry.get(bspec.type)
        except GraphError as exc:
            raise exc.located(file, bspec.type_line or bspec.where.line, path) from None
        values: dict[str, Any] = {}
        where: dict[str, Where] = {}  # where each value was written (its errors point there)
        flat = FlatBlock(path, bspec.where, None, None, bspec.where)  # type: ignore[arg-type]
        for pname, raw in bspec.params.items():
            line = bspec.params.value_line(pname)
            if pname not in cls.params:
                raise GraphError(f"unknown parameter '{pname}' of {cls.type_name}", file=file,
                                 line=bspec.params.line_of(pname), path=path,
                                 hint=suggest(pname, cls.params, "one of the parameters"))
            value, deps = scope.evaluate(raw, file, line, path)
            flat.param_sources[pname] = (raw, scope, Where(file, line))
            flat.param_deps[pname] = deps
            values[pname], where[pname] = value, Where(file, line)
        for pname in cls.params:
            full = f"{path}.{pname}"
            if full in self.overrides:
                self.used_overrides.add(full)
                values[pname] = self.overrides[full]
                where.pop(pname, None)
                flat.param_deps[pname] = set()
        try:
            flat.block = cls(path, values)  # the one validation of every value
        except GraphError as exc:
            if exc.param in values and exc.param not in where:  # from --set or --params
                exc.path = f"--set {path}.{exc.param}"
                raise exc from None
            at = where.get(exc.param, bspec.where)
            item = getattr(exc, "item", None)  # a place inside the value (StateChart)
            if item and exc.param in flat.param_sources:
                at = Where(at.file, _line_inside(flat.param_sources[exc.param][0], item,
                                                 at.line))
            raise exc.located(at.file, at.line, path) from None
        for kind, ports in (("inputs", flat.block.input_ports()),
                            ("outputs", flat.block.output_ports())):
            if len(ports) > MAX_PORTS:
                raise GraphError(f"{cls.type_name} has {len(ports)} {kind}", file=file,
                                 line=bspec.where.line, path=path,
                                 hint=f"a block has at most {MAX_PORTS} {kind}; combine "
                                      "signals in stages (a Sum of Sums, a Mux of Muxes)")
        if bspec.rate is not None:
            try:
                flat.rate_decl = sampletime.parse(bspec.rate)
            except GraphError as exc:
                raise exc.located(file, bspec.rate_line, path) from None
            flat.rate_where = Where(file, bspec.rate_line)
        else:
            flat.rate_decl = sampletime.parse(cls.sample_time)
        return flat

    def subsystem(self, bspec: BlockSpec, path: str, parent: Scope, stack: list[str]) -> None:
        file, line = bspec.where.file, bspec.where.line
        target = bspec.subsystem
        if os.path.isdir(target):
            inside = sorted(f for f in os.listdir(target) if f.endswith((".yaml", ".yml")))
            raise GraphError(f"subsystem '{os.path.relpath(target)}' is a folder, not a graph "
                             "file", file=file, line=bspec.subsystem_line or line, path=path,
                             hint=_folder_hint(target, file, inside))
        if not os.path.isfile(target):
            folder = os.path.dirname(target)
            nearby = [f for f in os.listdir(folder) if f.endswith((".yaml", ".yml"))] \
                if os.path.isdir(folder) else []
            raise GraphError(f"subsystem file '{os.path.relpath(target)}' does not exist",
                             file=file, line=bspec.subsystem_line or line, path=path,
                             hint=suggest(os.path.basename(target), nearby,
                                          "one of the graph files there"))
        if target in stack:
            chain = " -> ".join(os.path.relpath(p) for p in stack[stack.index(target):])
            raise GraphError(f"subsystem includes itself: {chain} -> {os.path.relpath(target)}",
                             file=file, line=bspec.subsystem_line or line, path=path,
                             hint="a subsystem cannot contain an instance of itself")
        if len(stack) >= MAX_SUBSYSTEM_DEPTH:
            raise GraphError(f"subsystems nested more than {MAX_SUBSYSTEM_DEPTH} deep",
                             file=file, line=line, path=path)
        if bspec.rate is not None:
            raise GraphError("a subsystem instance has no rate of its own", file=file,
                             line=bspec.rate_line, path=path,
                             hint="set rate: on the blocks inside, or on a RateTransition "
                                  "in front of the subsystem")
        sub = self.spec(target)
        inner = self.size(target)
        if len(self.blocks) + inner > MAX_BLOCKS:
            many = f"more than {MAX_BLOCKS}" if inner > MAX_BLOCKS else str(inner)
            total = f"more than {MAX_BLOCKS}" if inner > MAX_BLOCKS \
                else str(len(self.blocks) + inner)
            raise GraphError(f"this instance of '{sub.name}' ({many} blocks) brings the graph "
                             f"to {total} blocks after subsystem expansion", file=file,
                             line=line, path=path,
                             hint=f"a graph holds at most {MAX_BLOCKS} blocks; subsystems "
                                  "that include others several times multiply")
        scope = Scope(path + "/", sub.file)
        for pname in bspec.params:
            if pname not in sub.parameters:
                raise GraphError(f"subsystem '{sub.name}' has no parameter '{pname}'",
                                 file=file, line=bspec.params.line_of(pname), path=path,
                                 hint=suggest(pname, sub.parameters,
                                              "one of its workspace parameters"))
        for pname, raw in sub.parameters.items():
            if pname in bspec.params:
                scope.define(pname, bspec.params[pname], parent, file,
                             bspec.params.value_line(pname))
            else:
                scope.define(pname, raw, scope, sub.file, sub.parameters.value_line(pname))
            self.apply_override(scope, pname)
            self.workspace[scope.full_name(pname)] = scope.entries[pname]
        self.instances[path] = (sub, bspec.where)
        if bspec.condition is not None:
            self.conditional(bspec, path, sub, parent)
        self.expand(sub, path + "/", scope, stack + [target])

    def conditional(self, bspec: BlockSpec, path: str, sub: GraphSpec, parent: Scope) -> None:
        """An `enable:`/`trigger:` instance: its control block, before its blocks."""
        kind = bspec.condition
        if kind in sub.inputs:
            raise GraphError(f"subsystem '{sub.name}' has an input named '{kind}', which "
                             f"would be hidden by the {kind} input of this instance",
                             file=bspec.where.file, line=bspec.condition_line, path=path,
                             hint=f"rename the input '{kind}' in {os.path.relpath(sub.file)}")
        spec = cond.parse(bspec, path, sub.outputs, parent, sub.name)
        block = cond.CONTROLS[kind](spec.control_path, spec)
        where = spec.where
        self.blocks[spec.control_path] = FlatBlock(spec.control_path, where, block,
                                                   sampletime.INHERIT, where)
        self.conditionals[path] = spec

    def apply_override(self, scope: Scope, name: str) -> None:
        full = scope.full_name(name)
        if full in self.overrides:
            self.used_overrides.add(full)
            entry = scope.entries[name]
            entry.raw, entry.scope, entry.file, entry.line = \
                self.overrides[full], scope, "--set", 0

    # -- links ------------------------------------------------------------------------
    def connect(self, spec: GraphSpec, prefix: str) -> None:
        instance = prefix[:-1]
        for link in spec.links:
            src = self.node(link.source, spec, prefix, instance, link.where, as_source=True)
            dst = self.node(link.destination, spec, prefix, instance, link.where,
                            as_source=False)
            if dst in self.links:
                first = self.links[dst][1]
                raise GraphError(f"input '{link.destination}' is driven twice (first on line "
                                 f"{first.line})", file=link.where.file, line=link.where.line,
                                 path=instance or None,
                                 hint="an input takes exactly one signal; use a Sum or a "
                                      "Switch to combine two")
            self.links[dst] = (src, link.where)
            self.check_kinds(src, dst, link)

    def node(self, end: Endpoint, spec: GraphSpec, prefix: str, instance: str, where: Where,
             as_source: bool) -> Node:
        role = "source" if as_source else "destination"

        def fail(msg: str, hint: str | None = None) -> GraphError:
            return GraphError(msg, file=where.file, line=where.line, path=instance or None,
                              hint=hint)

        if end.block is None:
            if as_source and end.port in spec.inputs:
                return ("sin", instance, end.port)
            if not as_source and end.port in spec.outputs:
                return ("sout", instance, end.port)
            if end.port in spec.blocks:
                raise fail(f"'{end.port}' is a block: name one of its ports",
                           hint=f"write '{end.port}.<port>'")
            own = spec.inputs if as_source else spec.outputs
            kind = "inputs" if as_source else "outputs"
            raise fail(f"'{end.port}' is not one of this graph's {kind} (link {role})",
                       hint=suggest(end.port, own, f"one of its {kind}"))
        if end.block not in spec.blocks:
            raise fail(f"link {role} '{end}' names a block '{end.block}' that does not exist",
                       hint=suggest(end.block, spec.blocks, "one of the blocks"))
        path = prefix + end.block
        if path in self.instances:
            sub = self.instances[path][0]
            spec = self.conditionals.get(path)
            if spec is not None and end.port == spec.kind:
                if as_source:
                    raise fail(f"'{end}' is the {spec.kind} input of '{end.block}'; a link "
                               "runs from an output to inputs")
                return ("in", spec.control_path, "u")
            if end.port in ("enable", "trigger") and not as_source and \
                    end.port not in sub.inputs:
                raise fail(f"subsystem '{end.block}' has no input '{end.port}'",
                           hint=f"declare '{end.port}:' on the instance ('{end.block}: "
                                f"{{subsystem: ..., {end.port}: {{...}}}}') to give it "
                                f"{'an enable' if end.port == 'enable' else 'a trigger'} "
                                "input; its inputs: " + (", ".join(sub.inputs) or "none"))
            ports = sub.outputs if as_source else sub.inputs
            if end.port not in ports:
                other = sub.inputs if as_source else sub.outputs
                if end.port in other:
                    raise fail(f"'{end}' is an {'input' if as_source else 'output'} of the "
                               f"subsystem; a link runs from an output to inputs")
                kind = "outputs" if as_source else "inputs"
                raise fail(f"subsystem '{end.block}' has no {kind[:-1]} '{end.port}'",
                           hint=suggest(end.port, ports, f"one of its {kind}"))
            return ("sout" if as_source else "sin", path, end.port)
        block = self.blocks[path].block
        outs = [p.name for p in block.output_ports()]
        ins = [p.name for p in block.input_ports()]
        ports, other = (outs, ins) if as_source else (ins, outs)
        if end.port not in ports:
            # a graph's link meeting a block that a target profile put in: say where from
            bound = self.bound.get(path)
            origin = f" (bound by the target profile {bound.file}:{bound.line})" \
                if bound else ""
            if end.port in other:
                raise fail(f"'{end}' is an {'input' if as_source else 'output'} of "
                           f"{block.type_name}{origin}; a link runs from an output to inputs",
                           hint=f"write it as '... -> {end}'" if as_source else
                           f"write it as '{end} -> ...'")
            kind = "outputs" if as_source else "inputs"
            raise fail(f"{block.type_name} '{end.block}' has no {kind[:-1]} '{end.port}'"
                       + origin,
                       hint=suggest(end.port, ports, f"one of its {kind}") +
                       ("; bind a block with that port, or remove: the block the link "
                        "leads to" if bound else ""))
        return ("out" if as_source else "in", path, end.port)

    def check_kinds(self, src: Node, dst: Node, link: graphfile.LinkSpec) -> None:
        if src[0] != "out" or dst[0] != "in":
            return
        out_kind = _port(self.blocks[src[1]].block.output_ports(), src[2]).kind
        in_kind = _port(self.blocks[dst[1]].block.input_ports(), dst[2]).kind
        if not kinds_connect(out_kind, in_kind):
            raise GraphError(f"'{link.source}' carries {out_kind} signals but "
                             f"'{link.destination}' takes {in_kind}", file=link.where.file,
                             line=link.where.line, hint="connect an image output to an image "
                                                        "input")

    # -- resolution -------------------------------------------------------------------
    def resolve(self) -> dict[tuple[str, str], Source]:
        drivers: dict[tuple[str, str], Source] = {}
        for spec in self.conditionals.values():
            if ("in", spec.control_path, "u") not in self.links:
                name = spec.path.rsplit("/", 1)[-1]
                raise GraphError(f"the {spec.kind} input of '{name}' is not connected",
                                 file=spec.where.file, line=spec.where.line, path=spec.path,
                                 hint=f"link a scalar signal to it: '- <block>.<port> -> "
                                      f"{name}.{spec.kind}'")
        for path, flat in self.blocks.items():
            for port in flat.block.input_ports():
                node: Node = ("in", path, port.name)
                if node not in self.links:
                    if port.optional:
                        continue
                    raise GraphError(f"input '{port.name}' is not connected",
                                     file=flat.where.file, line=flat.where.line, path=path,
                                     hint=f"link a signal to {path.rsplit('/', 1)[-1]}."
                                          f"{port.name}")
                drivers[(path, port.name)] = self.follow(node)
        return drivers

    def follow(self, node: Node) -> Source:
        """The real block output that drives `node`, through any subsystem ports."""
        source, where = self.links[node]
        seen = {node}
        while source[0] in ("sin", "sout"):
            if source in seen:
                raise GraphError("links form a loop through subsystem ports with no "
                                 "block on it", file=where.file, line=where.line)
            seen.add(source)
            if source not in self.links:
                raise self.undriven(source, where)
            source = self.links[source][0]
        return Source(source[1], source[2], where)

    def instance_ports(self) -> dict[str, dict[str, dict[str, Source | None]]]:
        """Per subsystem instance: what drives each inport, and each outport's source.

        This is what code generation needs to cut a subsystem out of its graph."""
        result = {}
        for instance, (sub, _) in self.instances.items():
            ports: dict[str, dict[str, Source | None]] = {"inputs": {}, "outputs": {}}
            for kind, names, group in (("sin", sub.inputs, "inputs"),
                                       ("sout", sub.outputs, "outputs")):
                for name in names:
                    node = (kind, instance, name)
                    ports[group][name] = self.follow(node) if node in self.links else None
            result[instance] = ports
        return result

    def undriven(self, node: Node, where: Where) -> GraphError:
        kind, instance, port = node
        if not instance:
            return GraphError(f"graph input '{port}' has nothing driving it", file=where.file,
                              line=where.line, hint="a top-level graph cannot have inputs; "
                                                    "run the graph that uses it as a subsystem")
        sub, at = self.instances[instance]
        if kind == "sin":
            return GraphError(f"input '{port}' of subsystem '{sub.name}' is not connected",
                              file=at.file, line=at.line, path=instance,
                              hint=f"link a signal to {instance.rsplit('/', 1)[-1]}.{port}")
        return GraphError(f"output '{port}' of subsystem '{sub.name}' is not driven inside it",
                          file=sub.file, line=1, path=instance,
                          hint=f"add a link '<block>.<port> -> {port}' in {sub.file}")


def _line_inside(raw: Any, item: tuple, line: int) -> int:
    """The line of a place inside a parameter's value as written: `item` is the keys and
    indices leading to it (a block's GraphError may carry one as `.item`, after its
    `.param`, when a mistake is deep in a structured value: a StateChart's transition).
    The deepest place the YAML holds; the parameter's line when it came from elsewhere
    (a $name)."""
    for key in item:
        if isinstance(raw, Map) and key in raw:
            line, raw = raw.line_of(key), raw[key]
        elif isinstance(raw, Seq) and isinstance(key, int) and 0 <= key < len(raw):
            line, raw = raw.line_of(key), raw[key]
        else:
            break
    return line


def _folder_hint(folder: str, including: str, inside: list[str]) -> str:
    """The graph files in `folder`, written as the including file would name them."""
    if not inside:
        return "it holds no graph files (.yaml, .yml)"
    written = os.path.relpath(folder, os.path.dirname(os.path.abspath(including)))
    names = [os.path.join(written, f) for f in inside[:12]]
    return "a subsystem is one graph file; the graph files in it: " + ", ".join(names) + \
        (", ..." if len(inside) > 12 else "")


def kinds_connect(out_kind: str, in_kind: str) -> bool:
    """Whether an output of one port kind may feed an input of another (the editor offers
    only these links): anything but an image to or from a non-image port."""
    return "any" in (out_kind, in_kind) or (out_kind == "image") == (in_kind == "image")


def _port(ports: tuple, name: str) -> Any:
    return next(p for p in ports if p.name == name)


def flatten(path: str, overrides: dict[str, Any] | None = None,
            target: str | None = None) -> FlatGraph:
    """Read `path` and everything it uses into a FlatGraph; GraphError on any mistake.
    `target`: a target profile (runtime/target.py) that rebinds top-level blocks."""
    flattener = _Flattener(overrides or {})
    top = flattener.spec(os.path.abspath(path))
    if target is not None:
        flattener.bound = apply_profile(top, target)
    scope = Scope("", top.file)
    for name, raw in top.parameters.items():
        scope.define(name, raw, scope, top.file, top.parameters.value_line(name))
        flattener.apply_override(scope, name)
        flattener.workspace[name] = scope.entries[name]
    flattener.expand(top, "", scope, [os.path.abspath(path)])
    unused = set(flattener.overrides) - flattener.used_overrides
    if unused:
        name = sorted(unused)[0]
        names = ParameterNames({p: f.block for p, f in flattener.blocks.items()},
                               flattener.workspace)
        raise names.unknown(name, f"--set {name}: no such parameter")
    base_rate = None
    if top.rate is not None:
        try:
            base_rate = sampletime.parse(top.rate)
        except GraphError as exc:
            raise exc.located(top.file, top.rate_line) from None
        if not isinstance(base_rate, sampletime.Rate):
            raise GraphError("the top-level rate must be a period", file=top.file,
                             line=top.rate_line, hint="for example 'rate: 0.1'")
    for entry in flattener.workspace.values():  # unused ones too: a value, or its error
        if not entry.evaluated:
            entry.value, entry.depends_on = entry.scope.evaluate(
                entry.raw, entry.file, entry.line, None)
            entry.evaluated = True
    drivers = flattener.resolve()
    flat = FlatGraph(top, flattener.blocks, drivers, flattener.workspace, base_rate,
                     sorted(flattener.specs), flattener.instance_ports())
    _conditionals(flat, flattener.conditionals)
    return flat


def _conditionals(flat: FlatGraph, specs: dict[str, cond.CondSpec]) -> None:
    """Members, rate sources and ordering of the conditional instances (COND-1, -11)."""
    flat.conditionals = specs
    for path, spec in specs.items():
        prefix = path + "/"
        members = [p for p in flat.blocks if p.startswith(prefix) and p != spec.control_path]
        flat.members[path] = members
        control = spec.control_path
        source = flat.drivers[(control, "u")]
        kind = _port(flat.blocks[source.path].block.output_ports(), source.port).kind
        if kind not in ("scalar", "any"):
            raise GraphError(f"the {spec.kind} signal of '{path.rsplit('/', 1)[-1]}', "
                             f"'{source.path}.{source.port}', carries {kind} signals",
                             file=source.where.file, line=source.where.line, path=path,
                             hint="a control signal is a scalar: Selector the element "
                                  "you mean, or compare (RelationalOperator) first")
        for member in members:
            flat.order_edges.append((control, member, spec.where))
        if spec.kind == "trigger":
            for member in members:
                fb = flat.blocks[member]
                if fb.rate_decl == sampletime.CONSTANT and not cond.is_control(fb.block):
                    continue
                if fb.rate_decl != sampletime.INHERIT:
                    declared = fb.rate_where if fb.rate_where is not fb.where else None
                    raise GraphError(
                        f"{fb.block.type_name} in triggered subsystem '{path}' has its own "
                        f"rate ({fb.rate_decl})", file=(declared or fb.where).file,
                        line=(declared or fb.where).line, path=member,
                        hint="a block of a triggered subsystem runs only at trigger events: "
                             "give it 'rate: inherit' (or constant)")
                flat.rate_sources[member] = [control]
