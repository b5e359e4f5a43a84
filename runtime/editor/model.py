"""The graph editor's document: one graph file's YAML text, edited in place.

Every edit (add, delete or rename a block, set a parameter, a rate, a link, a position)
replaces only the text it changes, found through PyYAML's node marks as the tuning Save
does (runtime/tuning/save.py), so the user's comments, key order and formatting stay for
everything else. The text is the state: undo and redo are earlier and later texts, and
the view (blocks, ports, links, the compiler's messages) is read from it after each edit.
"""
from __future__ import annotations

import difflib
import inspect
import math
import os
import re
import tempfile
from dataclasses import dataclass
from typing import Any

import yaml

from ..api import registry
from ..api.block import PORT_KINDS
from ..api.errors import GraphError
from ..build import graph as graphfile
from ..build import yamldoc
from ..build.compiler import compile_file
from ..build.flatten import kinds_connect
from ..tuning.save import _end, _get, _line_end
from ..tuning.yaml_values import flow

EMPTY_GRAPH = "servolink: 1\nname: {name}\nblocks:\nlinks:\n"
_SIMPLE_REFERENCE = re.compile(r"\$[A-Za-z_][A-Za-z0-9_]*\Z")


def summary(cls: type) -> str:
    """A block's summary: the first sentence of its docstring's first paragraph."""
    paragraph = " ".join(cls.doc().split("\n\n", 1)[0].split())
    end = paragraph.find(". ")
    return paragraph if end < 0 else paragraph[:end + 1]


def palette() -> list[dict]:
    """Every registered block type with its family and summary."""
    return [{"type": name, "family": cls.family, "summary": summary(cls)}
            for name, cls in registry.all_blocks().items()]


def connectable_kinds() -> dict[str, list[str]]:
    """For each output port kind, the input kinds it may feed (the compiler's rule)."""
    return {out: [k for k in PORT_KINDS if kinds_connect(out, k)] for out in PORT_KINDS}


class _Typed(str):
    """YAML text the user typed, written as it is."""


def _checked_text(text: Any, name: str) -> str:
    text = str(text).strip()
    try:
        if "\n" in text or "\r" in text or text == "":
            raise yaml.YAMLError("one line")
        yaml.safe_load(text)
    except yaml.YAMLError:
        raise GraphError(f"'{name}': {text[:60]!r} is not one YAML value on one line",
                         hint="a number, [a, b], {key: value}, \"text\" or $name") from None
    return text


def value_text(value: Any) -> str:
    """YAML text for a value from the page: a string starting with '$' is a workspace
    reference or expression, written as it is (quoted when it is more than `$name`)."""
    if isinstance(value, _Typed):
        return str(value)
    if isinstance(value, str) and value.startswith("$") and not value.startswith("$$"):
        if _SIMPLE_REFERENCE.match(value):
            return value
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return flow(value)


@dataclass
class Edit:
    start: int
    end: int
    text: str


