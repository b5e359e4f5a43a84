"""The block library reference and the graph JSON Schema, both generated from the registry.

`python -m servolink.runtime.app.reference docs/blocks.md` rewrites the reference page;
tests/unit/runtime/app/test_reference.py fails when the committed page and the registry disagree.
"""
from __future__ import annotations

import hashlib
import json
import sys
from typing import Any

from servolink.codegen.emitter import emitter_for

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


def _literal(value: Any) -> str:
    if hasattr(value, "tolist"):
        value = value.tolist()
    return "none" if value is None else f"`{value!r}`"


def _value(decl: Any) -> str:
    return "(required)" if decl.required else _literal(decl.default)


def _kind(port) -> str:
    """The port's kind, with its dtype where it is not float ('scalar int')."""
    return port.kind if port.dtype == "float" else f"{port.kind} {port.dtype}"


def _input_name(port: Any) -> str:
    """The input column: the name, and for an optional input what it reads unconnected."""
    extra = f" (optional, default {_literal(port.default)})" if port.optional else ""
    return f"`{port.name}`{extra}"


def _feedthrough(block_cls: type[Block], port: Any) -> str:
    """The feedthrough column: the declared flag, unless the class computes feedthrough
    from its configuration (overrides feedthrough()); then the doc says how."""
    if block_cls.overrides("feedthrough"):
        rates = " and rates" if block_cls.overrides("configure_rates") else ""
        return f"depends on parameters{rates}: see doc"
    return "yes" if port.feedthrough else "no"


def block_reference(block_cls: type[Block]) -> str:
    ins, outs, dynamic = _ports(block_cls)
    emitter = emitter_for(block_cls)
    export = f"C export: yes (`{emitter.__name__}`)." if emitter else "C export: no."
    lines = [f"### {block_cls.type_name}", "", f"Family: `{block_cls.family}`. Default sample "
             f"time: `{block_cls.sample_time}`. {export}" +
             (" Ports follow parameters (shown for the defaults)." if dynamic else ""), "",
             block_cls.doc(), ""]
    if ins:
        lines += ["| input | kind | feedthrough | doc |", "|---|---|---|---|"]
        lines += [f"| {_input_name(p)} | {_kind(p)} | {_feedthrough(block_cls, p)} | {p.doc} |"
                  for p in ins]
        lines.append("")
    if outs:
        lines += ["| output | kind | doc |", "|---|---|---|"]
        lines += [f"| `{p.name}` | {_kind(p)} | {p.doc} |" for p in outs]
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
    """docs/blocks.md: servolink's own blocks (installed packages document their own)."""
    blocks = {n: c for n, c in registry.all_blocks().items() if registry.is_builtin(c)}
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


def _block_params_schema(cls: type[Block]) -> dict:
    """The `params:` of one block type: each parameter's schema from its declaration;
    bounds that follow a choice parameter (By) become one if/then per choice (the
    default choice also where the parameter is not written)."""
    params = {name: decl.json_schema() for name, decl in cls.params.items()}
    schema: dict[str, Any] = {"type": "object", "properties": params,
                              "additionalProperties": False}
    required = [name for name, decl in cls.params.items() if decl.required]
    if required:
        schema["required"] = required
    conditions = []
    for name, decl in cls.params.items():
        for ruler in sorted(decl.depends_on()):
            ruling = cls.params[ruler]
            for choice in ruling.choices:
                chosen: dict[str, Any] = {"properties": {ruler: {"const": choice}},
                                          "required": [ruler]}
                if choice == ruling.default:
                    chosen = {"anyOf": [chosen, {"not": {"required": [ruler]}}]}
                conditions.append({"if": chosen, "then": {"properties": {
                    name: decl.json_schema(choice)}}})
    if conditions:
        schema["allOf"] = conditions
    return schema


