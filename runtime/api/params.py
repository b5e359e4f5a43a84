"""Block parameter declarations: type, default, bounds or choices, units, tunability, doc.

One `Param` declaration drives validation (graph files, ``--set``, live tuning), the
block reference, the JSON Schema and, later, the C parameter struct.
"""
from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .errors import GraphError

KINDS = ("float", "int", "bool", "str", "choice", "numeric", "vector", "matrix", "any")

_NO_DEFAULT = object()


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class Param:
    """A declared block parameter. Written as a class attribute of a Block::

        k = Param("float", 1.0, tunable=True, doc="gain")

    kind: float, int, bool, str, choice, numeric (a number or an array of numbers),
    vector (1-D list of numbers), matrix (2-D list of numbers) or any (structured data,
    checked by the block's own ``check``).
    """

    def __init__(self, kind: str, default: Any = _NO_DEFAULT, *, min: float | None = None,
                 max: float | None = None, choices: tuple | list | None = None,
                 length: int | None = None, units: str = "", tunable: bool = False,
                 doc: str = "", strict_min: bool = False, allow_inf: bool | None = None,
                 integer: bool = False):
        if kind not in KINDS:
            raise TypeError(f"Param kind {kind!r} is not one of {', '.join(KINDS)}")
        if kind == "choice" and not choices:
            raise TypeError("a choice Param needs its choices")
        self.kind = kind
        self.min = min
        self.max = max
        self.strict_min = strict_min
        self.integer = integer  # numeric/vector/matrix: whole numbers only (pixel sizes)
        self.choices = tuple(choices) if choices else None
        self.length = length
        self.units = units
        self.tunable = tunable
        self.doc = doc
        self.name = "?"  # set by Block.__init_subclass__
        self.required = default is _NO_DEFAULT
        self.default = None if self.required else default
        # +-inf only where it means something (an open limit): by default, where the
        # declared default itself is infinite.
        self.allow_inf = allow_inf if allow_inf is not None else (
            _is_number(default) and math.isinf(default))
        if not self.required and default is not None:
            self.validate(default)  # a bad default fails when the class is defined

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    # -- validation ---------------------------------------------------------------------
    def accepted(self) -> str:
        """Words for what this parameter accepts, used in error hints and docs."""
        bounds = self._bounds_text()
        units = f" ({self.units})" if self.units else ""
        if self.kind == "float":
            return f"a number{bounds}{units}"
        if self.kind == "int":
            return f"an integer{bounds}{units}"
        if self.kind == "bool":
            return "true or false"
        if self.kind == "str":
            return "a string"
        if self.kind == "choice":
            return "one of " + ", ".join(str(c) for c in self.choices)
        if self.kind == "numeric":
            return f"a number or a list of numbers{bounds}{units}"
        if self.kind == "vector":
            size = f"{self.length} numbers" if self.length else "numbers"
            if self.integer:
                size = size.replace("numbers", "whole numbers")
            return f"a list of {size}{bounds}{units}"
        if self.kind == "matrix":
            return f"a list of rows of numbers{bounds}{units}"
        return "see the block's documentation"

    def _bounds_text(self) -> str:
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        if self.min is None and self.max is None:
            return ""
        return f" in {'(' if self.strict_min else '['}{lo}, {hi}]"

    def _fail(self, what: str) -> GraphError:
        return GraphError(f"parameter '{self.name}': {what}", hint=f"accepted: {self.accepted()}")

    def _check_bounds(self, values: np.ndarray | float) -> None:
        arr = np.asarray(values, dtype=float)
        if np.isnan(arr).any():
            raise self._fail("NaN is not a value")
        if not self.allow_inf and np.isinf(arr).any():
            raise self._fail(f"{_show(values)} is not finite")
        if self.min is not None:
            low = arr <= self.min if self.strict_min else arr < self.min
            if low.any():
                raise self._fail(f"{_show(values)} is out of range")
        if self.max is not None and (arr > self.max).any():
            raise self._fail(f"{_show(values)} is out of range")

    def validate(self, value: Any) -> Any:
        """Return the canonical value, or raise GraphError saying what is accepted."""
        kind = self.kind
        if value is None and not self.required and self.default is None:
            return None
        if kind == "float":
            if not _is_number(value):
                raise self._fail(f"expected a number, got {_show(value)}")
            value = float(value)
            if math.isinf(value) and (self.min is None or self.max is None):
                pass  # +-inf are meaningful for unbounded limits
            self._check_bounds(value)
            return value
        if kind == "int":
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
                raise self._fail(f"expected an integer, got {_show(value)}")
            self._check_bounds(value)
            return int(value)
        if kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise self._fail(f"expected true or false, got {_show(value)}")
            return bool(value)
        if kind == "str":
            if not isinstance(value, str):
                raise self._fail(f"expected a string, got {_show(value)}")
            return value
        if kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                from .errors import suggest
                hint = suggest(str(value), [str(c) for c in self.choices])
                raise GraphError(f"parameter '{self.name}': {_show(value)} is not a choice",
                                 hint=hint)
            return value
        if kind in ("numeric", "vector", "matrix"):
            return self._validate_array(value)
        return value

    def _validate_array(self, value: Any) -> Any:
        if _is_number(value):
            if self.kind == "numeric":
                self._check_bounds(float(value))
                return float(value)
            if self.kind == "vector" and self.length in (None, 1):
                value = [value]
        if not isinstance(value, (list, tuple, np.ndarray)):
            raise self._fail(f"expected {self.accepted()}, got {_show(value)}")
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise self._fail(f"{_show(value)} is not a regular list of numbers") from None
        if arr.dtype == object or any(isinstance(v, (bool, str)) for v in np.ravel(
                np.array(value, dtype=object))):
            raise self._fail(f"{_show(value)} holds something that is not a number")
        if self.kind == "vector" and arr.ndim != 1:
            raise self._fail(f"expected a flat list, got {arr.ndim} levels of nesting")
        if self.kind == "matrix":
            if arr.ndim == 1:
                arr = arr.reshape(1, -1)
            if arr.ndim != 2:
                raise self._fail("expected a list of rows of equal length")
        if self.length is not None and arr.shape[0] != self.length:
            raise self._fail(f"expected {self.length} values, got {arr.shape[0]}")
        self._check_bounds(arr)
        if self.integer and not np.array_equal(arr, np.round(arr)):
            raise self._fail(f"{_show(value)} is not whole numbers")
        arr.setflags(write=False)  # blocks share parameter arrays; nobody may edit them
        return arr

    def to_plain(self, value: Any) -> Any:
        """The value as YAML/JSON-friendly data (lists, floats)."""
        if isinstance(value, np.ndarray):
            return value.tolist()
        return value

    def describe(self) -> dict:
        """Everything a reference page, a schema or a tuning UI needs."""
        return {
            "name": self.name, "kind": self.kind,
            "default": None if self.required else self.to_plain(self.default),
            "required": self.required, "min": self.min, "max": self.max,
            "choices": list(self.choices) if self.choices else None,
            "length": self.length, "units": self.units, "tunable": self.tunable,
            "doc": self.doc, "accepted": self.accepted(),
        }
