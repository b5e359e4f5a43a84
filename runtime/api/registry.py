"""The block registry: explicit, no source scanning.

Built-in families list their block classes in `BLOCKS` in their package's __init__;
third-party libraries register through the entry-point group ``servolink.blocks``, whose
entries point at a module (or object) with a `BLOCKS` sequence.
"""
from __future__ import annotations

import importlib
from importlib import metadata

from .block import Block
from .errors import GraphError, suggest

BUILTIN_FAMILIES = ("sources", "discrete", "control", "sinks", "vision", "stereo", "sim", "io",
                    "fmu")

_registry: dict[str, type[Block]] = {}
_loaded = False


def register(cls: type[Block]) -> type[Block]:
    """Add a block class; a second class with the same type name is a mistake."""
    # `abstract` is read from the class itself: a concrete block under an abstract base
    # inherits the attribute but is not abstract.
    if not (isinstance(cls, type) and issubclass(cls, Block)) or cls.__dict__.get("abstract"):
        raise TypeError(f"{cls!r} is not a concrete Block class")
    existing = _registry.get(cls.type_name)
    if existing is not None and existing is not cls:
        raise TypeError(f"block type {cls.type_name!r} is registered twice: "
                        f"{existing.__module__} and {cls.__module__}")
    _registry[cls.type_name] = cls
    return cls


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for family in BUILTIN_FAMILIES:
        module = importlib.import_module(f"servolink.blocks.{family}")
        for cls in module.BLOCKS:
            register(cls)
    for entry in metadata.entry_points(group="servolink.blocks"):
        for cls in entry.load().BLOCKS:
            register(cls)


def get(type_name: str) -> type[Block]:
    _load()
    try:
        return _registry[type_name]
    except KeyError:
        raise GraphError(f"unknown block type '{type_name}'",
                         hint=suggest(type_name, _registry, "one of the block types")) from None


def all_blocks() -> dict[str, type[Block]]:
    _load()
    return dict(sorted(_registry.items()))
