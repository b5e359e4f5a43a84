"""Live tuning (External Mode): the tuning server, its scheduler-side monitor, saving.

aiohttp is an optional dependency (the `tune` extra: `pip install -e '.[tune]'` in the
checkout, since servolink is not on PyPI); it is imported only
when a server is made, so the rest of servolink runs without it.
"""
from __future__ import annotations

from typing import Any

from ..api.errors import GraphError

INSTALL_HINT = ("install the servolink[tune] extra from the checkout (servolink is not on "
                "PyPI): pip install -e '.[tune]' in the checkout, or pip install aiohttp")


def require_aiohttp() -> None:
    """Raise a GraphError telling how to install aiohttp when it is missing."""
    try:
        import aiohttp  # noqa: F401
    except ImportError:
        raise GraphError("--tune needs the aiohttp package, which is not installed",
                         hint=INSTALL_HINT) from None


def __getattr__(name: str) -> Any:
    if name == "TuningServer":
        require_aiohttp()
        from .server import TuningServer
        return TuningServer
    raise AttributeError(name)


__all__ = ["TuningServer", "require_aiohttp"]
