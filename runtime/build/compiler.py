"""Compile a graph file into a Model: rates, transitions, loops, execution order, slots.

    flatten (subsystems, workspace, block instances, connections)
    -> propagate sample times -> check or insert rate transitions
    -> base tick (exact GCD) -> per-block schedule (which task, which hits)
    -> feedthrough graph (networkx) -> algebraic loops -> execution order -> signal slots
"""
from __future__ import annotations

import contextlib
import gc
import heapq
from fractions import Fraction
from collections.abc import Iterator
from typing import Any

import networkx as nx

from ..api import sampletime
from ..api.errors import GraphError
from . import conditional as cond
from .flatten import FlatGraph, flatten
from .model import CompiledBlock, Model, SignalInfo
from .rates import check_transitions, propagate
from ..api.sampletime import CONSTANT, TickRate


def compile_file(path: str, sets: dict[str, Any] | None = None,
                 target: str | None = None) -> Model:
    """Compile a graph file. `sets` overrides parameters ('block.param' or workspace names)
    before anything is built, so structural parameters can be set too; `target` is a
    target profile (runtime/target.py) binding blocks to hardware."""
    with _collector_paused():
        flat = flatten(path, sets, target)
        return compile_flat(flat)


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """A compile makes many long-lived objects and few cycles: the cyclic collector would
    walk them all again and again (a third of the time at 100,000 blocks)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def compile_flat(flat: FlatGraph) -> Model:
    with _collector_paused():
        return _compile_flat(flat)


def _compile_flat(flat: FlatGraph) -> Model:
    rates = propagate(flat)
    inserted = check_transitions(flat, rates)
    periodic = sorted({r for r in rates.values() if r != CONSTANT},
                      key=lambda r: (r.period, r.offset))
    if not periodic and flat.base_rate is not None:
        periodic = [flat.base_rate]  # all constant: ticks still pass (and tuning applies)
    if not periodic:
        raise GraphError("every block is constant, so there is nothing to run",
                         file=flat.top.file, line=1,
                         hint="give a block a period with 'rate:', or a top-level 'rate:'")
    tick = sampletime.base_tick(periodic)
    tick_rates = {}
    for rate in periodic:
        try:
            tick_rates[rate] = sampletime.in_ticks(rate, tick)
        except GraphError as exc:  # point at a block that uses the rate
            fb = next(fb for p, fb in flat.blocks.items() if rates[p] == rate)
            raise exc.located(fb.rate_where.file, fb.rate_where.line, fb.path) from None
    tasks = sorted(set(tick_rates.values()), key=lambda t: (t.period, t.offset))

    connected: dict[str, set[str]] = {}  # block path -> its connected inputs (one pass)
    for (bp, port) in flat.drivers:
        connected.setdefault(bp, set()).add(port)
    blocks: dict[str, CompiledBlock] = {}
    for index, (path, fb) in enumerate(flat.blocks.items()):
        rate = rates[path]
        block = fb.block
        block.rate = rate
        block.Ts = 0.0 if rate == CONSTANT else float(rate.period)
        block.connected = frozenset(connected.get(path, ()))
        out_rate = None if rate == CONSTANT else tick_rates[rate]
        cb = CompiledBlock(path=path, block=block, where=fb.where, rate=rate, index=index,
                           inserted=fb.inserted, param_sources=fb.param_sources,
                           param_deps=fb.param_deps, tick_rate=out_rate)
        if block.overrides("configure_rates"):
            driver = flat.drivers[(path, "in")]
            in_rate = rates[driver.path]
            block.input_rates = {"in": in_rate}
            try:
                plan = block.configure_rates(
                    None if in_rate == CONSTANT else tick_rates[in_rate], out_rate)
            except GraphError as exc:
                raise exc.located(fb.where.file, fb.where.line, path) from None
            cb.output_hit, cb.output_task = plan["output"]
            if plan["update"] is not None:
                cb.update_hit, cb.update_task = plan["update"]
            cb.transition_mode = plan["mode"]
        elif out_rate is not None:
            cb.output_hit = cb.output_task = out_rate
            if block.has_update():
                cb.update_hit = cb.update_task = out_rate
        try:
            block.configure()
        except GraphError as exc:
            raise exc.located(fb.where.file, fb.where.line, path) from None
        blocks[path] = cb

    cond.check_rates(flat, blocks, rates)
    order = _execution_order(flat, blocks)
    signals, slot_of = _allocate_slots(flat, blocks, order)
    conditionals = cond.compile_conditionals(flat, blocks, signals, slot_of)
    return Model(name=flat.top.name, file=flat.top.file, description=flat.top.description,
                 base_period=tick, tasks=tasks, blocks=[blocks[p] for p in order],
                 signals=signals, slot_of=slot_of, workspace=flat.workspace,
                 inserted_transitions=inserted, files=flat.files, threads=flat.top.threads,
                 stop_time=flat.top.stop_time,
                 instance_ports=flat.instance_ports, conditionals=conditionals)


def _feedthrough_graph(flat: FlatGraph, blocks: dict[str, CompiledBlock]) -> nx.DiGraph:
    graph = nx.DiGraph()
    for path, cb in blocks.items():
        graph.add_node(path, index=cb.index)
    for (path, port), src in flat.drivers.items():
        feeds = blocks[path].block.feedthrough()
        if feeds.get(port, True):
            graph.add_edge(src.path, path, ports=(src.port, port), where=src.where)
    for src_path, path, where in flat.order_edges:  # a control block before its blocks
        if not graph.has_edge(src_path, path):
            graph.add_edge(src_path, path, ports=("(runs)", "(control)"), where=where)
    return graph


def _execution_order(flat: FlatGraph, blocks: dict[str, CompiledBlock]) -> list[str]:
    """Feedthrough order, ties by declaration order (networkx's lexicographical
    topological sort, done here in one linear pass); networkx finds the loop if any."""
    readers: dict[str, set[str]] = {}
    for (path, port), src in flat.drivers.items():
        if blocks[path].block.feedthrough().get(port, True):
            readers.setdefault(src.path, set()).add(path)
    for src_path, path, _ in flat.order_edges:  # COND-1: the control runs first
        readers.setdefault(src_path, set()).add(path)
    waiting = dict.fromkeys(blocks, 0)
    for targets in readers.values():
        for path in targets:
            waiting[path] += 1
    ready = [(cb.index, path) for path, cb in blocks.items() if waiting[path] == 0]
    heapq.heapify(ready)
    order: list[str] = []
    while ready:
        _, path = heapq.heappop(ready)
        order.append(path)
        for reader in readers.get(path, ()):
            waiting[reader] -= 1
            if waiting[reader] == 0:
                heapq.heappush(ready, (blocks[reader].index, reader))
    if len(order) == len(blocks):
        return order
    graph = _feedthrough_graph(flat, blocks)
    loops = [c for c in nx.strongly_connected_components(graph)
             if len(c) > 1 or graph.has_edge(next(iter(c)), next(iter(c)))]
    if loops:
        component = min(loops, key=lambda c: min(blocks[p].index for p in c))
        raise _algebraic_loop(graph.subgraph(component), blocks)
    return list(nx.lexicographical_topological_sort(graph, key=lambda p: blocks[p].index))


def _algebraic_loop(sub: nx.DiGraph, blocks: dict[str, CompiledBlock]) -> GraphError:
    start = min(sub.nodes, key=lambda p: blocks[p].index)
    cycle = nx.find_cycle(sub, source=start)
    steps = []
    for src, dst in cycle:
        out_port, in_port = sub.edges[src, dst]["ports"]
        steps.append(f"{src}.{out_port} -> {dst}.{in_port}")
    names = " -> ".join([cycle[0][0]] + [dst for _, dst in cycle])
    first = blocks[start]
    src, dst = cycle[-1]
    return GraphError(
        f"algebraic loop: {names} (links {'; '.join(steps)})",
        file=first.where.file, line=sub.edges[src, dst]["where"].line, path=start,
        hint="every block on it feeds its input straight through to its output; put a "
             f"UnitDelay on one of its links, for example between {src} and {dst}")


def _allocate_slots(flat: FlatGraph, blocks: dict[str, CompiledBlock],
                    order: list[str]) -> tuple[list[SignalInfo], dict[str, int]]:
    signals: list[SignalInfo] = []
    slot_of: dict[str, int] = {}
    for path in order:
        cb = blocks[path]
        slots = []
        for port in cb.block.output_ports():
            name = f"{path}.{port.name}"
            slot_of[name] = len(signals)
            slots.append(len(signals))
            signals.append(SignalInfo(name, port.kind, cb.rate, port.initial, path))
        cb.out_slots = tuple(slots)
    for path in order:
        cb = blocks[path]
        slots = []
        for port in cb.block.input_ports():
            src = flat.drivers.get((path, port.name))
            if src is None:  # an unconnected optional input reads a slot of its default
                slots.append(len(signals))
                signals.append(SignalInfo(f"{path}.{port.name}(unconnected)", port.kind,
                                          CONSTANT, port.default, path, internal=True))
            else:
                slots.append(slot_of[f"{src.path}.{src.port}"])
        cb.in_slots = tuple(slots)
    return signals, slot_of


__all__ = ["Fraction", "TickRate", "compile_file", "compile_flat"]
