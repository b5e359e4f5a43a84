"""Save tuned values back into the graph's YAML file, keeping its comments and layout.

Only the text of the values that changed is replaced: PyYAML's composer gives the exact
start and end of each value node in the original text, and the new value is spliced in
there, written in flow style (`[120, 255]`); every other byte of the file stays as it
was. Where a list or mapping keeps its shape, only the items that changed are replaced,
so comments between the items stay too.

Where a value goes (see docs/tuning-api.md, "Saving"):

- a top-level workspace parameter (`baseline_m`): its value under `parameters:`;
- a subsystem instance's workspace parameter (`detect_right.sat`): that instance's
  `params:` in the top-level file (the entry, or `params:` itself, is added if absent);
- a block parameter of a top-level block (`pid.P`): its value in the block's `params:`
  (added if absent).

Refused, with a message saying what to tune instead, and nothing written:

- a value that comes from a workspace parameter (`$gain`, `"$baseline_m * 2"`): saving a
  number there would silently cut the link, so tune the workspace parameter;
- anything written in a subsystem file (a block inside a subsystem, an instance nested
  in one): that file is read by every instance of the subsystem, so saving there would
  change all of them.

A value equal to what the file already gives is not a change, so saving every tunable
value is fine. The result is compiled before it replaces the file and must give exactly
the values of the original file with the tuned values set (as `--set` would); the old
file is kept as FILE.bak and the new one replaces it atomically.
"""
from __future__ import annotations

import difflib
import os
import shutil
import tempfile
from typing import Any

import yaml

from ..build import yamldoc
from ..build.compiler import compile_file
from ..api.errors import GraphError
from ..build.workspace import NAME_IN_TEXT
from .yaml_values import flow, plain, same

__all__ = ["save_tuned"]

# -- the edit plan ----------------------------------------------------------------------
class _Refused(GraphError):
    pass


def _get(mapping: yaml.Node | None, key: str) -> tuple[yaml.Node, yaml.Node] | None:
    if not isinstance(mapping, yaml.MappingNode):
        return None
    for key_node, value_node in mapping.value:
        if isinstance(key_node, yaml.ScalarNode) and key_node.value == key:
            return key_node, value_node
    return None


def _end(node: yaml.Node, text: str) -> int:
    """Where the node's own text ends (a block collection's end mark is the next token's
    start, past any comments; a block scalar's includes its trailing line breaks)."""
    if isinstance(node, yaml.ScalarNode):
        if node.style in ("|", ">"):
            return node.start_mark.index + len(
                text[node.start_mark.index:node.end_mark.index].rstrip())
        return node.end_mark.index
    if node.flow_style or not node.value:
        return node.end_mark.index
    last = node.value[-1]
    return _end(last[1] if isinstance(node, yaml.MappingNode) else last, text)


def _line_end(text: str, index: int) -> int:
    """The index of the line break that ends the line holding `index` (or the text end)."""
    pos = text.find("\n", index)
    if pos < 0:
        return len(text)
    return pos - 1 if pos > 0 and text[pos - 1] == "\r" else pos


def _bound(node: yaml.Node) -> str | None:
    """The first workspace reference written in a node's scalars, if any."""
    if isinstance(node, yaml.ScalarNode):
        if node.tag == "tag:yaml.org,2002:str" and "$" in node.value \
                and not node.value.startswith("$$"):
            match = NAME_IN_TEXT.search(node.value)
            return match.group(1) if match else node.value
        return None
    items = node.value if isinstance(node, yaml.SequenceNode) else \
        [v for _, v in node.value]
    for item in items:
        found = _bound(item)
        if found:
            return found
    return None


def _first_ref(raw: Any) -> str | None:
    """The first workspace name a raw (unevaluated) value refers to, if any."""
    if isinstance(raw, str):
        if "$" not in raw or raw.startswith("$$"):
            return None
        match = NAME_IN_TEXT.search(raw)
        return match.group(1) if match else None
    items = raw.values() if isinstance(raw, dict) else raw if isinstance(raw, list) else ()
    for item in items:
        found = _first_ref(item)
        if found:
            return found
    return None