class _Text:
    """One version of the text with its node tree, and the edits planned on it."""

    def __init__(self, text: str):
        self.text = text
        self.newline = "\r\n" if "\r\n" in text else "\n"
        loader = yaml.SafeLoader(text)
        try:
            self.root = loader.get_single_node()
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            raise GraphError(f"the file is not valid YAML ({getattr(exc, 'problem', exc)})",
                             line=mark.line + 1 if mark else None,
                             hint="fix it in a text editor; the editor edits a graph that "
                                  "reads") from None
        finally:
            loader.dispose()
        self.edits: list[Edit] = []

    def top(self, key: str) -> tuple[yaml.Node, yaml.Node] | None:
        return _get(self.root, key)

    def result(self) -> str:
        text = self.text
        for edit in sorted(self.edits, key=lambda e: (e.start, e.end), reverse=True):
            text = text[:edit.start] + edit.text + text[edit.end:]
        return text

    # -- mappings ---------------------------------------------------------------------
    def put(self, owner_key: yaml.Node | None, mapping: yaml.Node | None, key: str,
            text: str) -> None:
        """`key: text` in `mapping` (the value of `owner_key`; None: the document)."""
        found = _get(mapping, key)
        if found is not None:
            node = found[1]
            start, end = node.start_mark.index, _end(node, self.text)
            if start == end and self.text[start - 1:start] == ":":
                text = " " + text  # an empty value right after 'key:'
            if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)) \
                    and not node.flow_style:
                start = self._after_key(found[0])
                text = " " + text
            self.edits.append(Edit(start, end, text))
            return
        self.add(owner_key, mapping, key, text)

    def _after_key(self, key_node: yaml.Node) -> int:
        """Just after the ':' that follows a key."""
        return self.text.index(":", key_node.end_mark.index) + 1

    def add(self, owner_key: yaml.Node | None, mapping: yaml.Node | None, key: str,
            text: str) -> None:
        entry = f"{key}: {text}"
        if mapping is None or self._is_null(mapping):
            if owner_key is None:  # an empty document
                self.edits.append(Edit(len(self.text), len(self.text), entry + self.newline))
                return
            indent = owner_key.start_mark.column + 2
            start = mapping.start_mark.index if mapping is not None else owner_key.end_mark.index
            end = _end(mapping, self.text) if mapping is not None else start
            if owner_key.start_mark.column == 0:
                self.edits.append(Edit(self._after_key(owner_key), end,
                                       self.newline + " " * indent + entry))
            else:
                self.edits.append(Edit(start, end, ("" if start < end else " ")
                                       + "{" + entry + "}"))
            return
        if not isinstance(mapping, yaml.MappingNode):
            raise GraphError(f"'{key}' cannot be added: its place is not a mapping",
                             line=mapping.start_mark.line + 1)
        if mapping.flow_style:
            if mapping.value:
                at = _end(mapping.value[-1][1], self.text)
                self.edits.append(Edit(at, at, ", " + entry))
            else:
                at = mapping.end_mark.index - 1
                self.edits.append(Edit(at, at, entry))
            return
        column = mapping.value[0][0].start_mark.column
        at = _line_end(self.text, _end(mapping.value[-1][1], self.text))
        self.edits.append(Edit(at, at, self.newline + " " * column + entry))

    @staticmethod
    def _is_null(node: yaml.Node) -> bool:
        return isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:null"

    def remove(self, mapping: yaml.Node, key: str) -> None:
        """Take `key` and its value out of a mapping (its whole lines in block style)."""
        index = next(i for i, (k, _) in enumerate(mapping.value) if k.value == key)
        key_node, value = mapping.value[index]
        if mapping.flow_style:
            start, end = key_node.start_mark.index, _end(value, self.text)
            if index + 1 < len(mapping.value):
                end = mapping.value[index + 1][0].start_mark.index
            elif index > 0:
                start = _end(mapping.value[index - 1][1], self.text)
            self.edits.append(Edit(start, end, ""))
            return
        if len(mapping.value) == 1:
            self.edits.append(Edit(mapping.start_mark.index, _end(value, self.text), "{}"))
            return
        self._remove_lines(key_node.start_mark.index, _end(value, self.text))

    def _remove_lines(self, start: int, end: int) -> None:
        line_start = self.text.rfind("\n", 0, start) + 1
        stop = _line_end(self.text, end)
        stop += len(self.newline) if stop < len(self.text) else 0
        self.edits.append(Edit(line_start, stop, ""))

    # -- sequences --------------------------------------------------------------------
    def append_item(self, owner_key: yaml.Node, sequence: yaml.Node | None, text: str) -> None:
        if sequence is None or self._is_null(sequence):
            indent = " " * (owner_key.start_mark.column + 2)
            end = _end(sequence, self.text) if sequence is not None else owner_key.end_mark.index
            self.edits.append(Edit(self._after_key(owner_key), end,
                                   self.newline + indent + "- " + text))
            return
        if sequence.flow_style:
            if sequence.value:
                at = _end(sequence.value[-1], self.text)
                self.edits.append(Edit(at, at, ", " + text))
            else:
                at = sequence.end_mark.index - 1
                self.edits.append(Edit(at, at, text))
            return
        first = sequence.value[0]
        line_start = self.text.rfind("\n", 0, first.start_mark.index) + 1
        prefix = self.text[line_start:first.start_mark.index]
        at = _line_end(self.text, _end(sequence.value[-1], self.text))
        self.edits.append(Edit(at, at, self.newline + prefix + text))

    def remove_item(self, sequence: yaml.Node, index: int) -> None:
        item = sequence.value[index]
        if sequence.flow_style:
            start, end = item.start_mark.index, _end(item, self.text)
            if index + 1 < len(sequence.value):
                end = sequence.value[index + 1].start_mark.index
            elif index > 0:
                start = _end(sequence.value[index - 1], self.text)
            self.edits.append(Edit(start, end, ""))
        elif len(sequence.value) == 1:
            self.edits.append(Edit(sequence.start_mark.index, _end(item, self.text), "[]"))
        else:
            self._remove_lines(item.start_mark.index, _end(item, self.text))

    def replace(self, node: yaml.Node, text: str) -> None:
        self.edits.append(Edit(node.start_mark.index, _end(node, self.text), text))


