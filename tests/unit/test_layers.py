"""The source tree's layers, read from the import statements (every one, also those
inside functions): each layer imports only itself and the layers below it, and no
module imports itself through others (no import cycle).

    api  <  build  <  run, codegen  <  tuning  <  editor  <  app;   blocks import api only

The expected edges are the rule above, written by hand; the actual ones come from the
AST of each file, so a late import cannot hide a dependency."""
import ast
import os

import networkx as nx
import pytest

from tests.paths import REPO

TOP_LEVEL = {"blocks": "servolink.blocks", "runtime": "servolink.runtime",
             "codegen": "servolink.codegen"}

# layer -> the layers it may import (besides itself)
MAY_IMPORT = {
    "api": set(),
    "build": {"api"},
    "run": {"api", "build"},
    "codegen": {"api", "build"},
    "tuning": {"api", "build", "run"},
    "editor": {"api", "build", "run", "tuning"},
    "app": {"api", "build", "run", "codegen", "tuning", "editor", "blocks"},
    "blocks": {"api"},
    "runtime": set(),  # runtime/__init__.py
}


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "servolink" or len(parts) < 2:
        return None
    if parts[1] in ("blocks", "codegen"):
        return parts[1]
    if parts[1] == "runtime":
        return parts[2] if len(parts) > 2 else "runtime"
    return None


def modules():
    """{module name: path} for every source file of the three top-level folders."""
    found = {}
    for folder, package in TOP_LEVEL.items():
        for root, _dirs, files in os.walk(os.path.join(REPO, folder)):
            for name in files:
                if not name.endswith(".py"):
                    continue
                rel = os.path.relpath(os.path.join(root, name), os.path.join(REPO, folder))
                parts = rel[:-3].split(os.sep)
                if parts[-1] == "__init__":
                    parts = parts[:-1]
                found[".".join([package] + parts)] = os.path.join(root, name)
    return found


def imports(module: str, path: str, known: set[str]) -> set[str]:
    """The servolink modules `module` imports (a `from package import name` of a
    submodule counts as importing the submodule)."""
    is_package = path.endswith("__init__.py")
    with open(path) as handle:
        tree = ast.parse(handle.read(), path)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base if is_package else base[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.add(sub if sub in known else target)
    return {name for name in found if name.startswith("servolink.")}


@pytest.fixture(scope="module")
def graph():
    found = modules()
    g = nx.DiGraph()
    for module, path in found.items():
        g.add_node(module)
        for target in imports(module, path, set(found)):
            g.add_edge(module, target)
    return g


def test_the_tree_is_read(graph):
    # a few edges known by hand, so the reader cannot pass by reading nothing
    assert ("servolink.runtime.build.compiler", "servolink.runtime.build.flatten") in graph.edges
    assert ("servolink.blocks.discrete.gain", "servolink.runtime.api.block") in graph.edges
    assert ("servolink.runtime.app.cli", "servolink.runtime.build.compiler") in graph.edges
    assert len(graph) > 100


def test_no_layer_imports_a_higher_one(graph):
    wrong = []
    for source, target in graph.edges:
        here, there = layer_of(source), layer_of(target)
        if here is None or there is None or here == there:
            continue
        if there not in MAY_IMPORT[here]:
            wrong.append(f"{source} ({here}) imports {target} ({there})")
    assert wrong == []


def test_no_import_cycle(graph):
    cycles = list(nx.simple_cycles(graph))
    assert cycles == []
