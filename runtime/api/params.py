"""Block parameter declarations: the one statement of what a parameter accepts.

A `Param` says its kind, default, element bounds (fixed, or following another parameter
with `By`), length, units, choices, tunability and doc. Everything else is derived from
it: validation (graph files, ``--set``, ``--params``, live tuning, saving), the block
reference, the JSON Schema of graph files, the dashboard's controls and the FMU's
variable attributes.
"""
from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .errors import GraphError, suggest

SCALAR_KINDS = ("float", "int", "bool", "str", "choice")
ARRAY_KINDS = ("numeric", "vector", "matrix", "pair", "pairs")
STRUCTURED_KINDS = ("list", "record", "mapping", "union")
KINDS = SCALAR_KINDS + ARRAY_KINDS + STRUCTURED_KINDS
NUMERIC_KINDS = ("float", "int") + ARRAY_KINDS
DISPLAYS = ("", "hue", "saturation", "value")  # colour gradients a control may show

_NO_DEFAULT = object()


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _show(value: Any) -> str:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class By:
    """A bound that follows the value of another (choice) parameter of the same block::

        sat = Param("pair", [100, 255], min=0, max=By("scale", opencv8=255, unit=1))
    """

    def __init__(self, param: str, **by_choice: float):
        if not by_choice:
            raise TypeError("By() needs a value for each choice of the parameter")
        self.param = param
        self.by_choice = by_choice

    def at(self, choice: Any) -> float | None:
        return self.by_choice.get(choice)

    def __repr__(self) -> str:
        return f"By({self.param!r}, {self.by_choice})"


