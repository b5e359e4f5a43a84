"""Studies: parameter sweeps and Monte Carlo runs of one graph (docs/sweeps.md).

A sweep file (YAML, beside a graph) names the parameters to vary (grids of values,
ranges and log ranges, crossed or zipped; random draws from distributions with a seed),
the repeats per point, the run length, the metrics each run yields (computed here from
the recorded signals) and what to keep. `servolink sweep SWEEP.yaml` runs every run
through a `concurrent.futures` executor, a local process pool or a Dask cluster, and
writes one row per run (Parquet and CSV).

The format has one declaration, SCHEMA below (a JSON Schema, draft 2020-12): `servolink
sweep --schema` prints it, and `load_sweep` checks a file against it with our own walker,
which knows the file and line of every key (runtime/build/yamldoc.py), so a mistake is
reported as `file:line: key: what is wrong; what is accepted`.

Reproducibility: run i's seed is SeedSequence(seed, spawn_key=(1, i)) (the i-th child of
the second child of SeedSequence(seed)), its first 32-bit word; the random parameters are
drawn from default_rng(SeedSequence(seed, spawn_key=(0,))), in the order the file lists
them. Every row holds its parameters and its seed, so one run can be redone alone.

Per worker (a pool process or a Dask worker), the graph is compiled once per value of its
structural parameters; tunable parameters are changed per run through Simulator.stage
(the one change path, runtime/build/changes.py), applied before the first tick.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import functools
import hashlib
import io
import json
import math
import os
import signal
import socket
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..api.errors import GraphError, suggest
from ..api.expression import ExpressionError, parse
from ..build import yamldoc
from ..build.yamldoc import Map, Seq
from ..build.changes import plain_value

FORMAT_VERSION = 1
INSTALL = "pip install -e '.[sweep]' (in a checkout of this repository)"
RESULTS = "results"  # results.parquet, results.csv
META = "sweep.json"  # the fingerprint and environment of the results in a folder
NONDETERMINISTIC = ("seconds", "worker")  # columns that differ between executors
FIXED_COLUMNS = ("run", "point", "repeat", "seed")
TAIL_COLUMNS = ("status", "error", "seconds", "worker")

# -- the declaration --------------------------------------------------------------------


def _doc(schema: dict, text: str) -> dict:
    return {**schema, "description": text}


NUMBER = {"type": "number"}
SIGNAL = _doc({"type": "string", "pattern": r"^[^.\s]+\.[^.\s]+$"},
              "a signal 'block.port' of the graph")
PAIR = _doc({"type": "array", "items": NUMBER, "minItems": 2, "maxItems": 2},
            "two numbers [a, b]")
WINDOW = _doc({"type": "array", "items": {"type": ["number", "null"]}, "minItems": 2,
               "maxItems": 2}, "[t0, t1] in seconds (null: from the start / to the end)")
INDEX = _doc({"type": "integer", "minimum": 0},
             "an element of a vector or array signal (from 0, in row-major order; NaN in a "
             "sample that has fewer elements)")
SCALAR_OR_LIST = {"type": ["number", "string", "boolean", "array"]}

GRID_SPEC = _doc({"oneOf": [
    {"type": "object", "required": ["values"], "additionalProperties": False,
     "properties": {"values": _doc({"type": "array", "minItems": 1, "items": SCALAR_OR_LIST},
                                   "a list of the values, in order")}},
    {"type": "object", "required": ["range"], "additionalProperties": False,
     "properties": {"range": _doc(PAIR, "[start, stop], both included"),
                    "num": _doc({"type": "integer", "minimum": 1},
                                "how many values, evenly spaced"),
                    "step": _doc({"type": "number", "exclusiveMinimum": 0},
                                 "the spacing (stop included when on the step)")},
     "oneOf": [{"required": ["num"]}, {"required": ["step"]}]},
    {"type": "object", "required": ["log_range"], "additionalProperties": False,
     "properties": {"log_range": _doc({**PAIR, "items": {"type": "number",
                                                         "exclusiveMinimum": 0}},
                                      "[start, stop], both > 0 and included"),
                    "num": _doc({"type": "integer", "minimum": 1},
                                "how many values, evenly spaced in log")},
     "required_also": ["num"]},
]}, "{values: [...]}, {range: [a, b], num: N} or {range: [a, b], step: S}, or "
    "{log_range: [a, b], num: N}")
for _variant in GRID_SPEC["oneOf"]:
    if _variant.pop("required_also", None):
        _variant["required"] = _variant["required"] + ["num"]

RANDOM_SPEC = _doc({"oneOf": [
    {"type": "object", "required": ["uniform"], "additionalProperties": False,
     "properties": {"uniform": _doc(PAIR, "[low, high)")}},
    {"type": "object", "required": ["normal"], "additionalProperties": False,
     "properties": {"normal": _doc(PAIR, "[mean, standard deviation]")}},
    {"type": "object", "required": ["lognormal"], "additionalProperties": False,
     "properties": {"lognormal": _doc(PAIR, "[mean, sigma] of the logarithm")}},
    {"type": "object", "required": ["integers"], "additionalProperties": False,
     "properties": {"integers": _doc({"type": "array", "items": {"type": "integer"},
                                      "minItems": 2, "maxItems": 2},
                                     "[low, high], both included")}},
    {"type": "object", "required": ["choice"], "additionalProperties": False,
     "properties": {"choice": _doc({"type": "array", "minItems": 1, "items": SCALAR_OR_LIST},
                                   "values drawn with equal probability")}},
]}, "{uniform: [low, high]}, {normal: [mean, std]}, {lognormal: [mean, sigma]}, "
    "{integers: [low, high]} or {choice: [...]}")


def _metric(kind: str, doc: str, value: dict, **extra: dict) -> dict:
    props = {kind: _doc(value, doc), "window": WINDOW, "index": INDEX,
             "skip_nan": _doc({"type": "boolean"}, "leave NaN samples out (default false)"),
             **extra}
    return {"type": "object", "required": [kind] + [k for k, v in extra.items()
                                                     if v.get("required_key")],
            "additionalProperties": False,
            "properties": {k: {a: b for a, b in v.items() if a != "required_key"}
                           for k, v in props.items()}}


def _req(schema: dict) -> dict:
    return {**schema, "required_key": True}


NUMBER_OR_SIGNAL = _doc({"type": ["number", "string"]}, "a number or a signal 'block.port'")
METRIC_KINDS = ("final", "mean", "max", "min", "rms", "overshoot", "settling_time", "error",
                "count", "expr")
METRIC_SPEC = _doc({"oneOf": [
    _metric("final", "the signal's last value in the window", SIGNAL),
    _metric("mean", "the signal's mean over the window", SIGNAL),
    _metric("max", "the signal's largest value in the window", SIGNAL),
    _metric("min", "the signal's smallest value in the window", SIGNAL),
    _metric("rms", "the signal's root mean square over the window", SIGNAL),
    _metric("overshoot", "percent by which the signal passes target, of |target - initial|",
            SIGNAL, target=_req(_doc(NUMBER, "the value the signal is to reach")),
            initial=_doc(NUMBER, "where it starts (default 0)")),
    _metric("settling_time", "seconds from `from` until the signal stays within target "
                             "+- band to the window's end (NaN if it never does)", SIGNAL,
            target=_req(_doc(NUMBER, "the final value")),
            band=_req(_doc({"type": "number", "exclusiveMinimum": 0},
                           "the half-width of the band, in the signal's units")),
            **{"from": _doc(NUMBER, "the time counted from (default: the window's start)")}),
    _metric("error", "the signal minus `against`, summarised by `measure`", SIGNAL,
            against=_req(NUMBER_OR_SIGNAL),
            measure=_doc({"enum": ["rms", "mean", "mean_abs", "max_abs", "final"]},
                         "rms (default), mean, mean_abs, max_abs or final")),
    _metric("count", "ticks in the window where the condition (the expression language) "
                     "holds; its names are given by `signals`",
            _doc({"type": "string"}, "a condition such as 'abs(y - 1) > 0.02'"),
            signals=_req(_doc({"type": "object", "additionalProperties": SIGNAL,
                               "minProperties": 1,
                               "propertyNames": {"pattern": r"^[A-Za-z_][A-Za-z0-9_]*$"}},
                              "{name: 'block.port'}: the names the condition reads"))),
    {"type": "object", "required": ["expr"], "additionalProperties": False,
     "properties": {"expr": _doc({"type": "string"}, "an expression over the metrics "
                                                     "defined above it")}},
]}, "{KIND: 'block.port', window: [t0, t1], ...} (docs/sweeps.md, Metrics)")

KEEP_SPEC = _doc({"anyOf": [
    {"enum": ["metrics"]},
    {"type": "object", "required": ["signals"], "additionalProperties": False,
     "properties": {"signals": _doc({"type": "array", "items": SIGNAL, "minItems": 1},
                                    "signals written per run to signals/run_NNNNNN.npz")}}]},
    "metrics (only the table), or {signals: [block.port, ...]} (also those signals per run)")

SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "servolink sweep", "type": "object", "additionalProperties": False,
    "required": ["sweep", "graph", "metrics"],
    "oneOf": [{"required": ["duration"]}, {"required": ["steps"]}],
    "properties": {
        "sweep": _doc({"const": FORMAT_VERSION}, f"the format version, {FORMAT_VERSION}"),
        "description": _doc({"type": "string"}, "text"),
        "graph": _doc({"type": "string"}, "the graph file, relative to the sweep file"),
        "seed": _doc({"type": "integer", "minimum": 0}, "the sweep's seed (default 0)"),
        "duration": _doc({"type": "number", "minimum": 0},
                         "simulated seconds per run (end time included)"),
        "steps": _doc({"type": "integer", "minimum": 1}, "base ticks per run"),
        "repeats": _doc({"type": "integer", "minimum": 1},
                        "runs per point, each with its own seed (default 1)"),
        "set": _doc({"type": "object"}, "{name: value} set on every run before the build"),
        "grid": _doc({"type": "object", "additionalProperties": GRID_SPEC},
                     "{parameter: values}: 'block.param' or a workspace name"),
        "combine": _doc({"enum": ["cross", "zip"]},
                        "cross (every combination; default) or zip (element by element)"),
        "random": _doc({"type": "object", "additionalProperties": False,
                        "required": ["samples", "parameters"],
                        "properties": {
                            "samples": _doc({"type": "integer", "minimum": 1},
                                            "draws, each crossed with every grid point"),
                            "parameters": _doc({"type": "object", "minProperties": 1,
                                                "additionalProperties": RANDOM_SPEC},
                                               "{parameter: distribution}")}},
                       "{samples: N, parameters: {name: distribution}}"),
        "seed_parameters": _doc({"type": "array", "items": {"type": "string"}},
                                "parameters that receive each run's seed (default: the "
                                "workspace parameter `seed` when the graph has one)"),
        "metrics": _doc({"type": "object", "minProperties": 1, "additionalProperties":
                         METRIC_SPEC,
                         "propertyNames": {"pattern": r"^[A-Za-z_][A-Za-z0-9_]*$"}},
                        "{name: metric}; a name is a word (letters, digits, _)"),
        "keep": KEEP_SPEC,
        "output": _doc({"type": "string"},
                       "the results folder, relative to the working folder (default "
                       "out/sweeps/NAME, NAME the sweep file's name)"),
    },
}


def json_schema() -> dict:
    """The sweep file's JSON Schema (a copy of SCHEMA)."""
    return json.loads(json.dumps(SCHEMA))


