"""Helpers shared by the emitters: elementwise access with scalar broadcasting and the
exact C mirrors of Python's min/max/clip tie rules."""
from __future__ import annotations

from typing import Any


def el(sig: Any, j: int) -> str:
    """Element j of a signal, a scalar standing for every element (numpy broadcasting)."""
    return sig[j] if sig.width > 1 else str(sig)


def py_min_max(u: str, lo: str, hi: str) -> str:
    """Python's min(max(u, lo), hi) on floats: max keeps u unless lo > u, min keeps its
    first argument unless hi < it (so ties and NaN behave as in CPython)."""
    m = f"(({lo}) > ({u}) ? ({lo}) : ({u}))"
    return f"(({hi}) < {m} ? ({hi}) : {m})"


def np_clip(u: str, lo: str, hi: str) -> str:
    """numpy.clip(u, lo, hi) elementwise (numpy 2: a tie keeps u, NaN stays NaN)."""
    m = f"(({u}) < ({lo}) ? ({lo}) : ({u}))"
    return f"({m} > ({hi}) ? ({hi}) : {m})"


def widths_equal(emitter: Any, widths: list[int], what: str) -> int:
    """The common width of elementwise inputs (scalars broadcast); raise if they clash."""
    vec = {w for w in widths if w > 1}
    if len(vec) > 1:
        raise emitter.unsupported(what, sorted(vec), "inputs of one width (scalars "
                                                     "broadcast)")
    return max(widths, default=1)
