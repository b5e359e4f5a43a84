"""The one check of the format strings users write in graphs (serial command templates,
overlay labels, numbered file patterns, Print's number format), and their rendering.

A template is text with replacement fields, as Python's str.format reads it; the rule is
narrower than str.format, so that a template can only place the values its block gives:

- a field is one of the names the block documents ({angle}, {steps}, {x}...), or, for a
  numbered file pattern, the one positional field ({} or {0}); no attribute access or
  indexing ({angle.real}, {x[0]}), no conversion (!r, !s, !a);
- its format spec (after ':') is the standard mini-language
  [[fill]align][sign][z][#][0][width][grouping][.precision][type], with width and
  precision at most MAX_WIDTH (64), and no nested field ({angle:{w}});
- literal braces are written {{ and }}.

check_format() raises GraphError naming the parameter, with a hint listing the accepted
fields; the block calls it from check(), so a bad value is refused wherever a parameter
is set (the graph, --set, live tuning's trial on a copy). render() formats a template
that passes the check (and checks it again, once per distinct template, so a template
set behind check()'s back is refused rather than run).
"""
from __future__ import annotations

import functools
import re
import string
from collections.abc import Iterable, Mapping
from typing import Any

from .errors import GraphError

MAX_WIDTH = 64  # the largest width and precision a format spec may give

_SPEC = re.compile(r"""
    (?:(?P<fill>[^{}])?(?P<align>[<>=^]))?
    (?P<sign>[-+ ])?
    (?P<z>z)?
    (?P<alt>\#)?
    (?P<zero>0)?
    (?P<width>\d+)?
    (?P<grouping>[_,])?
    (?:\.(?P<precision>\d+))?
    (?P<type>[bcdeEfFgGnosxX%])?
    \Z""", re.VERBOSE | re.DOTALL)

_SPEC_HINT = (f"a format spec such as .2f, +.1f, >8.3f or 04d (width and precision at "
              f"most {MAX_WIDTH})")


def _fields_text(names: Iterable[str]) -> str:
    shown = ["{" + n + "}" for n in names]
    return ", ".join(shown) if shown else "none"


def _spec_problem(spec: str) -> str | None:
    """What is wrong with a format spec for the rule above, or None."""
    if "{" in spec or "}" in spec:
        return "a nested {} field in the format spec"
    match = _SPEC.match(spec)
    if match is None:
        return f"':{spec}' is not a supported format spec"
    for part in ("width", "precision"):
        digits = match.group(part)
        if digits is not None and int(digits) > MAX_WIDTH:
            return f"the {part} {int(digits)} is above {MAX_WIDTH}"
    return None


def check_spec(spec: str, *, param: str, sample: Any = 1.5) -> None:
    """A format spec as format(value, spec) takes it (Print's `format`): the rule's spec
    part; `sample` is formatted once to catch a type that does not suit the values."""
    problem = _spec_problem(spec)
    message = None if problem is None else f"{spec!r}: {problem}"
    if message is None:
        try:
            format(sample, spec)
        except (ValueError, TypeError) as exc:
            message = f"{spec!r} cannot format the number {sample!r} ({exc})"
    if message is not None:
        raise GraphError(f"parameter '{param}': {message}", param=param,
                         hint=f"accepted: {_SPEC_HINT}, or empty for str(value)")


def _problem(text: str, names: tuple[str, ...], positional: bool) -> tuple[str, str] | None:
    """(message, what) for the first thing in `text` the rule refuses, or None; `what` is
    'syntax' or 'field' (which the hint follows)."""
    try:
        parts = list(string.Formatter().parse(text))
    except ValueError as exc:
        return f"{text!r} is not a format template ({exc})", "syntax"
    for _, field, spec, conversion in parts:
        if field is None:
            continue
        if positional and field in ("", "0"):
            pass
        elif field == "" or field.isdigit():
            return (f"{text!r} has a positional field {{{field}}}"
                    + ("" if positional else ", not a named one"), "field")
        elif not field.isidentifier():
            return (f"{text!r} uses the field {{{field}}}: no attribute access or "
                    "indexing ('.' or '[') in a field", "field")
        elif field not in names:
            return f"{text!r} uses the field {{{field}}}", "field"
        if conversion is not None:
            return (f"{text!r}: the field {{{field}!{conversion}}} has a conversion "
                    f"(!{conversion}), which templates do not take", "field")
        problem = _spec_problem(spec or "")
        if problem is not None:
            whole = "{" + field + ":" + spec + "}"
            return (f"{text!r}: {problem}" + ("" if text == whole else f" in {whole}"),
                    "spec")
    return None


@functools.lru_cache(maxsize=256)
def _cached_problem(text: str, names: tuple[str, ...], positional: bool):
    return _problem(text, names, positional)


def check_format(text: str, fields: Mapping[str, Any], *, param: str, where: str = "",
                 positional: tuple[Any, ...] = ()) -> None:
    """Refuse a template that breaks the rule above, as GraphError naming `param` (and
    `where` inside it, such as "motor 1 cw"), its hint listing the accepted fields.

    `fields` maps each accepted name to a sample value, and `positional` gives sample
    values for the one positional field of a numbered file pattern (empty: none
    accepted); the template is rendered once with the samples to catch a spec that does
    not suit the value's type ({angle:d} of a float)."""
    names = tuple(fields)
    accepted = "one {} field (the number), such as {:04d}" if positional else \
        f"the fields {_fields_text(names)}" if names else "no {} field"
    found = _problem(text, names, bool(positional))
    if found is None:
        try:
            for sample in positional or (None,):
                text.format(*(() if sample is None else (sample,)), **fields)
        except (ValueError, TypeError, KeyError, IndexError) as exc:
            found = f"{text!r} cannot format {_samples(fields, positional)} ({exc})", "spec"
    if found is None:
        return
    message, kind = found
    where = f"{where}: " if where else ""
    if kind == "field":
        hint = f"accepted: {accepted}"
    else:
        hint = (f"accepted: text with {accepted}, each optionally with {_SPEC_HINT}; "
                "{{ and }} for literal braces")
    raise GraphError(f"parameter '{param}': {where}{message}", param=param, hint=hint)


def _samples(fields: Mapping[str, Any], positional: tuple[Any, ...]) -> str:
    if positional:
        return f"the number {positional[0]!r}"
    return ", ".join(f"{k}={v!r}" for k, v in fields.items()) or "no fields"


def render(text: str, **values: Any) -> str:
    """`text` formatted with the named `values`, after the rule's check (cached per
    template): a template that breaks the rule raises GraphError instead of running."""
    found = _cached_problem(text, tuple(sorted(values)), False)
    if found is not None:
        raise GraphError(found[0], hint=f"accepted: the fields {_fields_text(sorted(values))}")
    return text.format(**values)

