"""The block library reference and the graph JSON Schema, both generated from the registry.

`python -m servolink.runtime.app.reference docs/blocks.md` rewrites the reference page;
tests/unit/runtime/app/test_reference.py fails when the committed page and the registry disagree.
"""
from __future__ import annotations

import sys
from typing import Any

from ..api import registry
from ..api.block import Block
from ..build.graph import BLOCK_KEYS, FORMAT_VERSION, TOP_KEYS


def _ports(block_cls: type[Block]) -> tuple[list, list, bool]:
    """Declared ports; blocks whose ports follow parameters show their default ports."""
    dynamic = block_cls.input_ports is not Block.input_ports or \
        block_cls.output_ports is not Block.output_ports
    try:
        sample = block_cls("example", {})
        return list(sample.input_ports()), list(sample.output_ports()), dynamic
    except Exception:  # a block with required parameters: fall back to the declaration
        return list(block_cls.inputs), list(block_cls.outputs), dynamic


def _value(decl: Any) -> str:
    if decl.required:
        return "(required)"
    value = decl.default
    if hasattr(value, "tolist"):
        value = value.tolist()
    return "none" if value is None else f"`{value!r}`"


def block_reference(block_cls: type[Block]) -> str:
    ins, outs, dynamic = _ports(block_cls)
    lines = [f"### {block_cls.type_name}", "", f"Family: `{block_cls.family}`. Default sample "
             f"time: `{block_cls.sample_time}`." + (" Ports follow parameters (shown for the "
                                                    "defaults)." if dynamic else ""), "",
             block_cls.doc(), ""]
    if ins:
        lines += ["| input | kind | feedthrough | doc |", "|---|---|---|---|"]
        for p in ins:
            extra = " (optional)" if p.optional else ""
            lines.append(f"| `{p.name}`{extra} | {p.kind} | {'yes' if p.feedthrough else 'no'} "
                         f"| {p.doc} |")
        lines.append("")
    if outs:
        lines += ["| output | kind | doc |", "|---|---|---|"]
        lines += [f"| `{p.name}` | {p.kind} | {p.doc} |" for p in outs]
        lines.append("")
    if block_cls.params:
        lines += ["| parameter | accepts | default | tunable | doc |", "|---|---|---|---|---|"]
        for name, decl in block_cls.params.items():
            lines.append(f"| `{name}` | {decl.accepted()} | {_value(decl)} | "
                         f"{'yes' if decl.tunable else 'no'} | {decl.doc} |")
        lines.append("")
    return "\n".join(lines)


_ABBREVIATIONS = ("e.g.", "i.e.", "cf.", "vs.", "approx.")


def first_sentence(doc: str) -> str:
    """A docstring's first sentence, whole: the first paragraph's lines joined, up to the
    first '.', '!' or '?' that is followed by a space (or ends the paragraph) outside
    brackets and backquotes and is not an abbreviation's. Without one, the whole first
    paragraph; one that introduces a display with ':' ends with '.' instead."""
    text = " ".join(doc.strip().split("\n\n")[0].split())
    depth, code = 0, False
    for i, ch in enumerate(text):
        if ch == "`":
            code = not code
        elif code:
            continue
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth = max(depth - 1, 0)
        elif ch in ".!?" and depth == 0 and (i + 1 == len(text) or text[i + 1] == " "):
            if text[: i + 1].rsplit(" ", 1)[-1].lower() not in _ABBREVIATIONS:
                return text[: i + 1]
    return text[:-1] + "." if text.endswith(":") else text


def block_summary(blocks: dict[str, type[Block]], width: int = 100) -> str:
    """One row per block: type, family and the first sentence of its docstring, wrapped
    within `width` columns under the summary column (never cut)."""
    import textwrap

    rows = []
    for name, cls in blocks.items():
        head = f"{name:<26} {cls.family:<9} "
        rows.append(textwrap.fill(first_sentence(cls.doc()), width=width,
                                  initial_indent=head, subsequent_indent=" " * len(head),
                                  break_long_words=False, break_on_hyphens=False)
                    if cls.doc() else head.rstrip())
    return "\n".join(rows) + "\n\n`servolink blocks TYPE` prints one block's reference."


