"""Helpers shared by the vision blocks: reused output buffers and input checks."""
from __future__ import annotations

import numpy as np


def reuse(buffer: np.ndarray | None, shape: tuple, dtype) -> np.ndarray:
    """`buffer` when it already has this shape and dtype, else a new array.

    Blocks keep their output buffers across ticks (docs/vision-conventions.md: a value is
    valid until its producer runs again), so the hot path allocates only when the frame
    size changes.
    """
    if buffer is None or buffer.shape != shape or buffer.dtype != dtype:
        return np.empty(shape, dtype)
    return buffer


def describe(value) -> str:
    """A short description of an input value for error messages."""
    if isinstance(value, np.ndarray):
        return f"a {value.dtype} array of shape {value.shape}"
    return f"{type(value).__name__} {value!r}"[:80]


def int_pair(block, name: str, value, minimum: int = 1) -> tuple[int, int]:
    """Check that a 2-vector parameter holds integers >= minimum."""
    if any(not float(v).is_integer() or v < minimum for v in value):
        raise block.error(f"{list(np.asarray(value).tolist())} is not two integers >= {minimum}",
                          param=name, hint=f"give [width, height], integers >= {minimum}")
    return int(value[0]), int(value[1])
