"""Automatic placement of a graph's blocks: layered, left to right (networkx).

Feedback links (those that go back against a depth-first order) are set aside so the
rest is acyclic; each block's layer is its longest path from a source; blocks within a
layer are ordered by the mean row of the blocks that feed them (barycentre sweeps), which
keeps most links short and uncrossed. Positions the user moved (the file's `layout:`) are
kept as they are; only the others are placed.
"""
from __future__ import annotations

import networkx as nx

COLUMN = 200  # px from one layer to the next (a block is 160 wide)
ROW = 120  # px between blocks of a layer
MARGIN = 30
SWEEPS = 4


def _acyclic(graph: nx.DiGraph) -> nx.DiGraph:
    order = list(reversed(list(nx.dfs_postorder_nodes(graph))))
    rank = {node: i for i, node in enumerate(order)}
    dag = nx.DiGraph()
    dag.add_nodes_from(graph.nodes)
    dag.add_edges_from((u, v) for u, v in graph.edges if rank[u] < rank[v])
    return dag


def layers(names: list[str], links: list[tuple[str, str]]) -> list[list[str]]:
    """The blocks in layers (each ordered top to bottom)."""
    graph = nx.DiGraph()
    graph.add_nodes_from(names)
    graph.add_edges_from((u, v) for u, v in links if u in graph and v in graph and u != v)
    dag = _acyclic(graph)
    depth: dict[str, int] = {}
    for node in nx.topological_sort(dag):
        depth[node] = max((depth[p] + 1 for p in dag.predecessors(node)), default=0)
    columns: list[list[str]] = [[] for _ in range(max(depth.values(), default=-1) + 1)]
    for node in names:  # file order first
        columns[depth[node]].append(node)
    for sweep in range(SWEEPS):
        forward = sweep % 2 == 0
        sequence = range(1, len(columns)) if forward else range(len(columns) - 2, -1, -1)
        for i in sequence:
            neighbour = columns[i - 1] if forward else columns[i + 1]
            row = {n: k for k, n in enumerate(neighbour)}
            linked = dag.predecessors if forward else dag.successors

            here = {n: k for k, n in enumerate(columns[i])}

            def centre(node: str, row=row, linked=linked, here=here) -> float:
                rows = [row[m] for m in linked(node) if m in row]
                return sum(rows) / len(rows) if rows else float(here[node])

            columns[i].sort(key=centre)
    return columns


def place(view: dict) -> dict[str, list[int]]:
    """Positions [x, y] for the view's blocks that have none in its `layout:`. A link into
    an input that is not fed through (a UnitDelay's) closes a loop: it is set aside
    first, so the loop reads from the delay onwards, left to right."""
    names = [b["name"] for b in view["blocks"]]
    delayed = {f"{b['name']}.{p['name']}" for b in view["blocks"] for p in b["inputs"]
               if p.get("feedthrough") is False}
    links = [(s.split(".")[0], d.split(".")[0]) for s, d in view["links"]
             if d not in delayed]
    kept = view.get("positions") or {}
    placed = {}
    for x, column in enumerate(layers(names, links)):
        for y, name in enumerate(column):
            if name not in kept:
                placed[name] = [MARGIN + x * COLUMN, MARGIN + y * ROW]
    return placed
