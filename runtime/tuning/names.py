"""The names the tuning API accepts: block parameters, workspace parameters, signals.

Indexed once per server (the model's structure does not change while it runs), so a
request resolves a name with a dict lookup, and an unknown one gets the nearest names.
"""
from __future__ import annotations

from typing import Any

from ..build.model import Model
from ..api.errors import GraphError, suggest
from .replies import ApiError


class Names:
    def __init__(self, model: Model):
        self.model = model
        self.block_params: dict[str, tuple] = {}  # 'block.param' -> (cb, pname, decl)
        for cb in model.blocks:
            for pname, decl in cb.block.params.items():
                self.block_params[f"{cb.path}.{pname}"] = (cb, pname, decl)
        self.signals = {s.name: s for s in model.watchable_signals()}

    def lookup(self, name: Any) -> tuple:
        """('block', cb, pname, decl) or ('workspace', entry); ApiError 404 otherwise."""
        if not isinstance(name, str) or len(name) > 200:
            raise ApiError(400, "a parameter name must be a string of at most 200 "
                                "characters", hint="'block.param' or a workspace name")
        try:
            ref = self.model.names.lookup(name)  # the one resolution of a name
        except GraphError as exc:
            raise ApiError(404, exc.message, name=name, hint=exc.hint) from None
        if ref.is_workspace:
            return ("workspace", ref.entry)
        return ("block",) + self.block_params[name]

    @staticmethod
    def current(found: tuple) -> Any:
        """The live value of a parameter found by lookup()."""
        if found[0] == "workspace":
            return found[1].value
        return getattr(found[1].block, found[2])

    def signal(self, name: str) -> Any:
        info = self.signals.get(name)
        if info is None:
            raise ApiError(404, f"no signal '{name}'", name=name,
                           hint=suggest(name, self.signals, "'block.port'"))
        return info