def json_schema() -> dict:
    """A JSON Schema (draft 2020-12) of graph files, with every block type's parameters."""
    # a time is a number or an exact fraction written as text ("1/30": docs/graph-format.md)
    time = {"anyOf": [{"type": "number"},
                      {"type": "string", "pattern": r"^\s*\d+\s*/\s*\d+\s*$"}]}
    rate = {"anyOf": [{"type": "number", "exclusiveMinimum": 0},
                      {"type": "string", "pattern": r"^\s*\d+\s*/\s*\d+\s*$"},
                      {"type": "array", "items": time, "minItems": 2, "maxItems": 2},
                      {"enum": ["inherit", "constant"]}]}
    variants = []
    for name, cls in registry.all_blocks().items():
        then: dict[str, Any] = {"properties": {"params": _block_params_schema(cls)}}
        if any(decl.required for decl in cls.params.values()):
            then["required"] = ["params"]
        variants.append({"if": {"properties": {"type": {"const": name}}, "required": ["type"]},
                         "then": then})
    block = {
        "type": "object", "additionalProperties": False,
        "properties": {
            "type": {"enum": list(registry.all_blocks())},
            "subsystem": {"type": "string", "description": "path of a graph file"},
            "params": {"type": "object"}, "rate": rate, "description": {"type": "string"},
            # a conditionally executed subsystem instance (docs/graph-format.md)
            "enable": {"type": ["object", "boolean"], "description":
                       "enabled subsystem: {states: held|reset, outputs: held|reset or per "
                       "output, initial: a number or per output}"},
            "trigger": {"type": ["object", "boolean"], "description":
                        "triggered subsystem: {edge: rising|falling|either, previous: "
                        "none|zero|positive|negative, initial: a number or per output}"}},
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
        "stop_time": {"type": "number", "minimum": 0},
        "layout": {"type": "object", "description": "block positions kept by servolink edit "
                   "(name: [x, y]); the compiler ignores them"},
    }
    assert set(top) == set(TOP_KEYS)
    defs: dict[str, Any] = {}
    block = _share_repeats(block, defs)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "servolink graph", "type": "object", "required": ["servolink", "blocks"],
            "additionalProperties": False, "properties": top,
            "$defs": {"block": block, **defs}}


_SHARED_SIZE = 2000  # characters of JSON from which a repeated subschema is shared
NAMED_SCHEMAS = ("properties", "patternProperties", "$defs")  # maps of name -> schema


def _share_repeats(schema: Any, defs: dict[str, Any]) -> Any:
    """The same schema with each large subschema that occurs more than once (the lo <= hi
    clauses of pairs with the same bounds, mostly) written once under $defs."""
    counts: dict[str, int] = {}

    def count(node: Any) -> None:
        if isinstance(node, dict):
            text = json.dumps(node, sort_keys=True)
            if len(text) >= _SHARED_SIZE:
                counts[text] = counts.get(text, 0) + 1
            for value in node.values():
                count(value)
        elif isinstance(node, list):
            for value in node:
                count(value)

    def share(node: Any, is_schema: bool = True) -> Any:
        if isinstance(node, dict):
            text = json.dumps(node, sort_keys=True)
            # a `properties` map holds schemas but is not one: it cannot become a $ref
            inner = {key: share(value, key not in NAMED_SCHEMAS) if is_schema else
                     share(value) for key, value in node.items()}
            if is_schema and counts.get(text, 0) > 1:
                name = f"shared{hashlib.sha1(text.encode()).hexdigest()[:10]}"
                defs.setdefault(name, inner)
                return {"$ref": f"#/$defs/{name}"}
            return inner
        if isinstance(node, list):
            return [share(value) for value in node]
        return node

    count(schema)
    return share(schema)


if __name__ == "__main__":
    target = sys.argv[1] if len(sys.argv) > 1 else "docs/blocks.md"
    with open(target, "w") as handle:
        handle.write(reference_page())
    print(f"wrote {target}")
