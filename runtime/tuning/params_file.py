"""Parameter files (`servolink run GRAPH --params FILE`): a YAML mapping of full names
to values, as the dashboard and `servolink tune` write them."""
from __future__ import annotations

import os
import tempfile
from typing import Any

from ..build import yamldoc
from ..api.errors import GraphError
from .yaml_values import flow, plain

def load_params_file(path: str) -> dict[str, Any]:
    """Read a `--params FILE`: a YAML mapping of full names to values."""
    doc = yamldoc.load_file(path)
    if doc is None:
        return {}
    if not isinstance(doc, yamldoc.Map):
        raise GraphError("a parameter file must be a mapping of full names to values",
                         file=yamldoc.shown_path(path), line=getattr(doc, "line", 1) or 1,
                         hint="for example 'detect_left.sat: [120, 255]' on each line")
    values = {}
    for name, value in doc.items():
        if not isinstance(name, str) or not name.strip():
            raise GraphError(f"{name!r} is not a parameter name", file=doc.file,
                             line=doc.line_of(name),
                             hint="'block.param' or a workspace parameter name")
        values[name] = plain(value)
    return values


def write_params_file(path: str, values: dict[str, Any]) -> str:
    """Write `values` (full name -> value) as a parameter file, atomically."""
    lines = ["# servolink parameter set: servolink run GRAPH --params FILE"]
    lines += [f"{flow(str(name))}: {flow(value)}" for name, value in values.items()]
    text = "\n".join(lines) + "\n"
    folder = os.path.dirname(os.path.abspath(path))
    handle, temp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".",
                                    suffix=".tmp", dir=folder)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as out:
            out.write(text)
        os.replace(temp, path)
    finally:
        if os.path.exists(temp):
            os.unlink(temp)
    return path