def _link_text(source: str, destinations: list[str]) -> str:
    return f"{source} -> {', '.join(destinations)}"


def _loaded(node: yaml.Node) -> Any:
    return yaml.SafeLoader("").construct_document(node) if node is not None else None


class GraphDocument:
    """A graph file being edited: its text, its history, its view."""

    def __init__(self, path: str):
        self.path = os.path.abspath(path)
        self.shown = yamldoc.shown_path(path)  # as the user gave it, as messages name it
        self.exists = os.path.exists(self.path)
        if self.exists:
            with open(self.path, "rb") as handle:
                self.saved = handle.read().decode("utf-8")
        else:
            self.saved = ""
            self._initial = EMPTY_GRAPH.format(name=self._name())
        if self.exists and not self.saved.strip():  # an empty file: an empty graph
            self._initial = EMPTY_GRAPH.format(name=self._name())
        self.text = self.saved if self.exists and self.saved.strip() else self._initial
        self.undo_stack: list[str] = []
        self.redo_stack: list[str] = []

    def _name(self) -> str:
        name = os.path.splitext(os.path.basename(self.path))[0]
        return name if graphfile.NAME.match(name) else "graph"

    # -- history ----------------------------------------------------------------------
    def _commit(self, text: str) -> None:
        if text != self.text:
            self.undo_stack.append(self.text)
            self.redo_stack.clear()
            self.text = text

    def undo(self) -> None:
        if self.undo_stack:
            self.redo_stack.append(self.text)
            self.text = self.undo_stack.pop()

    def redo(self) -> None:
        if self.redo_stack:
            self.undo_stack.append(self.text)
            self.text = self.redo_stack.pop()

    @property
    def dirty(self) -> bool:
        return self.text != self.saved

    # -- edits ------------------------------------------------------------------------
    def apply(self, op: dict[str, Any]) -> None:
        """One edit from the page: {"op": name, ...its fields}."""
        name = op.get("op")
        method = getattr(self, f"_op_{name}", None) if isinstance(name, str) else None
        if method is None:
            raise GraphError(f"unknown edit {name!r}")
        doc = _Text(self.text)
        if not isinstance(doc.root, yaml.MappingNode):
            raise GraphError("the file is not a mapping of keys: edit it by hand first",
                             file=self.shown, line=1)
        fields = {k: v for k, v in op.items() if k != "op"}
        try:
            inspect.signature(method).bind(doc, **fields)
        except TypeError as exc:
            raise GraphError(f"edit '{name}': {exc}") from None
        for key in ("name", "new_name", "block", "param", "source", "destination"):
            if key in fields and not isinstance(fields[key], str) and \
                    not (key == "block" and fields[key] is None):
                raise GraphError(f"edit '{name}': '{key}' must be a string")
        method(doc, **fields)
        self._commit(doc.result())

    def refresh(self) -> None:
        """Read the file again when it changed on disk (the tuning view's Save) and
        nothing is edited here; with edits here, saving refuses instead."""
        if not self.exists or self.dirty:
            return
        try:
            with open(self.path, "rb") as handle:
                disk = handle.read().decode("utf-8")
        except OSError:
            return
        if disk != self.saved:
            self.saved = self.text = disk
            self.undo_stack.clear()
            self.redo_stack.clear()

    def _blocks(self, doc: _Text) -> tuple[yaml.Node, yaml.Node | None]:
        found = doc.top("blocks")
        if found is None:
            raise GraphError("the file has no 'blocks:'", file=self.shown)
        return found

    def _block(self, doc: _Text, name: str) -> tuple[yaml.Node, yaml.Node]:
        found = _get(self._blocks(doc)[1], name)
        if found is None:
            raise GraphError(f"no block '{name}' in the graph")
        return found

    def _op_add_block(self, doc: _Text, name: str, type: str | None = None,
                      subsystem: str | None = None) -> None:
        if not isinstance(name, str) or not graphfile.NAME.match(name):
            raise GraphError(f"block name {name!r} is not a name",
                             hint="letters, digits and underscores, not starting with a digit")
        key, blocks = self._blocks(doc)
        if _get(blocks, name) is not None:
            raise GraphError(f"there is already a block '{name}'", hint="choose another name")
        if type is not None:
            registry.get(type)  # an unknown type: the registry's message
            body = "{type: " + type + "}"
        else:
            body = "{subsystem: " + flow(subsystem) + "}"
        doc.add(key, blocks, name, body)

    def _op_delete_block(self, doc: _Text, name: str) -> None:
        self._block(doc, name)
        doc.remove(self._blocks(doc)[1], name)
        self._rewrite_links(doc, lambda end: None if end.block == name else end)
        self._drop_position(doc, name)

    def _op_rename_block(self, doc: _Text, name: str, new_name: str) -> None:
        key_node, _ = self._block(doc, name)
        if not isinstance(new_name, str) or not graphfile.NAME.match(new_name):
            raise GraphError(f"block name {new_name!r} is not a name",
                             hint="letters, digits and underscores, not starting with a digit")
        if new_name != name and _get(self._blocks(doc)[1], new_name) is not None:
            raise GraphError(f"there is already a block '{new_name}'")
        doc.replace(key_node, new_name)
        self._rewrite_links(doc, lambda end: graphfile.Endpoint(new_name, end.port)
                            if end.block == name else end)
        layout = doc.top("layout")
        found = _get(layout[1], name) if layout else None
        if found is not None:
            doc.replace(found[0], new_name)

    def _op_set_param(self, doc: _Text, block: str, param: str, value: Any = None,
                      text: str | None = None) -> None:
        """A block's parameter: `value` (JSON from a control), or `text` as the user
        typed it (YAML: a list, `$name`, an expression); neither: back to the default."""
        key_node, body = self._block(doc, block)
        self._check_param(doc, block, body, param)
        params = _get(body, "params")
        if text is not None:
            value = _Typed(_checked_text(text, param))
        if value is None:  # back to the block's default
            if params is not None and _get(params[1], param) is not None:
                doc.remove(params[1], param)
            return
        if params is None:
            doc.add(key_node, body, "params", "{" + f"{param}: {value_text(value)}" + "}")
        else:
            doc.put(params[0], params[1], param, value_text(value))

    def _check_param(self, doc: _Text, block: str, body: yaml.Node, param: str) -> None:
        type_node = _get(body, "type")
        if type_node is None:
            return  # a subsystem instance: its workspace parameters (checked on compile)
        cls = registry.get(type_node[1].value)
        if param not in cls.params:
            raise GraphError(f"unknown parameter '{param}' of {cls.type_name}", path=block)

    def _op_set_rate(self, doc: _Text, block: str | None, value: Any) -> None:
        """A block's `rate:` (None: the graph's own)."""
        if block is None:
            owner, mapping = None, doc.root
        else:
            owner, mapping = self._block(doc, block)
        if value in (None, ""):
            if _get(mapping, "rate") is not None:
                doc.remove(mapping, "rate")
            return
        doc.put(owner, mapping, "rate", value_text(value))

    def _op_set_workspace(self, doc: _Text, name: str, value: Any = None,
                          text: str | None = None) -> None:
        """A workspace parameter under `parameters:` (added if absent; None removes it)."""
        if not graphfile.NAME.match(str(name)):
            raise GraphError(f"workspace parameter name {name!r} is not a name",
                             hint="letters, digits and underscores, not starting with a digit")
        if text is not None:
            value = _Typed(_checked_text(text, name))
        found = doc.top("parameters")
        if value is None:
            if found and _get(found[1], name) is not None:
                doc.remove(found[1], name)
            return
        if found is None:
            blocks_key = self._blocks(doc)[0]
            at = doc.text.rfind("\n", 0, blocks_key.start_mark.index) + 1
            doc.edits.append(Edit(at, at, f"parameters:{doc.newline}  {name}: "
                                  f"{value_text(value)}{doc.newline}"))
            return
        doc.put(found[0], found[1], name, value_text(value))

    def _op_add_link(self, doc: _Text, source: str, destination: str) -> None:
        for text in (source, destination):
            if not graphfile.ENDPOINT.match(text):
                raise GraphError(f"'{text}' is not 'block.port'")
        if any(str(link.destination) == destination for link in self.links(doc)):
            raise GraphError(f"'{destination}' already has a link",
                             hint="an input is driven by one output: delete that link first")
        found = doc.top("links")
        if found is None:
            at = len(doc.text)
            lead = "" if doc.text.endswith("\n") else doc.newline
            doc.edits.append(Edit(at, at, f"{lead}links:{doc.newline}  - "
                                  f"{_link_text(source, [destination])}{doc.newline}"))
            return
        doc.append_item(found[0], found[1], _link_text(source, [destination]))

    def _op_delete_link(self, doc: _Text, source: str, destination: str) -> None:
        self._rewrite_links(doc, lambda end: end, drop=(source, destination))

    def _op_move(self, doc: _Text, block: str, x: float, y: float) -> None:
        self._block(doc, block)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (x, y)):
            raise GraphError(f"a position is two numbers, not {x!r:.20}, {y!r:.20}")
        position = flow([round(float(x)), round(float(y))])
        found = doc.top("layout")
        if found is None:
            at = len(doc.text)
            lead = "" if doc.text.endswith("\n") else doc.newline
            doc.edits.append(Edit(at, at, f"{lead}layout:{doc.newline}  {block}: {position}"
                                  f"{doc.newline}"))
            return
        doc.put(found[0], found[1], block, position)

    def _drop_position(self, doc: _Text, name: str) -> None:
        found = doc.top("layout")
        if found and _get(found[1], name) is not None:
            doc.remove(found[1], name)

    # -- links ------------------------------------------------------------------------
    def links(self, doc: _Text | None = None) -> list[graphfile.LinkSpec]:
        doc = doc or _Text(self.text)
        found = doc.top("links")
        links = []
        if found and isinstance(found[1], yaml.SequenceNode):
            for item in found[1].value:
                try:
                    links.extend(graphfile.parse_link(_loaded(item), "", item.start_mark.line + 1))
                except GraphError:
                    continue  # the compiler names it
        return links

    def _rewrite_links(self, doc: _Text, change, drop: tuple[str, str] | None = None) -> None:
        """Rewrite each link item whose endpoints `change` maps elsewhere (None: gone), or
        that holds the link `drop`; an item left with no destination is removed."""
        found = doc.top("links")
        if not found or not isinstance(found[1], yaml.SequenceNode):
            return
        sequence = found[1]
        removed = []
        for index, item in enumerate(sequence.value):
            try:
                parsed = graphfile.parse_link(_loaded(item), "", 0)
            except GraphError:
                continue
            source = change(parsed[0].source)
            destinations = [change(link.destination) for link in parsed]
            if drop is not None:
                destinations = [d for d in destinations
                                if (str(parsed[0].source), str(d)) != drop]
            destinations = [d for d in destinations if d is not None]
            kept = [str(d) for d in destinations]
            if source is None or not kept:
                removed.append(index)
            elif str(source) != str(parsed[0].source) or \
                    kept != [str(link.destination) for link in parsed]:
                doc.replace(item, _link_text(str(source), kept))
        if removed and len(removed) == len(sequence.value):
            doc.edits.append(Edit(sequence.start_mark.index, sequence.end_mark.index, "[]")
                             if sequence.flow_style else
                             Edit(doc._after_key(found[0]), _end(sequence, doc.text), ""))
            return
        for index in removed:
            doc.remove_item(sequence, index)

    # -- the view ---------------------------------------------------------------------
    def diff(self) -> str:
        name = os.path.basename(self.path)
        return "".join(difflib.unified_diff(
            self.saved.splitlines(keepends=True), self.text.splitlines(keepends=True),
            f"{name} (on disk)" if self.exists else "(new file)", f"{name} (edited)"))

    def save(self) -> dict:
        """Write the text to the file (atomically; the old file kept as FILE.bak)."""
        if self.exists:
            with open(self.path, "rb") as handle:
                if handle.read().decode("utf-8") != self.saved:
                    raise GraphError("the file changed on disk since it was opened",
                                     file=self.shown,
                                     hint="nothing was written; open it again")
            backup = self.path + ".bak"
            with open(backup, "wb") as out:
                out.write(self.saved.encode("utf-8"))
        else:
            backup = None
        folder = os.path.dirname(self.path)
        handle, temp = tempfile.mkstemp(prefix="." + os.path.basename(self.path) + ".",
                                        suffix=".saving", dir=folder)
        with os.fdopen(handle, "wb") as out:
            out.write(self.text.encode("utf-8"))
        os.replace(temp, self.path)
        self.saved, self.exists = self.text, True
        return {"file": self.path, "backup": backup}

    def compile(self) -> tuple[Any, list[dict]]:
        """Compile the text as it is now (as the file would be); the model, or None, and
        the compiler's message placed on the block or link it names."""
        folder = os.path.dirname(self.path)
        handle, temp = tempfile.mkstemp(prefix="." + os.path.basename(self.path) + ".",
                                        suffix=".editing.yaml", dir=folder)
        try:
            with os.fdopen(handle, "wb") as out:
                out.write(self.text.encode("utf-8"))
            return compile_file(temp), []
        except GraphError as exc:
            return None, [self._place(exc, yamldoc.shown_path(temp))]
        except yaml.YAMLError as exc:
            return None, [{"text": f"{self.shown}: {exc}",
                           "block": None, "link": None}]
        finally:
            os.unlink(temp)

    def _place(self, exc: GraphError, temp_shown: str) -> dict:
        shown = self.shown
        in_this_file = exc.file in (None, temp_shown)
        if exc.file == temp_shown:
            exc.file = shown
        text = str(exc).replace(temp_shown, shown)
        block = exc.path.split("/")[0] if exc.path and not exc.path.startswith("--") else None
        link = None
        try:
            doc = _Text(self.text)
        except GraphError:  # not YAML: the message has the line
            in_this_file = False
        if in_this_file and exc.line:
            found = doc.top("links")
            if found and isinstance(found[1], yaml.SequenceNode):
                for item in found[1].value:
                    if item.start_mark.line + 1 == exc.line:
                        parsed = graphfile.parse_link(_loaded(item), "", 0)
                        link = [[str(p.source), str(p.destination)] for p in parsed]
            blocks = doc.top("blocks")
            if block is None and link is None and blocks and \
                    isinstance(blocks[1], yaml.MappingNode):
                for key, body in blocks[1].value:
                    last = doc.text.count("\n", 0, _end(body, doc.text)) + 1
                    if key.start_mark.line + 1 <= exc.line <= last:
                        block = key.value
        return {"text": text, "block": block, "link": link}

    def view(self) -> dict:
        """What the page draws: blocks with ports and parameters, links, the graph's
        settings, positions kept in `layout:`, and the compiler's messages."""
        model, messages = self.compile()
        try:
            doc = _Text(self.text)
        except GraphError:  # not YAML: nothing to draw, the message says where
            doc = _Text("{}")
        data = _loaded(doc.root) if doc.root is not None else {}
        data = data if isinstance(data, dict) else {}
        blocks = []
        for name, body in (data.get("blocks") or {}).items():
            blocks.append(self._block_view(str(name), body if isinstance(body, dict) else {},
                                           model))
        # a subsystem file's own ports: small boxes its links start or end at
        for port in data.get("inputs") or []:
            blocks.append({"name": str(port), "io": "input", "summary": "an input of this graph",
                           "inputs": [], "outputs": [{"name": "", "kind": "any"}],
                           "params": {}, "declarations": []})
        for port in data.get("outputs") or []:
            blocks.append({"name": str(port), "io": "output", "summary": "an output of this "
                           "graph", "inputs": [{"name": "", "kind": "any"}], "outputs": [],
                           "params": {}, "declarations": []})
        layout = data.get("layout") if isinstance(data.get("layout"), dict) else {}
        return {
            "file": self.shown, "name": data.get("name"),
            "rate": data.get("rate"), "parameters": data.get("parameters") or {},
            "inputs": data.get("inputs") or [], "outputs": data.get("outputs") or [],
            "blocks": blocks,
            "links": [[str(link.source), str(link.destination)] for link in self.links(doc)],
            "positions": {k: v for k, v in layout.items() if isinstance(v, list)},
            "messages": messages, "compiles": model is not None, "dirty": self.dirty,
            "can_undo": bool(self.undo_stack), "can_redo": bool(self.redo_stack),
        }

    def _block_view(self, name: str, body: dict, model: Any) -> dict:
        params = body.get("params") if isinstance(body.get("params"), dict) else {}
        view: dict[str, Any] = {"name": name, "params": params, "rate": body.get("rate")}
        if "subsystem" in body:
            sub = os.path.normpath(os.path.join(os.path.dirname(self.path),
                                                str(body["subsystem"])))
            view.update(subsystem=str(body["subsystem"]), subsystem_file=sub,
                        declarations=[], summary="subsystem")
            try:
                spec = graphfile.parse_file(sub)
                view["inputs"] = [{"name": p, "kind": "any"} for p in spec.inputs]
                view["outputs"] = [{"name": p, "kind": "any"} for p in spec.outputs]
                view["declarations"] = [{"name": k, "kind": "workspace", "default": v,
                                         "accepted": "a value or $name"}
                                        for k, v in spec.parameters.items()]
            except GraphError:
                view["inputs"], view["outputs"] = [], []
            return view
        try:
            cls = registry.get(str(body.get("type")))
        except GraphError:
            view.update(type=body.get("type"), inputs=[], outputs=[], declarations=[],
                        summary="unknown block type")
            return view
        compiled = model.by_path.get(name) if model is not None else None
        if compiled is not None:
            ins, outs = compiled.block.input_ports(), compiled.block.output_ports()
        else:
            literal = {k: v for k, v in params.items()
                       if k in cls.params and "$" not in str(v)}
            ins, outs = cls.inputs, cls.outputs  # as declared, when no instance can be made
            for values in (literal, {}):  # ports may follow parameters (Sum's signs)
                try:
                    sample = cls(name, values)
                    ins, outs = sample.input_ports(), sample.output_ports()
                    break
                except Exception:  # noqa: BLE001, S112 - the compiler's message names it
                    continue
        view.update(type=cls.type_name, summary=summary(cls),
                    inputs=[{"name": p.name, "kind": p.kind, "optional": p.optional,
                             "units": p.units, "feedthrough": p.feedthrough} for p in ins],
                    outputs=[{"name": p.name, "kind": p.kind, "units": p.units}
                             for p in outs],
                    declarations=[decl.describe() for decl in cls.params.values()])
        return view