def reference_page() -> str:
    blocks = registry.all_blocks()
    families: dict[str, list[type[Block]]] = {}
    for cls in blocks.values():
        families.setdefault(cls.family, []).append(cls)
    lines = ["# Block reference", "",
             "Generated from the block registry by `python -m servolink.runtime.app.reference "
             "docs/blocks.md`; do not edit by hand (a test compares it with the registry).", ""]
    for family in sorted(families):
        lines += [f"## {family}", ""]
        for cls in families[family]:
            lines.append(block_reference(cls))
    return "\n".join(lines).rstrip() + "\n"


def _param_schema(decl: Any) -> dict:
    ref = {"type": "string", "pattern": r"\$"}
    kind = decl.kind
    if kind == "float":
        schema: dict[str, Any] = {"type": "number"}
    elif kind == "int":
        schema = {"type": "integer"}
    elif kind == "bool":
        schema = {"type": "boolean"}
    elif kind == "str":
        return {"type": "string", "description": decl.doc}
    elif kind == "choice":
        return {"enum": list(decl.choices), "description": decl.doc}
    elif kind in ("numeric", "vector", "matrix"):
        schema = {"anyOf": [{"type": "number"}, {"type": "array"}]}
    else:
        return {"description": decl.doc}
    if decl.min is not None and "type" in schema:
        schema["exclusiveMinimum" if decl.strict_min else "minimum"] = decl.min
    if decl.max is not None and "type" in schema:
        schema["maximum"] = decl.max
    return {"anyOf": [schema, ref], "description": decl.doc + (
        f" [{decl.units}]" if decl.units else "")}


def json_schema() -> dict:
    """A JSON Schema (draft 2020-12) of graph files, with every block type's parameters."""
    rate = {"anyOf": [{"type": "number", "exclusiveMinimum": 0},
                      {"type": "array", "items": {"type": "number"}, "minItems": 2,
                       "maxItems": 2},
                      {"enum": ["inherit", "constant"]}]}
    variants = []
    for name, cls in registry.all_blocks().items():
        params = {p: _param_schema(d) for p, d in cls.params.items()}
        variants.append({
            "if": {"properties": {"type": {"const": name}}, "required": ["type"]},
            "then": {"properties": {"params": {"type": "object", "properties": params,
                                               "additionalProperties": False}}}})
    block = {
        "type": "object", "additionalProperties": False,
        "properties": {
            "type": {"enum": list(registry.all_blocks())},
            "subsystem": {"type": "string", "description": "path of a graph file"},
            "params": {"type": "object"}, "rate": rate, "description": {"type": "string"}},
        "oneOf": [{"required": ["type"]}, {"required": ["subsystem"]}],
        "allOf": variants,
    }
    assert set(block["properties"]) == set(BLOCK_KEYS)
    top = {
        "servolink": {"const": FORMAT_VERSION}, "name": {"type": "string"},
        "description": {"type": "string"}, "rate": rate,
        "parameters": {"type": "object"},
        "blocks": {"type": "object", "additionalProperties": {"$ref": "#/$defs/block"}},
        "links": {"type": "array", "items": {"type": "string", "pattern": "->"}},
        "inputs": {"type": "array", "items": {"type": "string"}},
        "outputs": {"type": "array", "items": {"type": "string"}},
        "auto_rate_transition": {"type": "boolean"},
        "threads": {"type": "integer", "minimum": 1, "maximum": 64},
    }
    assert set(top) == set(TOP_KEYS)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "servolink graph", "type": "object", "required": ["servolink", "blocks"],
            "additionalProperties": False, "properties": top, "$defs": {"block": block}}


if __name__ == "__main__":
    target = sys.argv[1] if len(sys.argv) > 1 else "docs/blocks.md"
    with open(target, "w") as handle:
        handle.write(reference_page())
    print(f"wrote {target}")