class _Editor:
    """Collects edits of one file's text as (start, end, new text), then applies them."""

    def __init__(self, text: str, file: str):
        self.text = text
        self.file = file
        self.newline = "\r\n" if "\r\n" in text else "\n"
        loader = yaml.SafeLoader(text)
        try:
            self.root = loader.get_single_node()
        finally:
            loader.dispose()
        self.edits: list[tuple[int, int, str]] = []
        self.additions: dict[int, tuple[yaml.Node, yaml.Node, dict[str, Any], bool]] = {}

    def line(self, node: yaml.Node) -> int:
        return node.start_mark.line + 1

    # replacing a value that is written
    def replace(self, name: str, key_node: yaml.Node, node: yaml.Node, old: Any,
                new: Any) -> None:
        self._edits(name, node, old, new, key_node.start_mark.column)

    def _edits(self, name: str, node: yaml.Node, old: Any, new: Any, key_column: int) -> None:
        if same(old, new):
            return
        if isinstance(node, yaml.SequenceNode) and isinstance(old, list) \
                and isinstance(new, list) and len(old) == len(new) == len(node.value):
            for item, o, n in zip(node.value, old, new):
                self._edits(name, item, o, n, -1)
            return
        if isinstance(node, yaml.MappingNode) and isinstance(old, dict) \
                and isinstance(new, dict) and list(old) == list(new) \
                and [k.value for k, _ in node.value] == list(old):
            for (_, item), key in zip(node.value, old):
                self._edits(name, item, old[key], new[key], -1)
            return
        if _bound(node):
            written = self.text[node.start_mark.index:_end(node, self.text)].strip()
            refs = list(dict.fromkeys(NAME_IN_TEXT.findall(written)))
            names = ", ".join(f"'{n}'" for n in refs)
            shown = written if len(written) <= 50 else written[:47] + "..."
            raise _Refused(
                f"'{name}' is written as {shown}: it follows the workspace "
                f"parameter{'s' if len(refs) > 1 else ''} {names}", file=self.file,
                line=self.line(node),
                hint=f"tune {names} instead (saving a value here would cut the link), or "
                     "edit the file by hand")
        start, end = node.start_mark.index, _end(node, self.text)
        new_text = flow(new)
        if isinstance(node, (yaml.SequenceNode, yaml.MappingNode)) and not node.flow_style \
                and node.start_mark.column <= key_column:
            new_text = " " * (key_column + 2 - node.start_mark.column) + new_text
        if isinstance(node, yaml.ScalarNode) and start == end and start > 0 \
                and self.text[start - 1] == ":":
            new_text = " " + new_text  # an empty value right after 'key:'
        self.edits.append((start, end, new_text))

    # adding a key that is not written
    def add(self, block_key: yaml.Node, body: yaml.Node, key: str, value: Any) -> None:
        """Add `key: value` to the `params:` of the block whose body is `body`."""
        found = _get(body, "params")
        if found is not None and isinstance(found[1], yaml.MappingNode):
            target, wrap = found[1], False
        elif found is not None:  # 'params:' with no value (null)
            node = found[1]
            start, end = node.start_mark.index, _end(node, self.text)
            prefix = " " if start > 0 and self.text[start - 1] == ":" else ""
            self.edits.append((start, end, prefix + "{" + f"{flow(key)}: {flow(value)}" + "}"))
            return
        else:
            target, wrap = body, True
        entry = self.additions.setdefault(id(target), (block_key, target, {}, wrap))
        entry[2][key] = value

    def _insertions(self) -> None:
        for block_key, target, items, wrap in self.additions.values():
            pairs = [f"{flow(k)}: {flow(v)}" for k, v in items.items()]
            if target.flow_style:
                text = "{" + ", ".join(pairs) + "}" if wrap else ", ".join(pairs)
                if wrap:
                    text = f"params: {text}"
                if target.value:
                    at = _end(target.value[-1][1], self.text)
                    self.edits.append((at, at, ", " + text))
                else:
                    at = target.end_mark.index - 1  # just before the '}'
                    self.edits.append((at, at, text))
                continue
            column = target.value[0][0].start_mark.column
            at = _line_end(self.text, _end(target.value[-1][1], self.text))
            nl = self.newline
            if wrap:
                step = max(column - block_key.start_mark.column, 2)
                text = nl + " " * column + "params:" + "".join(
                    nl + " " * (column + step) + p for p in pairs)
            else:
                text = "".join(nl + " " * column + p for p in pairs)
            self.edits.append((at, at, text))

    def result(self) -> tuple[str, list[tuple[int, int, str]]]:
        self._insertions()
        edits = sorted(self.edits, key=lambda e: (e[0], e[1]), reverse=True)
        text = self.text
        limit = len(text) + 1
        for start, end, new in edits:
            if end > limit:  # pragma: no cover - the plan never overlaps
                raise GraphError("internal error: overlapping edits while saving")
            text = text[:start] + new + text[end:]
            limit = start
        return text, sorted(self.edits)


