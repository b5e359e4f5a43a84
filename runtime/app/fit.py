"""`servolink fit`: the SCARA paper's maps fitted from measured points (docs/fit.md).

A table of points measured on the rig (CSV, one or more files) holds two kinds of rows:

- map points `segment, u, v, x, y`: a centroid seen at column u, row v, in the work-space
  segment numbered from 0 (PiecewiseMap's `segment`), and the robot's X, Y (mm) that
  picked the object there;
- height points `x_left, x_right, z`: an object's centroid column in each image and the
  Z (mm) the robot took to pick it.

Per segment of the graph's PiecewiseMap, numpy.polyfit fits X in u and Y in the segment's
variable (the measured X, or v) by least squares, of the degree the graph gives that
segment (or --degree); LateralStereo's t0 and f are the linear least-squares solution of
Z = t0 + f * (1 - dx / (dx + d)) over the height points (exact with two: the paper's
Eq. 8), d and dx as the block defines them. The residuals are the block's own results
(blocks/lookup/piecewise_map.py and blocks/stereo/lateral_stereo.py, evaluated with the
new values, unclamped) minus the measurements.

Where a value goes: a block parameter written `$name` writes the workspace parameter
`name` (in place under `parameters:`, or in the instance's `params:`); a coefficient
list written one `$name` per segment writes each segment's parameter; a literal, or a
parameter not written, is written in the block's `params:`. The file keeps its comments
and layout: runtime/tuning/save.py replaces only the values' text, checks that the file
compiles to exactly these values, keeps FILE.bak and replaces the file atomically.
"""
from __future__ import annotations

import argparse
import csv
import difflib
import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from servolink.blocks.lookup.piecewise_map import PiecewiseMap, horner
from servolink.blocks.stereo.lateral_stereo import LateralStereo

from ..api.errors import GraphError, suggest
from ..build import yamldoc
from ..build.compiler import compile_file
from ..build.workspace import REFERENCE
from ..tuning.save import save_tuned
from ..tuning.yaml_values import flow

MAP_COLUMNS = ("segment", "u", "v", "x", "y")
HEIGHT_COLUMNS = ("x_left", "x_right", "z")
COLUMNS_HINT = ("a header row naming the columns: segment,u,v,x,y for map points and/or "
                "x_left,x_right,z for height points (a row fills one of the two sets)")


# -- the points -------------------------------------------------------------------------
@dataclass
class Point:
    """One measured row: its values by column name, and where it was written."""

    values: dict[str, float]
    file: str
    line: int


@dataclass
class Points:
    map: list[Point] = field(default_factory=list)
    height: list[Point] = field(default_factory=list)