class Param:
    """A declared block parameter, written as a class attribute of a Block::

        k = Param("float", 1.0, min=0.0, units="s", tunable=True, doc="time constant")

    Kinds: float, int, bool, str, choice; numeric (a number or an array of numbers),
    vector (a flat list), matrix (a list of rows), pair ([lo, hi], lo <= hi unless
    `wrap`), pairs (a list of pairs); list (of `items`), record (a mapping with declared
    `fields`), mapping (free keys, values of `items`), union (the first of `options` that
    accepts the value). `min`/`max` bound every number in the value; either may be a
    `By`. `display` names the colour a control's track shows (hue, saturation, value).
    Nested declarations (items, fields, options) are named by their place.
    """

    def __init__(self, kind: str, default: Any = _NO_DEFAULT, *, min: float | By | None = None,
                 max: float | By | None = None, choices: tuple | list | None = None,
                 length: int | None = None, units: str = "", tunable: bool = False,
                 doc: str = "", strict_min: bool = False, allow_inf: bool | None = None,
                 integer: bool = False, wrap: bool = False, items: Param | None = None,
                 fields: dict[str, Param] | None = None,
                 options: tuple[Param, ...] | None = None, min_items: int = 0,
                 display: str = ""):
        if kind not in KINDS:
            raise TypeError(f"Param kind {kind!r} is not one of {', '.join(KINDS)}")
        if kind == "choice" and not choices:
            raise TypeError("a choice Param needs its choices")
        if kind in ("list", "mapping") and not isinstance(items, Param):
            raise TypeError(f"a {kind} Param needs items=Param(...)")
        if kind == "record" and not fields:
            raise TypeError("a record Param needs fields={name: Param(...)}")
        if kind == "union" and not options:
            raise TypeError("a union Param needs options=(Param(...), ...)")
        if display not in DISPLAYS:
            raise TypeError(f"Param display {display!r} is not one of {DISPLAYS}")
        self.kind = kind
        self.min = min
        self.max = max
        self.strict_min = strict_min
        self.integer = integer or kind == "int"  # whole numbers only (pixel sizes, indices)
        self.wrap = wrap  # pair/pairs: lo > hi allowed (a range through zero, like hue)
        self.choices = tuple(choices) if choices else None
        self.length = length
        self.units = units
        self.tunable = tunable
        self.doc = doc
        self.items = items
        self.fields = dict(fields) if fields else None
        self.options = tuple(options) if options else None
        self.min_items = min_items
        self.display = display  # how a control paints its track (a colour gradient)
        if kind == "pairs" and not min_items:
            self.min_items = 1
        self.name = "?"  # set by Block.__init_subclass__ (or the enclosing Param)
        for label, inner in self.nested():
            inner.name = label
        self.required = default is _NO_DEFAULT
        self.default = None if self.required else default
        # +-inf only where it means something (an open limit): by default, where the
        # declared default itself is infinite.
        self.allow_inf = allow_inf if allow_inf is not None else (
            _is_number(default) and math.isinf(default))
        if not self.required and default is not None and not self.depends_on():
            self.validate(default)  # a bad default fails when the class is defined

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def nested(self) -> list[tuple[str, Param]]:
        """The declarations inside this one, with the label each is shown under."""
        if self.items is not None:
            return [("item", self.items)]
        if self.fields:
            return list(self.fields.items())
        if self.options:
            return [(f"option {i + 1}", p) for i, p in enumerate(self.options)]
        return []

    def depends_on(self) -> set[str]:
        """Names of the parameters whose values this one's bounds follow."""
        found = {b.param for b in (self.min, self.max) if isinstance(b, By)}
        for _, inner in self.nested():
            found |= inner.depends_on()
        return found

    # -- bounds ---------------------------------------------------------------------------
    def bounds(self, owner: Any = None) -> tuple[float | None, float | None]:
        """(min, max) in force: a `By` bound is read at the owner's controlling value (the
        controlling parameter's default when there is no owner)."""
        return self._resolve(self.min, owner), self._resolve(self.max, owner)

    @staticmethod
    def _resolve(bound: float | By | None, owner: Any) -> float | None:
        if not isinstance(bound, By):
            return bound
        if owner is None:
            return None
        return bound.at(getattr(owner, bound.param, None))

    # -- words ----------------------------------------------------------------------------
    def accepted(self, owner: Any = None) -> str:
        """Words for what this parameter accepts, used in error hints and docs."""
        bounds = self._bounds_text(owner)
        units = f" ({self.units})" if self.units else ""
        whole = "whole numbers" if self.integer else "numbers"
        kind = self.kind
        if kind == "float":
            return f"a number{bounds}{units}"
        if kind == "int":
            return f"an integer{bounds}{units}"
        if kind == "bool":
            return "true or false"
        if kind == "str":
            return "a string"
        if kind == "choice":
            return "one of " + ", ".join(str(c) for c in self.choices)
        if kind == "numeric":
            return f"a number or a list of {whole}{bounds}{units}"
        if kind == "vector":
            size = f"{self.length} {whole}" if self.length else whole
            return f"a list of {size}{bounds}{units}"
        if kind == "matrix":
            return f"a list of rows of {whole}{bounds}{units}"
        order = " (lo > hi wraps through 0)" if self.wrap else " with lo <= hi"
        if kind == "pair":
            return f"[lo, hi]{order}{bounds}{units}"
        if kind == "pairs":
            return f"a list of [lo, hi] ranges{order}{bounds}{units}"
        if kind == "list":
            count = f" (at least {self.min_items})" if self.min_items else ""
            return f"a list{count} of {self.items.accepted(owner)}"
        if kind == "mapping":
            return f"a mapping of names to {self.items.accepted(owner)}"
        if kind == "record":
            needed = [k for k, p in self.fields.items() if p.required]
            optional = [k for k, p in self.fields.items() if not p.required]
            words = ", ".join(needed) or "no required keys"
            if optional:
                words += f" (optional: {', '.join(optional)})"
            return f"a mapping of {words}"
        return " or ".join(p.accepted(owner) for p in self.options)

    def _bounds_text(self, owner: Any = None) -> str:
        if owner is None and (isinstance(self.min, By) or isinstance(self.max, By)):
            texts = []
            by = self.min if isinstance(self.min, By) else self.max
            for choice in by.by_choice:
                shown = type("Shown", (), {by.param: choice})()
                texts.append(f"{self._bounds_text(shown).strip()} for {by.param} {choice}")
            return " " + "; ".join(texts)
        lo, hi = self.bounds(owner)
        if lo is None and hi is None:
            return ""
        lo_text = "-inf" if lo is None else f"{lo:g}"
        hi_text = "inf" if hi is None else f"{hi:g}"
        return f" in {'(' if self.strict_min else '['}{lo_text}, {hi_text}]"

    # -- validation -----------------------------------------------------------------------
    def _fail(self, what: str, owner: Any = None) -> GraphError:
        return GraphError(f"parameter '{self.name}': {what}",
                          hint=f"accepted: {self.accepted(owner)}", param=self.name)

    def _check_bounds(self, values: np.ndarray | float, owner: Any, shown: Any = None) -> None:
        arr = np.asarray(values, dtype=float)
        values = values if shown is None else shown
        if np.isnan(arr).any():
            raise self._fail("NaN is not a value", owner)
        if not self.allow_inf and np.isinf(arr).any():
            raise self._fail(f"{_show(values)} is not finite", owner)
        lo, hi = self.bounds(owner)
        if lo is not None:
            low = arr <= lo if self.strict_min else arr < lo
            if low.any():
                raise self._fail(f"{_show(values)} is out of range", owner)
        if hi is not None and (arr > hi).any():
            raise self._fail(f"{_show(values)} is out of range", owner)
        if self.integer and not np.array_equal(arr[np.isfinite(arr)],
                                               np.round(arr[np.isfinite(arr)])):
            raise self._fail(f"{_show(values)} is not whole numbers", owner)

    def validate(self, value: Any, owner: Any = None) -> Any:
        """Return the canonical value, or raise GraphError (with .param) saying what is
        accepted. `owner`: the block whose other parameters `By` bounds follow."""
        kind = self.kind
        if value is None and not self.required and self.default is None:
            return None
        if kind == "float":
            if not _is_number(value):
                raise self._fail(f"expected a number, got {_show(value)}", owner)
            value = float(value)
            self._check_bounds(value, owner)
            return value
        if kind == "int":
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
                raise self._fail(f"expected an integer, got {_show(value)}", owner)
            self._check_bounds(value, owner)
            return int(value)
        if kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise self._fail(f"expected true or false, got {_show(value)}", owner)
            return bool(value)
        if kind == "str":
            if not isinstance(value, str):
                raise self._fail(f"expected a string, got {_show(value)}", owner)
            return value
        if kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                hint = suggest(str(value), [str(c) for c in self.choices])
                raise GraphError(f"parameter '{self.name}': {_show(value)} is not a choice",
                                 hint=hint, param=self.name)
            return value
        if kind in ARRAY_KINDS:
            return self._validate_array(value, owner)
        if kind == "list":
            return self._validate_list(value, owner)
        if kind in ("record", "mapping"):
            return self._validate_mapping(value, owner)
        return self._validate_union(value, owner)

    def _validate_array(self, value: Any, owner: Any) -> Any:
        kind = self.kind
        if _is_number(value):
            if kind == "numeric":
                self._check_bounds(float(value), owner)
                return float(value)
            if kind == "vector" and self.length in (None, 1):
                value = [value]
        if not isinstance(value, (list, tuple, np.ndarray)):
            raise self._fail(f"expected {self.accepted(owner)}, got {_show(value)}", owner)
        if kind == "pairs" and len(value) == 2 and all(_is_number(v) for v in value):
            value = [value]  # one range given flat: [0, 10]
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise self._fail(f"{_show(value)} is not a regular list of numbers", owner) from None
        if any(isinstance(v, (bool, str, np.bool_)) for v in np.ravel(
                np.array(value, dtype=object))):
            raise self._fail(f"{_show(value)} holds something that is not a number", owner)
        if kind == "vector" and arr.ndim != 1:
            raise self._fail(f"expected a flat list, got {arr.ndim} levels of nesting", owner)
        if kind == "matrix":
            if arr.ndim == 1:
                arr = arr.reshape(1, -1)
            if arr.ndim != 2:
                raise self._fail("expected a list of rows of equal length", owner)
        if kind == "pair" and arr.shape != (2,):
            raise self._fail(f"expected [lo, hi], got {_show(value)}", owner)
        if kind == "pairs" and (arr.ndim != 2 or arr.shape[1] != 2):
            raise self._fail(f"expected a list of [lo, hi] ranges, got {_show(value)}", owner)
        if kind == "pairs" and arr.shape[0] < self.min_items:
            raise self._fail(f"expected at least {self.min_items} range", owner)
        if self.length is not None and arr.shape[0] != self.length:
            raise self._fail(f"expected {self.length} values, got {arr.shape[0]}", owner)
        self._check_bounds(arr, owner, shown=value)
        if kind in ("pair", "pairs") and not self.wrap:
            rows = arr.reshape(-1, 2)
            bad = rows[:, 0] > rows[:, 1]
            if bad.any():
                lo, hi = rows[bad][0]
                raise self._fail(f"lo ({lo:g}) is greater than hi ({hi:g})", owner)
        arr.setflags(write=False)  # blocks share parameter arrays; nobody may edit them
        return arr

    def _inner(self, inner: Param, value: Any, owner: Any, label: str) -> Any:
        try:
            return inner.validate(value, owner)
        except GraphError as exc:
            text = exc.message.removeprefix(f"parameter '{inner.name}': ")
            raise GraphError(f"parameter '{self.name}': {label}: {text}", hint=exc.hint,
                             param=self.name) from None

    def _validate_list(self, value: Any, owner: Any) -> list:
        if not isinstance(value, (list, tuple)):
            raise self._fail(f"expected {self.accepted(owner)}, got {_show(value)}", owner)
        if len(value) < self.min_items:
            raise self._fail(f"expected at least {self.min_items} items, got {len(value)}",
                             owner)
        if self.length is not None and len(value) != self.length:
            raise self._fail(f"expected {self.length} items, got {len(value)}", owner)
        return [self._inner(self.items, v, owner, f"item {i}") for i, v in enumerate(value)]

    def _validate_mapping(self, value: Any, owner: Any) -> dict:
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise self._fail(f"expected {self.accepted(owner)}, got {_show(value)}", owner)
        if self.kind == "mapping":
            return {k: self._inner(self.items, v, owner, f"'{k}'") for k, v in value.items()}
        unknown = [k for k in value if k not in self.fields]
        if unknown:
            raise GraphError(f"parameter '{self.name}': unknown key '{unknown[0]}'",
                             hint=suggest(unknown[0], self.fields, "one of the keys"),
                             param=self.name)
        missing = [k for k, p in self.fields.items() if p.required and k not in value]
        if missing:
            raise self._fail(f"'{missing[0]}' is required", owner)
        return {k: self._inner(self.fields[k], v, owner, f"'{k}'") for k, v in value.items()}

    def _validate_union(self, value: Any, owner: Any) -> Any:
        refusals = []
        for option in self.options:
            try:
                return option.validate(value, owner)
            except GraphError as exc:
                refusals.append((option, exc))
        fitting = [(o, e) for o, e in refusals if o._fits(value)]
        if len(fitting) == 1:  # the option of the value's own shape says what is wrong
            option, exc = fitting[0]
            text = exc.message.removeprefix(f"parameter '{option.name}': ")
            raise GraphError(f"parameter '{self.name}': {text}", hint=exc.hint,
                             param=self.name)
        raise self._fail(f"{_show(value)} is not {self.accepted(owner)}", owner)

    def _fits(self, value: Any) -> bool:
        """Whether the value has the shape of this kind (a list for a list, ...)."""
        kind = self.kind
        if kind == "union":
            return any(o._fits(value) for o in self.options)
        if isinstance(value, (bool, np.bool_)):
            return kind == "bool"
        if isinstance(value, str):
            return kind in ("str", "choice")
        if isinstance(value, dict):
            return kind in ("record", "mapping")
        if isinstance(value, (list, tuple, np.ndarray)):
            return kind in ARRAY_KINDS + ("list",)
        return _is_number(value) and kind in ("float", "int", "numeric", "vector")

    # -- derived views --------------------------------------------------------------------
    def to_plain(self, value: Any) -> Any:
        """The value as YAML/JSON-friendly data (lists, floats)."""
        if isinstance(value, np.ndarray):
            return value.tolist()
        if isinstance(value, dict):
            return {k: self.to_plain(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [self.to_plain(v) for v in value]
        return value

    def describe(self, owner: Any = None) -> dict:
        """Everything a reference page or a tuning UI needs; bounds in force for `owner`."""
        lo, hi = self.bounds(owner)
        info = {
            "name": self.name, "kind": self.kind,
            "default": None if self.required else self.to_plain(self.default),
            "required": self.required, "min": lo, "max": hi, "strict_min": self.strict_min,
            "integer": self.integer, "choices": list(self.choices) if self.choices else None,
            "length": self.length, "units": self.units, "tunable": self.tunable,
            "doc": self.doc, "accepted": self.accepted(owner),
        }
        if self.kind in ("pair", "pairs"):
            info["wrap"] = self.wrap
        if self.display:
            info["display"] = self.display
        if self.depends_on():
            info["bounds_follow"] = sorted(self.depends_on())
        return info

    def json_schema(self, choice: Any = None) -> dict:
        """This parameter's JSON Schema (draft 2020-12). `choice`: the controlling
        parameter's value at which `By` bounds are read (none: those bounds are left to the
        block's conditional schema). A `$name` workspace reference or expression is
        accepted wherever a value or a number is."""
        owner = None
        by = next((b for b in (self.min, self.max) if isinstance(b, By)), None)
        if by is not None and choice is not None:
            owner = type("Choice", (), {by.param: choice})()
        schema = self._schema(owner)
        if self.doc or self.units:
            schema = {**schema, "description": self.doc + (f" [{self.units}]"
                                                          if self.units else "")}
        return schema

    def _number_schema(self, owner: Any) -> dict:
        schema: dict[str, Any] = {"type": "integer" if self.integer else "number"}
        lo, hi = self.bounds(owner)
        if lo is not None:
            schema["exclusiveMinimum" if self.strict_min else "minimum"] = lo
        if hi is not None:
            schema["maximum"] = hi
        return {"anyOf": [schema, REFERENCE]}

    def _schema(self, owner: Any) -> dict:
        kind = self.kind
        if kind in ("float", "int"):
            return self._number_schema(owner)
        if kind == "bool":
            return {"anyOf": [{"type": "boolean"}, REFERENCE]}
        if kind == "str":
            return {"type": "string"}
        if kind == "choice":
            return {"anyOf": [{"enum": list(self.choices)}, REFERENCE]}
        number = self._number_schema(owner)
        if kind == "numeric":
            # a number, or lists of numbers up to three levels deep
            level2 = {"type": "array", "items": number}
            level3 = {"type": "array", "items": {"anyOf": [number, level2]}}
            return {"anyOf": [number, {"type": "array", "items": {
                "anyOf": [number, level2, level3]}}, REFERENCE]}
        if kind == "vector":
            vec: dict[str, Any] = {"type": "array", "items": number}
            if self.length is not None:
                vec["minItems"] = vec["maxItems"] = self.length
            alternatives = [vec, REFERENCE]
            if self.length in (None, 1):
                alternatives.insert(0, number)
            return {"anyOf": alternatives}
        if kind == "matrix":
            row = {"type": "array", "items": number, "minItems": 1}
            rows = {"type": "array", "items": {"anyOf": [row, REFERENCE]}, "minItems": 1}
            if self.length is not None:
                rows["maxItems"] = rows["minItems"] = self.length
            return {"anyOf": [rows, row, REFERENCE]}
        if kind == "pair":
            return {"anyOf": [self._pair_schema(owner), REFERENCE]}
        if kind == "pairs":
            pair = self._pair_schema(owner)
            return {"anyOf": [{"type": "array", "items": pair, "minItems": self.min_items},
                              pair, REFERENCE]}
        if kind == "list":
            schema = {"type": "array", "items": self.items._schema(owner)}
            if self.min_items:
                schema["minItems"] = self.min_items
            if self.length is not None:
                schema["minItems"] = schema["maxItems"] = self.length
            return {"anyOf": [schema, REFERENCE]}
        if kind == "mapping":
            return {"anyOf": [{"type": "object",
                               "additionalProperties": self.items._schema(owner)}, REFERENCE]}
        if kind == "record":
            props = {k: p._schema(owner) for k, p in self.fields.items()}
            required = [k for k, p in self.fields.items() if p.required]
            record: dict[str, Any] = {"type": "object", "properties": props,
                                      "additionalProperties": False}
            if required:
                record["required"] = required
            return {"anyOf": [record, REFERENCE]}
        return {"anyOf": [p._schema(owner) for p in self.options] + [REFERENCE]}

    def _pair_schema(self, owner: Any) -> dict:
        number = self._number_schema(owner)
        pair: dict[str, Any] = {"type": "array", "items": number, "minItems": 2,
                                "maxItems": 2}
        clauses = [] if self.wrap else _ordered_pair_clauses(*self.bounds(owner), self.integer)
        if clauses:
            pair["allOf"] = clauses
        return pair


# `$name` or an expression with `$names`, evaluated by the workspace (docs/graph-format.md)
REFERENCE = {"type": "string", "pattern": r"\$"}

# JSON Schema cannot compare two items of an array, so lo <= hi is stated as "lo >= t
# implies hi >= t" at thresholds across the declared bounds: every whole number in them
# (where there are at most 256) and every 1/100 of the range. Exact for whole numbers; a
# real pair is refused when a threshold falls between hi and lo (the compiler refuses
# every inverted pair).
_MAX_WHOLE_THRESHOLDS = 256
_FRACTION_STEPS = 100


def _ordered_pair_clauses(lo: float | None, hi: float | None, integer: bool) -> list[dict]:
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return []
    thresholds = set()
    if hi - lo <= _MAX_WHOLE_THRESHOLDS:
        thresholds |= {float(t) for t in range(math.floor(lo) + 1, math.floor(hi) + 1)}
    if not integer or not thresholds:
        thresholds |= {lo + (hi - lo) * k / _FRACTION_STEPS
                       for k in range(1, _FRACTION_STEPS + 1)}
    return [{"if": {"prefixItems": [{"type": "number", "minimum": t}]},
             "then": {"prefixItems": [True, {"anyOf": [{"type": "number", "minimum": t},
                                                       {"type": "string"}]}]}}
            for t in sorted(thresholds)]
