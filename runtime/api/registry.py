"""The block registry: block classes are discovered, not listed.

Every module below the built-in package `servolink.blocks`, and below each package or
module that an installed distribution names in the entry-point group ``servolink.blocks``,
is imported; each concrete Block class defined there is registered under its type name.
A block's family is the package it is defined in.
"""
from __future__ import annotations

import importlib
import pkgutil
from importlib import metadata
from types import ModuleType

from .block import Block
from .errors import GraphError, suggest

BUILTIN_PACKAGE = "servolink.blocks"
ENTRY_POINT_GROUP = "servolink.blocks"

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


def blocks_in(module: ModuleType) -> list[type[Block]]:
    """The concrete block classes defined in a module (not those it imports)."""
    return [value for value in vars(module).values()
            if isinstance(value, type) and issubclass(value, Block)
            and value.__module__ == module.__name__ and not value.__dict__.get("abstract")]


def discover(package: str) -> list[type[Block]]:
    """Import a module, or a package and every module below it; their block classes."""
    root = importlib.import_module(package)
    modules = [root]
    if hasattr(root, "__path__"):
        for info in pkgutil.walk_packages(root.__path__, prefix=root.__name__ + "."):
            modules.append(importlib.import_module(info.name))
    return [cls for module in modules for cls in blocks_in(module)]


def _load() -> None:
    global _loaded
    if _loaded:
        return
    for cls in discover(BUILTIN_PACKAGE):
        register(cls)
    for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
        package = entry.value.partition(":")[0]
        try:
            classes = discover(package)
            for cls in classes:
                register(cls)
        except Exception as exc:  # noqa: BLE001 - someone else's package: say which
            owner = f" of {entry.dist.name} {entry.dist.version}" if entry.dist else ""
            raise GraphError(f"the block package '{package}' (entry point '{entry.name}'"
                             f"{owner}) cannot be loaded: {type(exc).__name__}: {exc}",
                             hint="fix it, or uninstall it (pip uninstall)") from exc
    _loaded = True


def is_builtin(cls: type[Block]) -> bool:
    """Whether a block class is one of servolink's own (not from an installed package)."""
    return cls.__module__.startswith(BUILTIN_PACKAGE + ".")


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