# -- saving -----------------------------------------------------------------------------
def _current(model, name: str) -> Any:
    if name in model.workspace:
        return model.workspace_value(model.workspace[name])
    path, _, pname = name.rpartition(".")
    return getattr(model.by_path[path].block, pname)


def _check_name(model, name: str) -> None:
    try:
        model.names.lookup(name)
    except GraphError as exc:
        raise GraphError(f"{exc.message} in {yamldoc.shown_path(model.file)}",
                         hint=exc.hint) from None


def _plan(editor: _Editor, base, name: str, old: Any, new: Any) -> None:
    """Add the edits that save `name` = `new` (now `old`) to the editor, or refuse."""
    file = editor.file
    blocks = _get(editor.root, "blocks")[1]
    if name in base.workspace:
        entry = base.workspace[name]
        instance, dot, pname = name.rpartition(".")
        if not dot:  # a top-level workspace parameter
            key, node = _get(_get(editor.root, "parameters")[1], name)
            editor.replace(name, key, node, old, new)
            return
        if "/" in instance:
            outer = instance.split("/")[0]
            raise _Refused(
                f"'{name}' belongs to the instance '{instance}', which is declared in a "
                f"subsystem file ({yamldoc.shown_path(entry.scope.file if entry.scope else '')}"
                f" or one it includes); saving it there would change it in every instance "
                f"of '{outer}'", file=file,
                hint=f"bind it to a workspace parameter of '{outer}' ($name in that file's "
                     f"params:) and tune '{outer}.<name>'")
        block_key, body = _get(blocks, instance)
        params = _get(body, "params")
        written = _get(params[1], pname) if params else None
        if written:
            editor.replace(name, written[0], written[1], old, new)
        else:
            editor.add(block_key, body, pname, new)
        return
    path, _, pname = name.rpartition(".")
    cb = base.by_path[path]
    if cb.inserted:
        raise _Refused(f"'{name}' belongs to an automatic rate transition, which is not "
                       "written in the file", file=file,
                       hint="it takes its values from the graph; nothing to save")
    if "/" in path:
        instance = path.rsplit("/", 1)[0]
        raw = cb.param_sources.get(pname, (None,))[0]
        ref = _first_ref(raw)
        where = cb.param_sources[pname][2] if pname in cb.param_sources else cb.where
        if ref:
            return_msg = f"'{name}' is written {plain(raw)!r:.60} in the subsystem file: " \
                         f"it follows the workspace parameter '{instance}.{ref}'"
            hint = f"tune '{instance}.{ref}' instead (it is saved in the instance's params:)"
        else:
            return_msg = f"'{name}' is written in a subsystem file, which every instance " \
                         "of the subsystem reads: saving it there would change every instance"
            hint = ("to tune it per instance, declare a workspace parameter in the "
                    "subsystem's parameters:, write $name here, and tune "
                    f"'{instance}.<name>'")
        raise _Refused(return_msg, file=yamldoc.shown_path(where.file), line=where.line,
                       hint=hint)
    block_key, body = _get(blocks, path)
    params = _get(body, "params")
    written = _get(params[1], pname) if params else None
    if written:
        editor.replace(name, written[0], written[1], old, new)
    else:
        editor.add(block_key, body, pname, new)


class _Changed:
    """The base model's values with changes in force, as --set would give them: planned
    on the base model (each value validated once by its block), not compiled again."""

    def __init__(self, base, changes: dict[str, Any]):
        self.base = base
        plan = base.plan_changes(changes, require_tunable=False) if changes else None
        self.blocks = {cb.path: values for cb, values in plan.blocks.items()} if plan else {}
        self.workspace = plan.workspace_values if plan and plan.workspace_values else {
            name: base.workspace_value(entry) for name, entry in base.workspace.items()}

    def value(self, name: str) -> Any:
        if name in self.workspace:
            return self.workspace[name]
        path, _, pname = name.rpartition(".")
        if pname in self.blocks.get(path, {}):
            return self.blocks[path][pname]
        return getattr(self.base.by_path[path].block, pname)

    def differences(self, got) -> list[str]:
        """The names whose value in `got` (the saved file, compiled) is not this one."""
        diffs = []
        for cb in self.base.blocks:
            other = got.by_path.get(cb.path)
            if other is None:
                diffs.append(cb.path)
                continue
            for pname in cb.block.params:
                if not same(self.value(f"{cb.path}.{pname}"), getattr(other.block, pname)):
                    diffs.append(f"{cb.path}.{pname}")
        for name in self.base.workspace:
            if name not in got.workspace or not same(
                    self.workspace[name], got.workspace_value(got.workspace[name])):
                diffs.append(name)
        if len(got.blocks) != len(self.base.blocks):
            diffs.append("(the blocks)")
        return diffs