def read_points(paths: list[str]) -> Points:
    """Every point of the CSV files; a GraphError names the file, line and column of a
    mistake. Blank lines and lines starting with '#' are skipped."""
    points = Points()
    for path in paths:
        shown = yamldoc.shown_path(path)
        try:
            with open(path, newline="", encoding="utf-8") as handle:
                lines = handle.read().splitlines()
        except FileNotFoundError:
            raise GraphError("no such file", file=shown) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise GraphError(f"cannot read the file: {getattr(exc, 'strerror', None) or exc}",
                             file=shown, hint="a CSV text file (UTF-8)") from None
        header: list[str] | None = None
        for number, line in enumerate(lines, start=1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            cells = [c.strip() for c in next(csv.reader([line]))]
            if header is None:
                header = _header(cells, shown, number)
                continue
            kind, values = _row(header, cells, shown, number)
            (points.map if kind == "map" else points.height).append(
                Point(values, shown, number))
        if header is None:
            raise GraphError("the file holds no header and no points", file=shown,
                             hint=COLUMNS_HINT)
    return points


def _header(cells: list[str], file: str, line: int) -> list[str]:
    names = [c.lower() for c in cells]
    known = MAP_COLUMNS + HEIGHT_COLUMNS
    for i, name in enumerate(names, start=1):
        if name not in known:
            raise GraphError(f"column {i}: {cells[i - 1]!r} is not a column fit reads",
                             file=file, line=line, hint=suggest(name, known, "one of"))
        if names.index(name) != i - 1:
            raise GraphError(f"column {i}: {name!r} is named twice", file=file, line=line,
                             hint=COLUMNS_HINT)
    for columns in (MAP_COLUMNS, HEIGHT_COLUMNS):
        given = [c for c in columns if c in names]
        if given and len(given) != len(columns):
            missing = [c for c in columns if c not in names]
            raise GraphError(f"the header has {', '.join(given)} but not "
                             f"{', '.join(missing)}", file=file, line=line, hint=COLUMNS_HINT)
    return names


def _row(header: list[str], cells: list[str], file: str,
         line: int) -> tuple[str, dict[str, float]]:
    if len(cells) > len(header):
        raise GraphError(f"column {len(header) + 1}: {len(cells)} values for {len(header)} "
                         "columns", file=file, line=line, hint=COLUMNS_HINT)
    cells = cells + [""] * (len(header) - len(cells))
    filled = {name for name, cell in zip(header, cells) if cell}
    kinds = [kind for kind, columns in (("map", MAP_COLUMNS), ("height", HEIGHT_COLUMNS))
             if filled & set(columns)]
    if len(kinds) != 1:
        raise GraphError("a row gives either a map point or a height point" if kinds else
                         "an empty row", file=file, line=line,
                         hint="fill segment,u,v,x,y or x_left,x_right,z, and leave the other "
                              "columns empty")
    columns = MAP_COLUMNS if kinds[0] == "map" else HEIGHT_COLUMNS
    values = {}
    for name in columns:
        i = header.index(name)
        where = f"column {i + 1} ({name})"
        if not cells[i]:
            raise GraphError(f"{where} is empty", file=file, line=line,
                             hint=f"a {kinds[0]} point fills {', '.join(columns)}")
        try:
            value = float(cells[i])
        except ValueError:
            raise GraphError(f"{where}: {cells[i]!r} is not a number", file=file, line=line,
                             hint="numbers in px or mm, such as 176 or -219.5") from None
        if not math.isfinite(value):
            raise GraphError(f"{where}: {cells[i]} is not a finite number", file=file,
                             line=line, hint="a measured value")
        if name == "segment" and (value != int(value) or value < 0):
            raise GraphError(f"{where}: {cells[i]} is not a segment number", file=file,
                             line=line, hint="the segment's index from 0, as PiecewiseMap's "
                                             "segment output")
        values[name] = value
    for name in filled - set(columns):
        i = header.index(name)
        raise GraphError(f"column {i + 1} ({name}) is filled in a {kinds[0]} point",
                         file=file, line=line, hint="fill segment,u,v,x,y or "
                                                    "x_left,x_right,z, not both")
    return kinds[0], values


# -- the blocks -------------------------------------------------------------------------
def choose_block(model: Any, block_type: type, chosen: list[str], graph: str) -> Any:
    """The compiled block of this type: the only one, or the one --block names."""
    found = [cb for cb in model.blocks if type(cb.block) is block_type]
    name = block_type.type_name
    picked = [cb for cb in found if cb.path in chosen]
    if len(picked) == 1:
        return picked[0]
    if not found:
        raise GraphError(f"the graph has no {name} block", file=graph,
                         hint=f"fit writes the parameters of a {name}: add one, or give "
                              "only the points of the blocks the graph has")
    if len(found) == 1 and not picked:
        return found[0]
    paths = ", ".join(cb.path for cb in found)
    raise GraphError(f"the graph has {len(found)} {name} blocks ({paths})", file=graph,
                     hint="choose one with --block NAME (repeatable: one per block type)")


def parse_degree(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    match = re.fullmatch(r"\s*(\d+)\s*,\s*(\d+)\s*", text)
    if not match:
        raise GraphError(f"--degree {text}: not two degrees",
                         hint="X's degree in u, then Y's: --degree 1,2 (the paper's Eq. 1 "
                              "and 2)")
    return int(match.group(1)), int(match.group(2))


@dataclass
class Residuals:
    """max |error| and rms over the points, mm."""

    max: float
    rms: float

    @classmethod
    def of(cls, errors: list[float]) -> Residuals:
        e = np.abs(np.asarray(errors, dtype=float))
        return cls(float(e.max()), float(np.sqrt(np.mean(e * e))))

    def __str__(self) -> str:
        return f"max {self.max:.4g} mm, rms {self.rms:.4g} mm"


def _polyfit(t: np.ndarray, values: np.ndarray, degree: int, what: str) -> list[float]:
    coefficients, _res, rank, _sv, _rcond = np.polyfit(t, values, degree, full=True)
    if rank < degree + 1:
        raise GraphError(f"{what}: the points do not determine a polynomial of degree "
                         f"{degree} (rank {rank})",
                         hint="measure points spread over the segment, or lower --degree")
    return [float(c) for c in coefficients]


def fit_map(cb: Any, points: list[Point], degree: tuple[int, int] | None
            ) -> tuple[dict[str, list], list[str]]:
    """({'x_coefficients': [...], 'y_coefficients': [...]} with every segment, the
    fitted ones replaced), and the report's lines."""
    block: PiecewiseMap = cb.block
    x_new = [[float(c) for c in seg] for seg in block.x_coefficients]
    y_new = [[float(c) for c in seg] for seg in block.y_coefficients]
    variables = block.segment_variables()
    boxes = block.boxes.tolist()
    by_segment: dict[int, list[Point]] = {}
    for p in points:
        segment = int(p.values["segment"])
        if segment >= len(boxes):
            raise GraphError(f"column 1 (segment): segment {segment}, but {cb.path} has "
                             f"{len(boxes)} segment(s)", file=p.file, line=p.line,
                             hint=f"a segment from 0 to {len(boxes) - 1}")
        by_segment.setdefault(segment, []).append(p)
    lines = [f"PiecewiseMap {cb.path}: {len(points)} map points"]
    for i in range(len(boxes)):
        found = by_segment.get(i, [])
        if not found:
            lines.append(f"  segment {i}: no points, left as it is")
            continue
        dx_deg, dy_deg = degree or (len(x_new[i]) - 1, len(y_new[i]) - 1)
        need = max(dx_deg, dy_deg) + 1
        if len(found) < need:
            raise GraphError(f"segment {i} has {len(found)} point(s); X of degree {dx_deg} "
                             f"and Y of degree {dy_deg} need at least {need} (lines "
                             f"{', '.join(str(p.line) for p in found)})", file=found[0].file,
                             hint="measure more points in the segment (the paper takes 5), "
                                  "or lower --degree")
        u, v, x, y = (np.array([p.values[c] for p in found]) for c in ("u", "v", "x", "y"))
        t = x if variables[i] == "x" else v
        x_new[i] = _polyfit(u, x, dx_deg, f"segment {i}, X in u")
        y_new[i] = _polyfit(t, y, dy_deg, f"segment {i}, Y in {variables[i]}")
        # the block's own results with the new coefficients (Y from the X it computes)
        x_got = [horner(x_new[i], float(a)) for a in u]
        y_got = [horner(y_new[i], xg if variables[i] == "x" else float(b))
                 for xg, b in zip(x_got, v)]
        lines += [f"  segment {i}: {len(found)} points, X of degree {dx_deg} in u, Y of "
                  f"degree {dy_deg} in {variables[i]}",
                  f"    x_coefficients: {flow(x_new[i])}",
                  f"    y_coefficients: {flow(y_new[i])}",
                  f"    residuals X: {Residuals.of(list(np.subtract(x_got, x)))}; "
                  f"Y: {Residuals.of(list(np.subtract(y_got, y)))}"]
        u_min, u_max, v_min, v_max = boxes[i]
        outside = [p for p in found if not (u_min <= p.values["u"] <= u_max and
                                            v_min <= p.values["v"] <= v_max)]
        if outside:
            lines.append(f"    warning: {len(outside)} point(s) outside the segment's box "
                         f"{flow(boxes[i])} ({outside[0].file} line "
                         f"{', '.join(str(p.line) for p in outside[:5])}): the block maps "
                         "them with another segment, or none")
    return {"x_coefficients": x_new, "y_coefficients": y_new}, lines


def fit_height(cb: Any, points: list[Point]) -> tuple[dict[str, float], list[str]]:
    """({'t0': ..., 'f': ...}, the report's lines): least squares on Eq. 7."""
    block: LateralStereo = cb.block
    right_minus_left = block.disparity == "right_minus_left"
    dx = float(block.dx_px)
    rows, z = [], []
    for p in points:
        xl, xr = p.values["x_left"], p.values["x_right"]
        d = xr - xl if right_minus_left else xl - xr
        if not dx + d > 0:
            raise GraphError(f"x_left = {xl:g}, x_right = {xr:g}: dx + d = {dx + d:g} px "
                             "gives no height", file=p.file, line=p.line,
                             hint=f"{cb.path} has disparity: {block.disparity} and dx_px = "
                                  f"{dx:g}: check the columns' order, or the block's "
                                  "disparity")
        rows.append(1.0 - dx / (dx + d))
        z.append(p.values["z"])
    if len(points) < 2:
        raise GraphError(f"{len(points)} height point: t0 and f need two or more",
                         file=points[0].file,
                         hint="two objects of known heights at one place (the paper's "
                              "Table 1); more points average the measurement errors")
    a = np.column_stack([np.ones(len(rows)), rows])
    solution, _res, rank, _sv = np.linalg.lstsq(a, np.array(z), rcond=None)
    if rank < 2:
        raise GraphError("the height points all have one disparity: t0 and f are not "
                         "determined", file=points[0].file,
                         hint="objects of different heights (different x_right - x_left)")
    t0, f = float(solution[0]), float(solution[1])
    z_got = [t0 + f * g for g in rows]  # the block's Eq. 7, before its clamp
    lines = [f"LateralStereo {cb.path}: {len(points)} height points "
             f"(dx = {dx:g} px, d = "
             f"{'x_right - x_left' if right_minus_left else 'x_left - x_right'})",
             f"    t0: {flow(t0)}", f"    f: {flow(f)}",
             f"    residuals Z: {Residuals.of(list(np.subtract(z_got, z)))}"]
    clamped = [p for p, zg in zip(points, z_got) if not block.z_min <= zg <= block.z_max]
    if clamped:
        lines.append(f"    warning: {len(clamped)} point(s) outside [z_min, z_max] = "
                     f"[{block.z_min:g}, {block.z_max:g}] (line "
                     f"{', '.join(str(p.line) for p in clamped[:5])}): the block clamps them")
    return {"t0": t0, "f": f}, lines


# -- where the values go ----------------------------------------------------------------
def destinations(cb: Any, pname: str, value: Any) -> dict[str, Any]:
    """{name save_tuned writes: value} for block parameter `pname` set to `value`: the
    workspace parameter a `$name` stands for (followed through subsystem instances to the
    one that holds the numbers), one per segment for a list of `$name`s, else the block
    parameter itself."""
    source = cb.param_sources.get(pname)
    if source is None:
        return {f"{cb.path}.{pname}": value}  # not written: added to the block's params
    raw, scope, where = source

    def resolved(text: Any, scope: Any) -> tuple[Any, Any, str | None]:
        """(raw, scope, the entry's name) at the end of a chain of `$name`s."""
        name = None
        while isinstance(text, str) and (match := REFERENCE.match(text.strip())):
            entry = scope.entries[match.group(1)]
            name, text, scope = entry.full_name, entry.raw, entry.scope
        return text, scope, name

    raw, scope, whole = resolved(raw, scope)
    if isinstance(raw, list) and raw and isinstance(value, list) and len(value) == len(raw):
        items = [resolved(item, scope) for item in raw]
        if all(name for _, _, name in items):
            return {name: v for (_, _, name), v in zip(items, value)}
    if whole and "$" not in repr(raw):
        return {whole: value}
    if "$" in repr(raw):
        raise GraphError(f"{cb.path}.{pname} is written {_short(raw)}: fit writes numbers, "
                         "a $name, or one $name per segment", file=yamldoc.shown_path(
                             where.file), line=where.line,
                         hint="write it as numbers or as $name (the workspace parameter then "
                              "holds the numbers)")
    return {f"{cb.path}.{pname}": value}


def _short(raw: Any) -> str:
    text = flow(raw).replace("$$", "$")
    return text if len(text) <= 60 else text[:57] + "..."


def changed_lines(old: str, new: str) -> list[int]:
    """The lines (1-based, in the new text) that differ from the old text."""
    matcher = difflib.SequenceMatcher(None, old.splitlines(), new.splitlines(), autojunk=False)
    return [j + 1 for tag, _i1, _i2, j1, j2 in matcher.get_opcodes() if tag != "equal"
            for j in range(j1, j2)]


# -- the command ------------------------------------------------------------------------
def run_command(args: argparse.Namespace) -> int:
    """`servolink fit GRAPH POINTS.csv ... [--block NAME] [--degree X,Y] [--write]`."""
    degree = parse_degree(args.degree)
    points = read_points(args.points)
    if not points.map and not points.height:
        raise GraphError(f"{', '.join(args.points)}: no points", hint=COLUMNS_HINT)
    graph = yamldoc.shown_path(args.graph)
    model = compile_file(args.graph)
    chosen = list(args.block or [])
    known = {cb.path for cb in model.blocks}
    for name in chosen:
        if name not in known:
            raise GraphError(f"--block {name}: no such block in the graph", file=graph,
                             hint=suggest(name, known, "one of the blocks"))
    values: dict[str, Any] = {}
    report: list[str] = []
    if points.map:
        cb = choose_block(model, PiecewiseMap, chosen, graph)
        fitted, lines = fit_map(cb, points.map, degree)
        report += lines
        for pname, value in fitted.items():
            values.update(destinations(cb, pname, value))
    if points.height:
        cb = choose_block(model, LateralStereo, chosen, graph)
        fitted, lines = fit_height(cb, points.height)
        report += lines
        for pname, value in fitted.items():
            values.update(destinations(cb, pname, value))
    print("\n".join(report))
    with open(args.graph, "rb") as handle:
        old = handle.read().decode("utf-8")
    result = save_tuned(model, args.graph, values, write=args.write)
    if not result["changed"]:
        print(f"{graph}: already holds these values; nothing to change")
        return 0
    if not args.write:
        print(f"would change in {graph} (write it with --write):")
        for name in result["changed"]:
            print(f"  {name} = {flow(values[name])}")
        print(result["diff"], end="")
        return 0
    with open(args.graph, "rb") as handle:
        new = handle.read().decode("utf-8")
    lines = changed_lines(old, new)
    print(f"wrote {graph} (the old file is {graph}.bak): "
          f"{', '.join(result['changed'])}; line{'s' if len(lines) > 1 else ''} "
          f"{', '.join(str(n) for n in lines)}")
    return 0


def add_parser(sub: Any, func: Any) -> Any:
    p = sub.add_parser("fit", help="fit PiecewiseMap's segments and LateralStereo's t0, f "
                                   "from measured points into the graph (docs/fit.md)")
    p.add_argument("graph", help="the graph file (YAML) holding the blocks")
    p.add_argument("points", nargs="+", metavar="POINTS.csv",
                   help="measured points: rows segment,u,v,x,y (a centroid and the robot's "
                        "X, Y that picked it) and/or x_left,x_right,z (an object's columns "
                        "and the robot's Z), with a header row")
    p.add_argument("--block", action="append", default=[], metavar="NAME",
                   help="the PiecewiseMap or LateralStereo to fit when the graph has "
                        "several (repeatable: one of each)")
    p.add_argument("--degree", metavar="X,Y",
                   help="the degrees of X in u and of Y, for every fitted segment (default: "
                        "each segment's as the graph has it)")
    p.add_argument("--write", action="store_true",
                   help="write the values into the graph file (FILE.bak keeps the old one); "
                        "without it, print what would change")
    p.set_defaults(func=func)
    return p
