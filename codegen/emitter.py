"""The C emitter API: one Emitter class per exportable block type, keyed by type name.

An emitter mirrors its Python block operation for operation, in the same order, so the
generated C computes bit-identical doubles (the build uses -ffp-contract=off, no
fast-math). It declares the block's parameters, states and derived coefficients, and
writes C for the start, derive, output and update phases. Names it uses come from the
context, so several instances of a block, and several model instances, never collide.

    class GainEmitter(Emitter):
        block_type = "Gain"

        def parameters(self):
            return [self.param("k")]

        def output(self, ins, outs):
            return [f"{outs[0]} = {self.P('k')} * {ins[0]};"]
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from servolink.runtime.api.errors import GraphError


@dataclass
class CParam:
    """A block parameter in the parameter struct (and in the FMU, under `name`)."""

    name: str  # as in the graph, relative to the exported subsystem: 'pid.P'
    c_name: str  # field of the P struct
    value: float | list[float]
    tunable: bool  # FMI tunable; otherwise fixed (settable before initialization only)
    units: str = ""
    doc: str = ""

    @property
    def size(self) -> int:
        return len(self.value) if isinstance(self.value, list) else 1


@dataclass
class CVar:
    """A state or a work variable (in the DW struct: saved with the FMU state)."""

    c_name: str
    ctype: str = "double"
    size: int = 1


def c_double(value: float) -> str:
    """A C literal that reads back as exactly this double."""
    value = float(value)
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    text = repr(value)
    return text if any(c in text for c in ".en") else text + ".0"


class Emitter:
    """Base class. Subclasses set `block_type` and override what their block needs."""

    block_type: ClassVar[str] = ""

    def __init__(self, ctx: Any, cb: Any):
        self.ctx = ctx
        self.cb = cb
        self.block = cb.block
        self.prefix = ctx.c_prefix(cb.path)

    # -- names --------------------------------------------------------------------------
    def P(self, name: str, index: int | None = None) -> str:
        """The C lvalue of parameter `name` (its current, possibly tuned, value)."""
        ref = f"m->P.{self.prefix}{name}"
        return ref if index is None else f"{ref}[{index}]"

    def S(self, name: str, index: int | None = None) -> str:
        """The C lvalue of state or work variable `name`."""
        ref = f"m->DW.{self.prefix}{name}"
        return ref if index is None else f"{ref}[{index}]"

    def param(self, name: str, tunable: bool | None = None) -> CParam:
        """Declare Python parameter `name` as a C parameter with its current value."""
        decl = self.block.params[name]
        value = getattr(self.block, name)
        if isinstance(value, np.ndarray):
            value = [float(v) for v in value.ravel()]
            if len(value) == 1:  # a one-element array is a scalar parameter (size 1)
                value = value[0]
        elif isinstance(value, bool):
            value = 1.0 if value else 0.0
        else:
            value = float(value)
        relative = self.ctx.relative(self.cb.path)
        return CParam(name=f"{relative}.{name}", c_name=f"{self.prefix}{name}", value=value,
                      tunable=decl.tunable if tunable is None else tunable,
                      units=decl.units, doc=decl.doc)

    def var(self, name: str, ctype: str = "double", size: int = 1) -> CVar:
        return CVar(f"{self.prefix}{name}", ctype, size)

    def unsupported(self, param: str, value: Any, accepted: str) -> GraphError:
        return GraphError(f"cannot export {self.block_type} with {param} = {value!r}",
                          path=self.cb.path, hint=f"exportable: {accepted}")

    # -- declarations ---------------------------------------------------------------------
    def parameters(self) -> list[CParam]:
        return []

    def states(self) -> list[CVar]:
        """State and work variables: everything that survives from one call to the next."""
        return []

    def out_widths(self, in_widths: list[int]) -> list[int]:
        """Width of each output (1 for scalars); most blocks keep their input's width."""
        width = max(in_widths, default=1)
        return [width] * len(self.cb.out_slots)

    # -- code -------------------------------------------------------------------------------
    def start(self) -> list[str]:
        """Initial state (model initialize and reset)."""
        return []

    def derive(self) -> list[str]:
        """Recompute derived coefficients from parameters (at start and after tuning)."""
        return []

    def output(self, ins: list[Any], outs: list[Any]) -> list[str]:
        raise NotImplementedError

    def update(self, ins: list[Any], outs: list[Any]) -> list[str]:
        return []