# -- checking a file against the declaration ---------------------------------------------


def _kind_of(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    if isinstance(value, dict):
        return "object"
    return type(value).__name__


def _is(value: Any, kind: str) -> bool:
    actual = _kind_of(value)
    return actual == kind or (kind == "number" and actual == "integer") or \
        (kind == "integer" and actual == "number" and float(value).is_integer())


class _Checker:
    """Checks data read by yamldoc against SCHEMA; errors name file, line and key."""

    def __init__(self, file: str):
        self.file = file

    def fail(self, path: str, line: int, message: str, schema: dict | None = None,
             hint: str | None = None) -> GraphError:
        hint = hint or (schema or {}).get("description")
        return GraphError(message, file=self.file, line=line, path=path or None,
                          hint=f"expected {hint}" if hint and not hint.startswith(
                              ("expected", "did you", "give", "exactly")) else hint)

    def check(self, value: Any, schema: dict, path: str, line: int) -> None:
        if "oneOf" in schema:
            self._one_of(value, schema, path, line)
        if "anyOf" in schema:
            if not any(self._ok(value, s, path, line) for s in schema["anyOf"]):
                raise self.fail(path, line, f"{_shown(value)} is not accepted here", schema)
        if "const" in schema and value != schema["const"]:
            raise self.fail(path, line, f"{_shown(value)} is not accepted", schema)
        if "enum" in schema and value not in schema["enum"]:
            raise self.fail(path, line, f"{_shown(value)} is not one of "
                            + ", ".join(map(str, schema["enum"])), schema)
        kinds = schema.get("type")
        if kinds is not None:
            kinds = [kinds] if isinstance(kinds, str) else kinds
            if not any(_is(value, k) for k in kinds):
                what = " or ".join("a list" if k == "array" else "a mapping" if k == "object"
                                   else "null" if k == "null" else f"a {k}" for k in kinds)
                raise self.fail(path, line, f"{_shown(value)} is not {what}", schema)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if "minimum" in schema and value < schema["minimum"]:
                raise self.fail(path, line, f"{value} is below {schema['minimum']}", schema)
            if "exclusiveMinimum" in schema and value <= schema["exclusiveMinimum"]:
                raise self.fail(path, line, f"{value} is not above "
                                f"{schema['exclusiveMinimum']}", schema)
        if isinstance(value, str) and "pattern" in schema:
            import re
            if not re.search(schema["pattern"], value):
                raise self.fail(path, line, f"{_shown(value)} is not accepted", schema)
        if isinstance(value, list):
            self._array(value, schema, path, line)
        if isinstance(value, dict):
            self._object(value, schema, path, line)

    def _ok(self, value: Any, schema: dict, path: str, line: int) -> bool:
        try:
            self.check(value, schema, path, line)
            return True
        except GraphError:
            return False

    def _one_of(self, value: Any, schema: dict, path: str, line: int) -> None:
        """A discriminated oneOf: each variant names its key first in `required`."""
        variants = schema["oneOf"]
        keys = [v["required"][0] for v in variants]
        if not isinstance(value, dict):
            if "type" in schema or all(v.get("type") == "object" for v in variants):
                raise self.fail(path, line, f"{_shown(value)} is not a mapping", schema)
            return
        present = [v for v, k in zip(variants, keys) if k in value]
        if len(present) != 1:
            given = [k for k in keys if k in value]
            what = "none of" if not given else "more than one of"
            raise self.fail(path, line, f"{what} {', '.join(dict.fromkeys(keys))} "
                            + ("given" if not given else f"given ({', '.join(given)})"),
                            hint=f"exactly one of {', '.join(dict.fromkeys(keys))}"
                            + (f": {schema['description']}" if "description" in schema
                               else ""))
        self.check(value, present[0], path, line)

    def _array(self, value: list, schema: dict, path: str, line: int) -> None:
        if len(value) < schema.get("minItems", 0):
            raise self.fail(path, line, f"the list has {len(value)} items, fewer than "
                            f"{schema['minItems']}", schema)
        if len(value) > schema.get("maxItems", math.inf):
            raise self.fail(path, line, f"the list has {len(value)} items, more than "
                            f"{schema['maxItems']}", schema)
        items = schema.get("items")
        if items:
            for i, item in enumerate(value):
                item_line = value.line_of(i) if isinstance(value, Seq) else line
                self.check(item, items, f"{path}[{i}]", item_line)

    def _object(self, value: dict, schema: dict, path: str, line: int) -> None:
        props = schema.get("properties", {})
        extra = schema.get("additionalProperties", True)
        names = schema.get("propertyNames")

        def key_line(key: Any) -> int:
            return value.line_of(key) if isinstance(value, Map) else line

        def value_line(key: Any) -> int:
            return value.value_line(key) if isinstance(value, Map) else line

        for key in value:
            sub = f"{path}.{key}" if path else str(key)
            if names and not self._ok(key, names, sub, key_line(key)):
                raise self.fail(sub, key_line(key), f"'{key}' is not a name",
                                hint="a name is letters, digits and _, not starting with "
                                     "a digit")
            if key in props:
                self.check(value[key], props[key], sub, value_line(key))
            elif extra is False:
                raise self.fail(sub, key_line(key), f"unknown key '{key}'",
                                hint=suggest(str(key), props, "one of the keys"))
            elif isinstance(extra, dict):
                self.check(value[key], extra, sub, value_line(key))
        for key in schema.get("required", []):
            if key not in value and "properties" in schema:
                what = props.get(key, {}).get("description")
                raise self.fail(path, line, f"'{key}' is missing",
                                hint=f"give '{key}': {what}" if what else f"give '{key}'")
        if len(value) < schema.get("minProperties", 0):
            raise self.fail(path, line, "the mapping is empty", schema)


def _shown(value: Any) -> str:
    text = json.dumps(plain_value(value)) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


# -- the sweep, expanded --------------------------------------------------------------


@dataclass(frozen=True)
class Metric:
    name: str
    kind: str
    source: Any  # the signal, the condition or the expression text
    options: tuple[tuple[str, Any], ...] = ()

    def option(self, key: str, default: Any = None) -> Any:
        return dict(self.options).get(key, default)

    def signals(self) -> list[str]:
        if self.kind == "expr":
            return []
        if self.kind == "count":
            return list(self.option("signals").values())
        found = [self.source]
        against = self.option("against")
        if isinstance(against, str):
            found.append(against)
        return found


@dataclass(frozen=True)
class Study:
    """What every worker needs (pickled with each run): the graph, how long, what to
    record and compute, which parameters are tunable, and what the parent checked."""

    graph: str  # absolute path
    graph_relative: str  # relative to the parent's working folder (for remote workers)
    sets: tuple[tuple[str, Any], ...]
    steps: int | None
    duration: float | None
    metrics: tuple[Metric, ...]
    log: tuple[str, ...]
    keep: tuple[str, ...]
    tunable: frozenset[str]
    files: tuple[tuple[str, str], ...]  # (path relative to the graph's folder, sha256)
    environment: tuple[tuple[str, str], ...]
    fingerprint: str


@dataclass(frozen=True)
class Run:
    run: int
    point: int
    repeat: int
    seed: int
    params: tuple[tuple[str, Any], ...]


@dataclass
class Sweep:
    file: str
    name: str
    study: Study
    runs: list[Run]
    parameters: list[str]  # the varied ones, in order (the table's parameter columns)
    metric_names: list[str]
    output: str
    seed_parameters: list[str]

    @property
    def columns(self) -> list[str]:
        return [*FIXED_COLUMNS, *self.parameters, *self.metric_names, *TAIL_COLUMNS]


def environment() -> dict[str, str]:
    """What must match on every machine of a sweep (docs/sweeps.md): servolink's version
    and a digest of its source (runtime/ and blocks/: the same commit, no local edits),
    numpy's version and Python's major.minor."""
    from importlib import metadata

    try:
        version = metadata.version("servolink")
    except metadata.PackageNotFoundError:  # pragma: no cover - a source tree on sys.path
        version = "unknown"
    return {"servolink": version, "servolink source": source_digest(),
            "numpy": np.__version__, "python": ".".join(map(str, sys.version_info[:2]))}


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 (first 16 hex digits) of servolink's runtime and blocks sources: every .py
    file's path and bytes, in sorted order. Computed once per process."""
    import servolink.blocks

    runtime = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # runtime/
    digest = hashlib.sha256()
    for root in (runtime, os.path.dirname(os.path.abspath(servolink.blocks.__file__))):
        found = []
        for folder, dirs, files in os.walk(root):
            dirs[:] = [d for d in dirs if not d.startswith((".", "__"))]
            found += [os.path.join(folder, f) for f in files if f.endswith(".py")]
        for path in sorted(found):
            digest.update(os.path.relpath(path, root).encode() + b"\0")
            with open(path, "rb") as handle:
                digest.update(handle.read() + b"\0")
    return digest.hexdigest()[:16]


def _file_hashes(files: Iterable[str], root: str) -> tuple[tuple[str, str], ...]:
    found = []
    for path in dict.fromkeys(files):
        with open(path, "rb") as handle:
            digest = hashlib.sha256(handle.read()).hexdigest()
        found.append((os.path.relpath(os.path.abspath(path), root), digest))
    return tuple(found)


def _grid_values(name: str, spec: Map, checker: _Checker, path: str) -> list[Any]:
    if "values" in spec:
        return [plain_value(v) for v in spec["values"]]
    if "range" in spec:
        a, b = spec["range"]
        if "num" in spec:
            values = np.linspace(a, b, int(spec["num"])).tolist()
        else:
            step = spec["step"]
            count = math.floor((b - a) / step + 1e-9) + 1
            if count < 1:
                raise checker.fail(f"{path}.range", spec.line_of("range"),
                                   f"no value from {a} to {b}", hint="start <= stop")
            values = [a + i * step for i in range(count)]
            if all(isinstance(v, int) and not isinstance(v, bool) for v in (a, b, step)):
                return [int(v) for v in values]
        return [float(v) for v in values]
    a, b = spec["log_range"]
    return [float(v) for v in np.geomspace(a, b, int(spec["num"]))]


def _draw(rng: np.random.Generator, spec: Map, n: int) -> list[Any]:
    if "uniform" in spec:
        return rng.uniform(*spec["uniform"], size=n).tolist()
    if "normal" in spec:
        return rng.normal(*spec["normal"], size=n).tolist()
    if "lognormal" in spec:
        return rng.lognormal(*spec["lognormal"], size=n).tolist()
    if "integers" in spec:
        lo, hi = spec["integers"]
        return [int(v) for v in rng.integers(lo, hi, size=n, endpoint=True)]
    choices = [plain_value(v) for v in spec["choice"]]
    return [choices[int(i)] for i in rng.integers(0, len(choices), size=n)]


def run_seed(seed: int, run: int) -> int:
    """Run `run`'s seed: the first 32-bit word of SeedSequence(seed, spawn_key=(1, run))."""
    return int(np.random.SeedSequence(seed, spawn_key=(1, run)).generate_state(1)[0])


def load_sweep(path: str, output: str | None = None) -> Sweep:
    """Read, check and expand a sweep file; the graph is compiled once to check names."""
    from ..build.compiler import compile_file

    data = yamldoc.load_file(path)
    shown = yamldoc.shown_path(path)
    checker = _Checker(shown)
    if not isinstance(data, Map):
        raise GraphError("a sweep file is a YAML mapping", file=shown, line=1,
                         hint="start with 'sweep: 1', 'graph: FILE' and 'metrics:'")
    checker.check(data, SCHEMA, "", data.line)
    folder = os.path.dirname(os.path.abspath(path))
    graph = os.path.normpath(os.path.join(folder, data["graph"]))
    if not os.path.isfile(graph):
        raise checker.fail("graph", data.value_line("graph"), f"no graph file {graph}",
                           hint="a path relative to the sweep file")
    sets = plain_value(data.get("set", {}))
    try:
        model = compile_file(graph, sets)
    except GraphError as exc:
        if exc.file is None:  # a --set style name: point at the sweep's `set:`
            raise exc.located(shown, data.line_of("set")) from None
        raise
    names = model.names

    def resolve(name: str, where: int, section: str) -> None:
        try:
            names.lookup(name)
        except GraphError as exc:
            raise checker.fail(f"{section}.{name}", where, exc.message, hint=exc.hint) from None

    # the points: the grid (crossed or zipped), each with every random sample
    grid = data.get("grid", Map())
    grid_values: dict[str, list[Any]] = {}
    for name, spec in grid.items():
        resolve(name, grid.line_of(name), "grid")
        grid_values[name] = _grid_values(name, spec, checker, f"grid.{name}")
    combine = data.get("combine", "cross")
    points: list[dict[str, Any]] = [{}]
    if grid_values and combine == "zip":
        lengths = {n: len(v) for n, v in grid_values.items()}
        if len(set(lengths.values())) > 1:
            first = next(iter(lengths))
            odd = next(n for n in lengths if lengths[n] != lengths[first])
            raise checker.fail(f"grid.{odd}", grid.line_of(odd),
                               f"combine: zip needs lists of one length: {first} has "
                               f"{lengths[first]} values, {odd} {lengths[odd]}",
                               hint="give each parameter as many values, or combine: cross")
        points = [dict(zip(grid_values, row)) for row in zip(*grid_values.values())]
    else:
        for name, values in grid_values.items():
            points = [{**p, name: v} for p in points for v in values]
    random = data.get("random")
    random_names: list[str] = []
    if random is not None:
        params = random["parameters"]
        rng = np.random.default_rng(np.random.SeedSequence(data.get("seed", 0),
                                                           spawn_key=(0,)))
        samples = int(random["samples"])
        drawn: dict[str, list[Any]] = {}
        for name, spec in params.items():
            if name in grid_values:
                raise checker.fail(f"random.parameters.{name}", params.line_of(name),
                                   f"'{name}' is also in grid", hint="vary it in one place")
            resolve(name, params.line_of(name), "random.parameters")
            drawn[name] = _draw(rng, spec, samples)
        random_names = list(drawn)
        rows = [dict(zip(drawn, r)) for r in zip(*drawn.values())]
        points = [{**p, **r} for p in points for r in rows]
    # seeds
    if "seed_parameters" in data:
        seed_parameters = list(data["seed_parameters"])
        for i, name in enumerate(seed_parameters):
            resolve(name, data["seed_parameters"].line_of(i), "seed_parameters")
    else:
        seed_parameters = ["seed"] if "seed" in model.workspace else []
    varied = list(grid_values) + random_names
    for name in seed_parameters:
        if name in varied or name in sets:
            raise checker.fail("seed_parameters", data.line_of("seed_parameters")
                               if "seed_parameters" in data else data.line,
                               f"'{name}' receives the run's seed and is also set or varied",
                               hint="leave it out of grid, random and set")
    # metrics
    metrics: list[Metric] = []
    mspecs = data["metrics"]
    for name, spec in mspecs.items():
        kind = next(k for k in METRIC_KINDS if k in spec)
        options = tuple((k, plain_value(v)) for k, v in spec.items() if k != kind)
        metric = Metric(name, kind, plain_value(spec[kind]), options)
        line = mspecs.line_of(name)
        if kind in ("count", "expr"):
            allowed = metric.option("signals") if kind == "count" else [m.name for m in metrics]
            try:
                parse(metric.source, names=allowed)
            except ExpressionError as exc:
                raise checker.fail(f"metrics.{name}.{kind}", spec.value_line(kind), str(exc),
                                   hint="names: " + ", ".join(allowed) if allowed else
                                   "an expr reads the metrics defined above it") from None
        for sig in metric.signals():
            if sig not in model.slot_of:
                raise checker.fail(f"metrics.{name}", line, f"no signal '{sig}' in the graph",
                                   hint=suggest(sig, [s.name for s in
                                                      model.watchable_signals()],
                                                "'block.port'"))
        metrics.append(metric)
    keep_spec = data.get("keep", "metrics")
    keep = [] if keep_spec == "metrics" else list(keep_spec["signals"])
    for sig in keep:
        if sig not in model.slot_of:
            raise checker.fail("keep.signals", data.value_line("keep"),
                               f"no signal '{sig}' in the graph",
                               hint=suggest(sig, model.slot_of, "'block.port'"))
    log = list(dict.fromkeys([s for m in metrics for s in m.signals()] + keep))
    # which names are changed per run (tunable) and which need their own build
    tunable = set()
    for name in varied + seed_parameters:
        ref = names.lookup(name)
        if ref.is_workspace:
            if model.workspace_tunable(ref.entry) is None:
                tunable.add(name)
        elif ref.decl.tunable:
            tunable.add(name)
    seed = int(data.get("seed", 0))
    repeats = int(data.get("repeats", 1))
    runs = []
    for p, point in enumerate(points):
        for r in range(repeats):
            i = len(runs)
            runs.append(Run(i, p, r, run_seed(seed, i), tuple(point.items())))
    stem = os.path.splitext(os.path.basename(path))[0]
    out = output or data.get("output") or os.path.join("out", "sweeps", stem)
    graph_root = os.path.dirname(graph)
    files = _file_hashes(model.files or [graph], graph_root)
    duration = data.get("duration")
    steps = data.get("steps")
    spec_text = json.dumps({"graph": os.path.basename(graph), "files": files, "sets": sets,
                            "steps": steps, "duration": duration,
                            "metrics": [[m.name, m.kind, m.source, list(m.options)]
                                        for m in metrics],
                            "seed_parameters": seed_parameters,
                            "runs": [[r.run, r.point, r.repeat, r.seed, list(r.params)]
                                     for r in runs]}, sort_keys=True, default=repr)
    study = Study(graph=graph, graph_relative=os.path.relpath(graph),
                  sets=tuple(sets.items()), steps=None if steps is None else int(steps),
                  duration=None if duration is None else float(duration),
                  metrics=tuple(metrics), log=tuple(log), keep=tuple(keep),
                  tunable=frozenset(tunable), files=files,
                  environment=tuple(environment().items()),
                  fingerprint=hashlib.sha256(spec_text.encode()).hexdigest())
    return Sweep(file=shown, name=stem, study=study, runs=runs, parameters=varied,
                 metric_names=[m.name for m in metrics], output=out,
                 seed_parameters=seed_parameters)


# -- metrics ----------------------------------------------------------------------------


def _series(recorded: dict, name: str, index: int | None) -> tuple[np.ndarray, np.ndarray]:
    """A signal's times and one number per sample: the value, or element `index` of an
    array value in row-major order (NaN where a sample has fewer elements: a K x 3 list
    of positions with no row)."""
    times, values = recorded[name]
    times = np.asarray(times, dtype=float)
    try:
        array = np.asarray(values, dtype=float)
        regular = array.ndim <= 1 or array.size > 0
    except ValueError:  # ragged: samples of different sizes
        regular = False
    if regular and array.ndim <= 1 and index in (None, 0):
        return times, array.reshape(len(times))
    flat = [np.asarray(v, dtype=float).reshape(-1) for v in values]
    if index is None:
        sizes = {f.size for f in flat}
        if sizes - {1}:
            raise GraphError(f"'{name}' is an array ({max(sizes)} elements in a sample)",
                             hint="give the metric an index (from 0, row-major)")
        index = 0
    return times, np.array([f[index] if index < f.size else math.nan for f in flat])


def _held(times: np.ndarray, ref_times: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """The reference's latest value at each time (NaN before its first sample)."""
    at = np.searchsorted(ref_times, times + 1e-12, side="right") - 1
    out = np.where(at >= 0, ref[np.clip(at, 0, None)], np.nan)
    return out


def _windowed(metric: Metric, t: np.ndarray, *arrays: np.ndarray) -> tuple:
    window = metric.option("window") or [None, None]
    lo = -math.inf if window[0] is None else window[0] - 1e-9
    hi = math.inf if window[1] is None else window[1] + 1e-9
    mask = (t >= lo) & (t <= hi)
    return (t[mask],) + tuple(a[mask] for a in arrays)


def compute_metrics(metrics: Iterable[Metric], recorded: dict) -> dict[str, float]:
    """Each metric's value from the recorded signals (name -> (times, values))."""
    out: dict[str, float] = {}
    for m in metrics:
        out[m.name] = float(_metric_value(m, recorded, out))
    return out


def _metric_value(m: Metric, recorded: dict, done: dict[str, float]) -> float:
    if m.kind == "expr":
        return parse(m.source, names=list(done)).evaluate(lambda n: done[n])
    if m.kind == "count":
        names = m.option("signals")
        first = next(iter(names.values()))
        t, _ = _series(recorded, first, m.option("index"))
        cols = []
        for sig in names.values():
            st, sv = _series(recorded, sig, m.option("index"))
            cols.append(_held(t, st, sv))
        t, *cols = _windowed(m, t, *cols)
        fn = parse(m.source, names=list(names)).function(list(names))
        return float(sum(1 for row in zip(*cols) if fn(*row) != 0))
    t, x = _series(recorded, m.source, m.option("index"))
    if m.kind == "error":
        against = m.option("against")
        if isinstance(against, str):
            rt, rv = _series(recorded, against, m.option("index"))
            ref = _held(t, rt, rv)
        else:
            ref = np.full_like(x, float(against))
        t, x, ref = _windowed(m, t, x, ref)
        if m.option("skip_nan"):
            keep = ~(np.isnan(x) | np.isnan(ref))
            t, x, ref = t[keep], x[keep], ref[keep]
        if not len(x):
            return math.nan
        e = x - ref
        measure = m.option("measure", "rms")
        return {"rms": lambda: math.sqrt(float(np.mean(e * e))),
                "mean": lambda: float(np.mean(e)),
                "mean_abs": lambda: float(np.mean(np.abs(e))),
                "max_abs": lambda: float(np.max(np.abs(e))),
                "final": lambda: float(e[-1])}[measure]()
    t, x = _windowed(m, t, x)
    if m.option("skip_nan"):
        t, x = t[~np.isnan(x)], x[~np.isnan(x)]
    if not len(x):
        return math.nan
    if m.kind == "final":
        return float(x[-1])
    if m.kind == "mean":
        return float(np.mean(x))
    if m.kind == "max":
        return float(np.max(x))
    if m.kind == "min":
        return float(np.min(x))
    if m.kind == "rms":
        return math.sqrt(float(np.mean(x * x)))
    target = float(m.option("target"))
    if m.kind == "overshoot":
        initial = float(m.option("initial", 0.0))
        if target == initial:
            return math.nan
        if target > initial:
            beyond = float(np.max(x)) - target
        else:
            beyond = target - float(np.min(x))
        return 100.0 * max(beyond, 0.0) / abs(target - initial)
    # settling_time
    start = m.option("from")
    start = float(t[0]) if start is None else float(start)
    after = t >= start - 1e-9
    t, x = t[after], x[after]
    if not len(x):
        return math.nan
    inside = np.abs(x - target) <= float(m.option("band"))
    if not inside[-1]:
        return math.nan
    outside = np.flatnonzero(~inside)
    settled = t[0] if not len(outside) else t[outside[-1] + 1]
    return float(settled) - start


# -- one run, in a worker -----------------------------------------------------------------

_LOCAL = threading.local()  # per worker thread: compiled models, checked studies
MAX_MODELS = 4


def _worker_init() -> None:
    """Pool processes leave Ctrl-C to the parent, which stops the sweep cleanly."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _check_worker(study: Study) -> str:
    """The graph path here, after checking the environment and the graph files match the
    parent's (once per study and worker)."""
    checked = getattr(_LOCAL, "checked", None)
    if checked is None:
        checked = _LOCAL.checked = {}
    if study.fingerprint in checked:
        return checked[study.fingerprint]
    host = socket.gethostname()
    mine = environment()
    for key, value in study.environment:
        if mine.get(key) != value:
            raise GraphError(f"worker {host}: {key} {mine.get(key)} here, {value} where the "
                             "sweep was started", hint="install the same versions on every "
                                                       "machine (docs/sweeps.md)")
    graph = study.graph if os.path.isfile(study.graph) else study.graph_relative
    if not os.path.isfile(graph):
        raise GraphError(f"worker {host}: no graph file {study.graph} (nor "
                         f"{study.graph_relative} in {os.getcwd()})",
                         hint="the same graph files at the same path on every machine, or "
                              "start the workers in the folder the sweep was started in")
    root = os.path.dirname(os.path.abspath(graph))
    for rel, digest in study.files:
        try:
            with open(os.path.join(root, rel), "rb") as handle:
                ok = hashlib.sha256(handle.read()).hexdigest() == digest
        except OSError:
            ok = False
        if not ok:
            raise GraphError(f"worker {host}: {rel} differs from the sweep's copy",
                             hint="the same graph files on every machine (docs/sweeps.md)")
    checked[study.fingerprint] = graph
    return graph


def _model_for(study: Study, graph: str, structural: dict[str, Any]) -> Any:
    from ..build.compiler import compile_file

    models = getattr(_LOCAL, "models", None)
    if models is None:
        models = _LOCAL.models = {}
    key = (study.fingerprint, json.dumps(structural, sort_keys=True, default=repr))
    model = models.pop(key, None)
    if model is None:
        model = compile_file(graph, {**dict(study.sets), **structural})
        _LOCAL.compiles = getattr(_LOCAL, "compiles", 0) + 1
    models[key] = model  # most recent last
    while len(models) > MAX_MODELS:
        del models[next(iter(models))]
    return model


def assignments(study: Study, run: Run, seed_parameters: Iterable[str]) -> dict[str, Any]:
    values = dict(run.params)
    for name in seed_parameters:
        values[name] = run.seed
    return values


def simulate(study: Study, values: dict[str, Any]) -> dict:
    """Run the graph with `values`: tunable ones staged, the others built in; return the
    recorded signals. The model is reused from this worker's cache when it can be."""
    from ..run.scheduler import Simulator

    graph = _check_worker(study)
    structural = {n: v for n, v in values.items() if n not in study.tunable}
    tunable = {n: v for n, v in values.items() if n in study.tunable}
    model = _model_for(study, graph, structural)
    sim = Simulator(model, log=list(study.log))
    if tunable:
        sim.stage(tunable)  # validated now, in force from tick 0
    steps = study.steps if study.steps is not None else sim.steps_for(study.duration)
    sim.run(steps=steps)
    return sim.recorded()


@dataclass(frozen=True)
class Job:
    study: Study
    run: Run
    seed_parameters: tuple[str, ...]


def run_job(job: Job) -> dict[str, Any]:
    """One run: its row (parameters, seed, metrics, status, error, seconds, worker).
    Never raises for a failing run: the error goes into the row."""
    start = time.perf_counter()
    run = job.run
    row: dict[str, Any] = {"run": run.run, "point": run.point, "repeat": run.repeat,
                           "seed": run.seed, **dict(run.params)}
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # a Print block's lines: not here
            recorded = simulate(job.study, assignments(job.study, run, job.seed_parameters))
        row.update(compute_metrics(job.study.metrics, recorded))
        row.update(status="ok", error="")
        if job.study.keep:
            row["_signals"] = {k: (recorded[k][0], _stackable(recorded[k][1]))
                               for k in job.study.keep}
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, not a stopped sweep
        row.update({m.name: math.nan for m in job.study.metrics})
        text = str(exc) if isinstance(exc, GraphError) or type(exc).__name__ == "RunError" \
            else f"{type(exc).__name__}: {exc}"
        row.update(status="failed", error=text[:2000])
    row["seconds"] = time.perf_counter() - start
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _stackable(values: list[Any]) -> list[Any]:
    return [v.copy() if isinstance(v, np.ndarray) else v for v in values]


# -- executors ---------------------------------------------------------------------------


def require(module: str, what: str) -> Any:
    """Import an optional package of the `sweep` extra, or say how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise GraphError(f"{what} needs the package '{module.split('.')[0]}', which is not "
                         "installed", hint=INSTALL) from None


class Executors:
    """Makes the executor (again, after a broken process pool) and knows its size."""

    def __init__(self, jobs: int | None = None, dask: str | None = None,
                 mp_context: Any = None):
        self.dask = dask
        self.jobs = jobs or os.cpu_count() or 1
        self.mp_context = mp_context
        self.client = None
        self.cluster = None
        self.restarts = 0
        if dask is not None:
            distributed = require("distributed", "--dask")
            if dask.startswith("local:"):
                try:
                    n = int(dask[6:])
                    assert n >= 1
                except (ValueError, AssertionError):
                    raise GraphError(f"--dask {dask}: not local:N",
                                     hint="local:2 starts a LocalCluster of 2 worker "
                                          "processes") from None
                # its processes inherit SIGINT ignored: Ctrl-C is the parent's to handle
                main = threading.current_thread() is threading.main_thread()
                previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
                try:
                    self.cluster = distributed.LocalCluster(
                        n_workers=n, threads_per_worker=1, processes=True,
                        dashboard_address=None, silence_logs=50)
                finally:
                    if previous is not None:
                        signal.signal(signal.SIGINT, previous)
                self.client = distributed.Client(self.cluster)
            else:
                try:
                    self.client = distributed.Client(dask, timeout="15s")
                except OSError as exc:
                    raise GraphError(f"--dask {dask}: cannot reach the scheduler: {exc}",
                                     hint="tcp://HOST:8786 of a running dask scheduler "
                                          "(docs/sweeps.md)") from None
            self.jobs = max(1, sum(self.client.nthreads().values()))

    def make(self) -> Any:
        if self.client is not None:
            return self.client.get_executor(pure=False)
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(max_workers=self.jobs, initializer=_worker_init,
                                   mp_context=self.mp_context)

    def isolated(self) -> Any:
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(max_workers=1, initializer=_worker_init,
                                   mp_context=self.mp_context)

    def worker_pids(self) -> list[int]:
        if self.client is not None:
            return sorted(self.client.run(os.getpid).values())
        return []

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


WORKER_DIED = ("the worker process died while running this run (killed, or it crashed: "
               "out of memory?); run alone, it died again")


def run_jobs(jobs: list[Job]) -> list[dict[str, Any]]:
    """A chunk of runs in one task: their rows, in order."""
    return [run_job(job) for job in jobs]


class _Chunks:
    """How many runs go into one task: about `target_s` of work (from the runs timed so
    far), at most MAX_CHUNK, and no more than leaves every worker a share of what is left
    (so the last tasks end together). Runs that must go alone (a retry) go alone."""

    MAX_CHUNK = 64

    def __init__(self, workers: int, target_s: float):
        self.workers = workers
        self.target_s = target_s
        self.timed = 0
        self.seconds = 0.0

    def record(self, row: dict) -> None:
        if isinstance(row.get("seconds"), float) and math.isfinite(row["seconds"]):
            self.timed += 1
            self.seconds += row["seconds"]

    def size(self, left: int) -> int:
        if not self.timed:
            return 1
        per_run = max(self.seconds / self.timed, 1e-6)
        fair = max(1, left // (2 * self.workers))
        return max(1, min(self.MAX_CHUNK, int(self.target_s / per_run), fair))


def execute(jobs: list[Job], executors: Executors,
            on_row: Callable[[dict], None], window: int | None = None) -> bool:
    """Run the jobs, in chunks, `window` tasks at a time, calling on_row for each
    finished row (in completion order). A pool broken by a dead worker is started again
    and its runs retried one per task; a run that dies twice is then tried alone and, if
    it dies again, recorded as failed. A task that fails as a whole (Dask's KilledWorker
    once its retries are spent) has its runs retried one per task; a single run's task
    that fails so is recorded as failed with the error. Returns False when interrupted
    (Ctrl-C); rows already finished were given."""
    from concurrent.futures.process import BrokenProcessPool

    dask = executors.client is not None
    window = window or (4 if dask else 2) * executors.jobs
    chunks = _Chunks(executors.jobs, 0.25 if dask else 0.05)
    pending = deque(jobs)
    inflight: dict[Future, list[Job]] = {}
    died: dict[int, int] = {}
    alone: set[int] = set()  # runs retried one per task
    executor = executors.make()

    def take() -> list[Job]:
        if pending[0].run.run in alone:
            return [pending.popleft()]
        n = chunks.size(len(pending))
        batch = []
        while pending and len(batch) < n and pending[0].run.run not in alone:
            batch.append(pending.popleft())
        return batch

    def give(rows: list[dict]) -> None:
        for row in rows:
            chunks.record(row)
            on_row(row)

    try:
        while pending or inflight:
            while pending and len(inflight) < window:
                batch = take()
                inflight[executor.submit(run_jobs, batch)] = batch
            done, _ = wait(list(inflight), timeout=0.5, return_when=FIRST_COMPLETED)
            broken: list[Job] = []
            for future in done:
                batch = inflight.pop(future)
                try:
                    rows = future.result()
                except BrokenProcessPool:
                    broken += batch
                    continue
                except Exception as exc:  # noqa: BLE001 - Dask's KilledWorker and the like
                    if len(batch) == 1:
                        rows = [_failed_row(batch[0], f"{type(exc).__name__}: {exc}")]
                    else:
                        alone.update(job.run.run for job in batch)
                        pending.extendleft(reversed(batch))
                        continue
                give(rows)
            if broken:
                # every run in the pool is lost with it: collect them, start a new pool
                for future, batch in list(inflight.items()):
                    try:
                        give(future.result())
                    except Exception:  # noqa: BLE001
                        broken += batch
                inflight.clear()
                executor.shutdown(wait=False, cancel_futures=True)
                executors.restarts += 1
                suspects = []
                for job in broken:
                    died[job.run.run] = died.get(job.run.run, 0) + 1
                    alone.add(job.run.run)
                    if died[job.run.run] >= 2:
                        suspects.append(job)
                pending.extendleft(reversed([j for j in broken if j not in suspects]))
                for job in suspects:
                    give([_alone(job, executors)])
                executor = executors.make()
    except KeyboardInterrupt:
        for future in inflight:
            future.cancel()
        _stop(executor)
        return False
    _close(executor)
    return True


def _close(executor: Any, grace_s: float = 10.0) -> None:
    """Every run is in: shut the executor down. A process pool's worker that has not
    taken its end-of-work sentinel after `grace_s` is terminated: when another worker was
    killed while it held the task queue's lock (between two tasks), the rest wait on that
    lock for ever, and shutdown(wait=True) with them."""
    processes = list((getattr(executor, "_processes", None) or {}).values())
    if not processes:
        executor.shutdown(wait=True)
        return
    executor.shutdown(wait=False)
    deadline = time.monotonic() + grace_s
    for process in processes:
        process.join(max(deadline - time.monotonic(), 0.0))
    for process in processes:
        if process.is_alive():
            process.kill()  # a stuck worker holds nothing worth saving
            process.join()
    executor.shutdown(wait=True)  # the pool's own threads, now that no worker is left


def _stop(executor: Any) -> None:
    """Shut an executor down without waiting, its queued tasks cancelled (a process pool
    takes cancel_futures; Dask's ClientExecutor cancels its futures when not waiting)."""
    try:
        executor.shutdown(wait=False, cancel_futures=True)
    except TypeError:
        executor.shutdown(wait=False)


def _alone(job: Job, executors: Executors) -> dict:
    from concurrent.futures.process import BrokenProcessPool

    pool = executors.isolated()
    try:
        return pool.submit(run_job, job).result()
    except BrokenProcessPool:
        return _failed_row(job, WORKER_DIED)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _failed_row(job: Job, error: str) -> dict:
    run = job.run
    row = {"run": run.run, "point": run.point, "repeat": run.repeat, "seed": run.seed,
           **dict(run.params)}
    row.update({m.name: math.nan for m in job.study.metrics})
    row.update(status="failed", error=error, seconds=math.nan, worker="")
    return row


# -- results ------------------------------------------------------------------------------


def _cell(value: Any) -> Any:
    if isinstance(value, (list, dict, tuple)):
        return json.dumps(plain_value(value))
    if isinstance(value, np.generic):
        return value.item()
    return value


def _column_type(values: list[Any]) -> str:
    kinds = {_kind_of(v) for v in values}
    if kinds <= {"boolean"}:
        return "bool"
    if kinds <= {"integer"}:
        return "int64"
    if kinds <= {"integer", "number"}:
        return "float64"
    return "string"


def table(rows: list[dict], columns: list[str]) -> Any:
    pa = require("pyarrow", "servolink sweep (Parquet results)")
    rows = sorted(rows, key=lambda r: r["run"])
    arrays, fields = [], []
    for name in columns:
        values = [_cell(r.get(name)) for r in rows]
        kind = _column_type(values)
        if kind == "string":
            values = [v if isinstance(v, str) or v is None else json.dumps(v) for v in values]
        elif kind == "float64":
            values = [float(v) for v in values]
        arrays.append(pa.array(values, type=getattr(pa, kind if kind != "bool"
                                                    else "bool_")()))
        fields.append(name)
    return pa.Table.from_arrays(arrays, names=fields)


def write_results(folder: str, rows: list[dict], columns: list[str]) -> tuple[str, str]:
    pq = require("pyarrow.parquet", "servolink sweep (Parquet results)")
    os.makedirs(folder, exist_ok=True)
    data = table(rows, columns)
    parquet = os.path.join(folder, f"{RESULTS}.parquet")
    text = os.path.join(folder, f"{RESULTS}.csv")
    temp = parquet + ".partial"
    pq.write_table(data, temp)
    os.replace(temp, parquet)
    temp = text + ".partial"
    with open(temp, "w", newline="") as handle:
        out = csv.writer(handle)
        out.writerow(columns)
        for row in data.to_pylist():
            out.writerow(["" if row[c] is None else repr(row[c]) if isinstance(row[c], float)
                          else row[c] for c in columns])
    os.replace(temp, text)
    return parquet, text


def read_results(folder: str) -> list[dict]:
    pq = require("pyarrow.parquet", "servolink sweep (Parquet results)")
    path = os.path.join(folder, f"{RESULTS}.parquet")
    if not os.path.exists(path):
        return []
    return pq.read_table(path).to_pylist()


@dataclass
class Outcome:
    rows: list[dict]
    done: int  # runs finished in this session
    failed: int
    skipped: int  # already in the results (--resume)
    interrupted: bool
    restarts: int
    folder: str
    files: tuple[str, ...] = ()
    extra: dict = field(default_factory=dict)


def run_sweep(sweep: Sweep, executors: Executors, resume: bool = False,
              progress: Callable[[int, int, int, float], None] | None = None,
              on_row: Callable[[dict], None] | None = None,
              checkpoint_s: float = 5.0) -> Outcome:
    """Run the sweep's runs (those not already in the results with --resume) and write
    the results folder; rows finished before a Ctrl-C are kept."""
    folder = sweep.output
    meta_path = os.path.join(folder, META)
    kept: list[dict] = []
    if resume and os.path.exists(meta_path):
        with open(meta_path) as handle:
            meta = json.load(handle)
        if meta.get("fingerprint") != sweep.study.fingerprint:
            raise GraphError(f"--resume: the results in {folder} were made by another "
                             "sweep (the sweep file or its graph files changed since)",
                             file=sweep.file, hint="run without --resume to start again, "
                                                   "or give another --out folder")
        kept = [r for r in read_results(folder) if r.get("status") == "ok"]
    elif os.path.exists(os.path.join(folder, f"{RESULTS}.parquet")) and not resume:
        pass  # overwritten below
    os.makedirs(folder, exist_ok=True)
    with open(meta_path, "w") as handle:
        json.dump({"fingerprint": sweep.study.fingerprint, "sweep": sweep.file,
                   "environment": dict(sweep.study.environment),
                   "runs": len(sweep.runs)}, handle, indent=1)
    skip = {r["run"] for r in kept}
    todo = [Job(sweep.study, run, tuple(sweep.seed_parameters)) for run in sweep.runs
            if run.run not in skip]
    rows = list(kept)
    counts = {"done": 0, "failed": 0}
    started = time.monotonic()
    last_write = [started]
    columns = sweep.columns

    def got(row: dict) -> None:
        signals = row.pop("_signals", None)
        if signals is not None:
            from ..run.signal_log import write_log
            write_log(os.path.join(folder, "signals", f"run_{row['run']:06d}.npz"), signals)
        rows.append(row)
        counts["done"] += 1
        counts["failed"] += row["status"] != "ok"
        if on_row is not None:
            on_row(row)
        now = time.monotonic()
        if progress is not None:
            progress(counts["done"], counts["failed"], len(todo), now - started)
        if now - last_write[0] >= checkpoint_s:
            write_results(folder, rows, columns)
            last_write[0] = now

    finished = True
    try:
        finished = execute(todo, executors, got)
    finally:
        files = write_results(folder, rows, columns)
    return Outcome(rows=sorted(rows, key=lambda r: r["run"]), done=counts["done"],
                   failed=counts["failed"], skipped=len(kept), interrupted=not finished,
                   restarts=executors.restarts, folder=folder, files=files)


# -- plots --------------------------------------------------------------------------------


def plot(rows: list[dict], metric: str, x: str, y: str | None, lines: str | None,
         path: str) -> str:
    """The metric against x: a line (mean) with its spread (min..max and +-1 std) over
    the other rows; with `lines`, one such line per value of that parameter; with y, a
    heat map of the mean over x and y. Rows that failed are left out."""
    require("matplotlib", "--plot")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [{k: _cell(v) for k, v in r.items()} for r in rows if r.get("status") == "ok"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if y is not None:
        xs = sorted({r[x] for r in ok})
        ys = sorted({r[y] for r in ok})
        grid = np.full((len(ys), len(xs)), np.nan)
        for j, yv in enumerate(ys):
            for i, xv in enumerate(xs):
                vals = [r[metric] for r in ok if r[x] == xv and r[y] == yv]
                vals = [v for v in vals if not math.isnan(v)]
                if vals:
                    grid[j, i] = float(np.mean(vals))
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v)
                                       for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v)
                                       for v in ys])
        for j in range(len(ys)):
            for i in range(len(xs)):
                if not math.isnan(grid[j, i]):
                    ax.text(i, j, f"{grid[j, i]:.3g}", ha="center", va="center",
                            fontsize=7, color="white")
        fig.colorbar(image, ax=ax, label=metric)
        ax.set_ylabel(y)
    else:
        groups = sorted({r[lines] for r in ok}) if lines else [None]
        for g in groups:
            sub = [r for r in ok if lines is None or r[lines] == g]
            xs = sorted({r[x] for r in sub})
            stats = []
            for xv in xs:
                vals = np.array([r[metric] for r in sub if r[x] == xv], dtype=float)
                vals = vals[~np.isnan(vals)]
                stats.append((np.mean(vals), np.std(vals), np.min(vals), np.max(vals))
                             if len(vals) else (np.nan,) * 4)
            mean, std, lo, hi = (np.array(s) for s in zip(*stats)) if stats else ([],) * 4
            label = None if g is None else f"{lines} = {g:g}" if isinstance(g, float) \
                else f"{lines} = {g}"
            (line,) = ax.plot(xs, mean, marker="o", label=label)
            ax.fill_between(xs, lo, hi, color=line.get_color(), alpha=0.15, linewidth=0)
            ax.fill_between(xs, mean - std, mean + std, color=line.get_color(), alpha=0.25,
                            linewidth=0)
        if lines:
            ax.legend(fontsize=8)
        ax.set_ylabel(f"{metric} (mean; shaded: +-1 std, min..max)")
        ax.grid(True, alpha=0.3)
    ax.set_xlabel(x)
    ax.set_title(f"{metric} against {x}" + (f" and {y}" if y else ""))
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def parse_plot(spec: str, sweep: Sweep) -> tuple[str, str, str | None, str | None]:
    """METRIC, METRIC:X, METRIC:X,Y (heat map) or METRIC:X/LINES -> (metric, x, y, lines)."""
    metric, _, rest = spec.partition(":")
    if metric not in sweep.metric_names:
        raise GraphError(f"--plot {spec}: no metric '{metric}'",
                         hint=suggest(metric, sweep.metric_names, "one of the metrics"))
    if not sweep.parameters:
        raise GraphError(f"--plot {spec}: the sweep varies no parameter")
    y = lines = None
    if not rest:
        x = sweep.parameters[0]
    elif "," in rest:
        x, y = (p.strip() for p in rest.split(",", 1))
    elif "/" in rest:
        x, lines = (p.strip() for p in rest.split("/", 1))
    else:
        x = rest.strip()
    for name in (x, y, lines):
        if name is not None and name not in sweep.parameters:
            raise GraphError(f"--plot {spec}: '{name}' is not a varied parameter",
                             hint=suggest(name, sweep.parameters, "one of"))
    return metric, x, y, lines


