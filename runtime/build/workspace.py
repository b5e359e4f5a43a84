"""Workspace parameters: `$name` references and restricted arithmetic on them.

Each graph instance (the top level, every subsystem instance) has a Scope of named
values. A block parameter written `$hue` takes the value of `hue` in its graph's scope;
a string such as `"$baseline_m * 2"` is arithmetic over numbers and names with
+ - * / ** and parentheses, evaluated by a small tree walker, never by Python `eval`.
`$$` anywhere writes a literal dollar sign (`'cost in US$$'`). Every value remembers which
entries it depends on, so tuning an entry re-evaluates exactly the parameters that use it.
"""
from __future__ import annotations

import ast
import operator
import re
import threading
from dataclasses import dataclass, field
from typing import Any

from ..api.errors import GraphError, suggest
from .yamldoc import Map, Seq

REFERENCE = re.compile(r"\$([A-Za-z_][A-Za-z0-9_]*)\Z")
NAME_IN_TEXT = re.compile(r"\$([A-Za-z_][A-Za-z0-9_]*)")
_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}
MAX_EXPRESSION = 200
MAX_INTEGER = 2**63  # integer constants and results; beyond, floats overflow and sums of
# products of big integers grow without end
MAX_REFERENCE_DEPTH = 100  # $a -> $b -> ... (across scopes); Python recursion is finite
_depth = threading.local()


@dataclass(eq=False)
class Entry:
    """One workspace parameter: where its value comes from, and the value."""

    full_name: str  # 'baseline_m' at the top level, 'detect_right.sat' in an instance
    raw: Any
    scope: Scope  # where `raw` is evaluated (the parent scope for an instance override)
    file: str
    line: int
    value: Any = None
    evaluated: bool = False
    depends_on: set[Entry] = field(default_factory=set)


class Scope:
    """The named values one graph instance's blocks can refer to."""

    def __init__(self, prefix: str, file: str):
        self.prefix = prefix  # '' at the top level, 'detect_right/' inside an instance
        self.file = file
        self.entries: dict[str, Entry] = {}
        self._evaluating: set[str] = set()

    def full_name(self, name: str) -> str:
        return f"{self.prefix[:-1]}.{name}" if self.prefix else name

    def define(self, name: str, raw: Any, scope: Scope, file: str, line: int) -> None:
        self.entries[name] = Entry(self.full_name(name), raw, scope, file, line)

    def lookup(self, name: str, file: str, line: int, path: str | None) -> Entry:
        entry = self.entries.get(name)
        if entry is None:
            raise GraphError(f"'${name}' is not a workspace parameter of this graph",
                             file=file, line=line, path=path,
                             hint=suggest(name, self.entries, "one of the parameters"))
        if not entry.evaluated:
            if name in self._evaluating:
                raise GraphError(f"workspace parameter '{name}' refers to itself",
                                 file=entry.file, line=entry.line,
                                 hint="a parameter's value cannot depend on its own value")
            depth = getattr(_depth, "n", 0)
            if depth >= MAX_REFERENCE_DEPTH:
                raise GraphError(f"workspace parameters refer to each other more than "
                                 f"{MAX_REFERENCE_DEPTH} deep (here '{name}')",
                                 file=entry.file, line=entry.line,
                                 hint="give a value directly somewhere along the chain")
            self._evaluating.add(name)
            _depth.n = depth + 1
            try:
                entry.value, entry.depends_on = entry.scope.evaluate(
                    entry.raw, entry.file, entry.line, None)
            finally:
                self._evaluating.discard(name)
                _depth.n = depth
            entry.evaluated = True
        return entry

    def evaluate(self, raw: Any, file: str, line: int, path: str | None) -> tuple[Any, set]:
        """The value of `raw` here, and the entries it depends on (directly or not)."""
        deps: set[Entry] = set()
        value = self._evaluate(raw, file, line, path, deps)
        return value, deps

    def _evaluate(self, raw: Any, file: str, line: int, path: str | None, deps: set) -> Any:
        if isinstance(raw, str) and "$" in raw:
            if "$" not in raw.replace("$$", ""):
                return raw.replace("$$", "$")  # text: each $$ is a literal $
            match = REFERENCE.match(raw.strip())
            if match:
                entry = self.lookup(match.group(1), file, line, path)
                deps.add(entry)
                deps.update(entry.depends_on)
                return entry.value
            return self._arithmetic(raw, file, line, path, deps)
        if isinstance(raw, Seq):
            return [self._evaluate(item, file, raw.line_of(i), path, deps)
                    for i, item in enumerate(raw)]
        if isinstance(raw, Map):
            return {key: self._evaluate(value, file, raw.value_line(key), path, deps)
                    for key, value in raw.items()}
        if isinstance(raw, list):
            return [self._evaluate(item, file, line, path, deps) for item in raw]
        return raw

    def _arithmetic(self, text: str, file: str, line: int, path: str | None, deps: set) -> Any:
        hint = "arithmetic allows numbers, $names, + - * / ** and parentheses"
        if len(text) > MAX_EXPRESSION:
            raise GraphError(f"expression is longer than {MAX_EXPRESSION} characters",
                             file=file, line=line, path=path, hint=hint)
        source = NAME_IN_TEXT.sub(lambda m: f"__ws_{m.group(1)}", text)
        try:
            tree = ast.parse(source.strip(), mode="eval")
        except SyntaxError:
            raise GraphError(f"'{text}' is not an arithmetic expression", file=file,
                             line=line, path=path,
                             hint=hint + "; in text, write $$ for a literal $") from None

        def checked(value: Any) -> Any:
            if isinstance(value, int) and abs(value) > MAX_INTEGER:
                # operands are within 2**63 and the text within 200 characters, so the
                # value is small enough to print
                raise GraphError(f"'{text}': an integer of {len(str(abs(value)))} digits is "
                                 "too large", file=file, line=line, path=path,
                                 hint="integers are at most 2**63 in size; write a float "
                                      "(1e30, or 2.0 * ...) for a large value")
            return value

        def walk(node: ast.AST) -> Any:
            if isinstance(node, ast.Expression):
                return walk(node.body)
            if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                    and not isinstance(node.value, bool):
                return checked(node.value)
            if isinstance(node, ast.Name) and node.id.startswith("__ws_"):
                entry = self.lookup(node.id[5:], file, line, path)
                deps.add(entry)
                deps.update(entry.depends_on)
                value = entry.value
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise GraphError(f"'${node.id[5:]}' is {value!r:.40}, not a number",
                                     file=file, line=line, path=path, hint=hint)
                return value
            if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
                left, right = walk(node.left), walk(node.right)
                if isinstance(node.op, ast.Pow) and abs(right) > 64:
                    raise GraphError(f"exponent {right} in '{text}' is too large", file=file,
                                     line=line, path=path, hint="keep exponents within +-64")
                try:
                    if isinstance(node.op, ast.Pow):
                        left = float(left)  # float powers overflow loudly instead of growing
                    return checked(_BINARY[type(node.op)](left, right))
                except (ZeroDivisionError, OverflowError) as exc:
                    raise GraphError(f"'{text}': {exc}", file=file, line=line,
                                     path=path) from None
            if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
                return checked(_UNARY[type(node.op)](walk(node.operand)))
            raise GraphError(f"'{text}' uses something arithmetic does not allow", file=file,
                             line=line, path=path, hint=hint)

        return walk(tree)