def _read(path: str) -> str:
    yamldoc.load_file(path)  # the same checks and messages as the compiler's
    with open(path, "rb") as handle:
        return handle.read().decode("utf-8")


def save_tuned(model, graph_file: str | None = None,
               values: dict[str, Any] | None = None, write: bool = True) -> dict[str, Any]:
    """Write tuned values into `graph_file` (default: the model's file).

    `values` maps full names to values (default: every tunable value of `model`). Returns
    {"file", "backup", "changed"}; `backup` is None when nothing changed (nothing is
    written then). With write=False the new text is made and checked the same way but not
    written, and the result has a "diff" too (a unified diff of the file's text: the
    page shows it before Save). Raises GraphError, writing nothing, when a value cannot be saved.
    """
    graph_file = os.path.abspath(graph_file or model.file)
    if values is None:
        values = {name: model.workspace_value(entry) if name in model.workspace else value
                  for name, entry, value in model.tunable_parameters()}
    values = {name: plain(value) for name, value in values.items()}
    # two compiles: the file as it is now (not the tuned model), and the saved text
    base = compile_file(graph_file)
    for name in values:
        _check_name(base, name)

    # workspace values written as numbers first; those written as `$name` or arithmetic
    # are a change only when they differ from what the new numbers give them
    bound = {n for n in values if n in base.workspace and _first_ref(base.workspace[n].raw)}
    ws_changes = {n: v for n, v in values.items() if n in base.workspace and n not in bound
                  and not same(v, _current(base, n))}
    trial = _Changed(base, ws_changes)
    ws_changes.update({n: values[n] for n in bound if not same(values[n], trial.value(n))})
    block_values = {n: v for n, v in values.items() if n not in base.workspace}
    expected = _Changed(base, {**ws_changes, **block_values})  # validates each value once
    block_changes = {n: v for n, v in block_values.items()
                     if not same(expected.value(n), trial.value(n))}
    changed = [n for n in values if n in ws_changes or n in block_changes]
    if not changed:
        return {"file": graph_file, "backup": None, "changed": [],
                **({} if write else {"diff": ""})}

    text = _read(graph_file)
    editor = _Editor(text, yamldoc.shown_path(graph_file))
    for name in changed:
        old = plain(trial.value(name) if name in block_changes or name in bound
                    else _current(base, name))
        _plan(editor, base, name, old, values[name])
    new_text, _ = editor.result()
    shown = yamldoc.shown_path(graph_file)
    diff = "".join(difflib.unified_diff(text.splitlines(keepends=True),
                                        new_text.splitlines(keepends=True),
                                        fromfile=shown, tofile=shown + " (tuned)"))

    folder = os.path.dirname(graph_file)
    handle, temp = tempfile.mkstemp(prefix="." + os.path.basename(graph_file) + ".",
                                    suffix=".saving.yaml", dir=folder)
    try:
        with os.fdopen(handle, "wb") as out:
            out.write(new_text.encode("utf-8"))
        try:
            got = compile_file(temp)
        except GraphError as exc:
            raise GraphError(f"the saved file would not load ({exc})", file=editor.file,
                             hint="nothing was written; please report this") from None
        diffs = expected.differences(got)
        if diffs:
            raise GraphError(f"the saved file would not hold the tuned values (differs in "
                             f"{', '.join(diffs[:5])})", file=editor.file,
                             hint="nothing was written; please report this")
        if _read(graph_file) != text:
            raise GraphError("the file changed on disk while saving", file=editor.file,
                             hint="nothing was written; save again")
        if not write:
            return {"file": graph_file, "backup": None, "changed": changed, "diff": diff}
        backup = graph_file + ".bak"
        shutil.copy2(graph_file, backup)
        shutil.copymode(graph_file, temp)
        os.replace(temp, graph_file)
    finally:
        if os.path.exists(temp):
            os.unlink(temp)
    return {"file": graph_file, "backup": backup, "changed": changed}