# -- the command --------------------------------------------------------------------------


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    if seconds >= 60:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds}s"


class Progress:
    """`done/total runs, failed, runs/s, time left` on one line (rewritten on a terminal,
    every few seconds otherwise)."""

    def __init__(self, stream: Any = None, every_s: float = 5.0):
        self.stream = sys.stderr if stream is None else stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.every_s = every_s
        self.last = -math.inf

    def __call__(self, done: int, failed: int, total: int, elapsed: float) -> None:
        now = time.monotonic()
        if done < total and now - self.last < (0.2 if self.tty else self.every_s):
            return
        self.last = now
        rate = done / elapsed if elapsed > 0 else math.nan
        left = (total - done) / rate if rate > 0 else math.inf
        text = (f"{done}/{total} runs, {failed} failed, {rate:.1f} runs/s, "
                f"time left {_duration(left)}")
        if self.tty:
            self.stream.write("\r" + text.ljust(70) + ("\n" if done == total else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


def add_parser(sub: Any, func: Any) -> Any:
    p = sub.add_parser("sweep", help="run a parameter sweep or Monte Carlo study on a process "
                                     "pool or a Dask cluster (docs/sweeps.md)")
    p.add_argument("sweep", nargs="?", help="the sweep file (YAML)")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="local worker processes (default: the number of CPUs)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="run on a Dask cluster: tcp://HOST:8786 (a running scheduler), or "
                        "local:N (a LocalCluster of N worker processes)")
    p.add_argument("--out", metavar="DIR",
                   help="the results folder (default: the file's output:, else "
                        "out/sweeps/NAME)")
    p.add_argument("--resume", action="store_true",
                   help="skip the runs already in the results with status ok")
    p.add_argument("--plot", action="append", default=[], metavar="METRIC[:X[,Y|/P]]",
                   help="draw METRIC against the parameter X (default: the first varied "
                        "one) into DIR/METRIC_X.png: a line with its spread; X,Y: a heat "
                        "map; X/P: one line per value of P (repeatable; with --resume "
                        "and finished results, only plots)")
    p.add_argument("--schema", action="store_true",
                   help="print the sweep file's JSON Schema and exit")
    p.set_defaults(func=func)
    return p


def run_command(args: argparse.Namespace) -> int:
    if args.schema:
        print(json.dumps(json_schema(), indent=2))
        return 0
    if not args.sweep:
        raise GraphError("servolink sweep: give the sweep file",
                         hint="servolink sweep SWEEP.yaml (docs/sweeps.md)")
    if args.jobs is not None and args.jobs < 1:
        raise GraphError(f"--jobs {args.jobs}", hint="a number of processes >= 1")
    if args.jobs is not None and args.dask is not None:
        raise GraphError("give --jobs or --dask, not both",
                         hint="with --dask, the cluster's workers run the runs")
    if args.dask is not None:
        require("distributed", "--dask")
    require("pyarrow", "servolink sweep (Parquet results)")
    if args.plot:
        require("matplotlib", "--plot")
    sweep = load_sweep(args.sweep, args.out)
    plots = [parse_plot(spec, sweep) for spec in args.plot]
    executors = Executors(jobs=args.jobs, dask=args.dask)
    where = f"Dask {args.dask} ({executors.jobs} worker threads)" if args.dask else \
        f"{executors.jobs} local processes"
    print(f"{sweep.name}: {len(sweep.runs)} runs of {os.path.relpath(sweep.study.graph)} on "
          f"{where}", file=sys.stderr)
    try:
        outcome = run_sweep(sweep, executors, resume=args.resume, progress=Progress())
    finally:
        executors.close()
    made = [plot(outcome.rows, m, x, y, lines, os.path.join(
        outcome.folder, "_".join(p.replace(".", "-").replace("/", "-")
                                 for p in (m, x, y or lines) if p) + ".png"))
        for m, x, y, lines in plots]
    failed = sum(r["status"] != "ok" for r in outcome.rows)
    print(f"{len(outcome.rows)} of {len(sweep.runs)} runs in {outcome.files[0]} and "
          f"{outcome.files[1]} ({failed} failed"
          + (f", {outcome.skipped} kept from before" if outcome.skipped else "")
          + (f"; the pool was restarted {outcome.restarts} times" if outcome.restarts else "")
          + ")" + "".join(f"; wrote {p}" for p in made), file=sys.stderr)
    for row in outcome.rows:
        if row["status"] != "ok":
            print(f"run {row['run']} failed: {row['error']}", file=sys.stderr)
            break
    if outcome.interrupted:
        print(f"interrupted: kept {len(outcome.rows)} finished runs; --resume goes on",
              file=sys.stderr)
        return 130
    return 1 if failed else 0
