"""The block API: ports, parameters, sample time, feedthrough, output and update phases.

A block is a class with its contract as class-level data, checked when the class is
defined::

    class Gain(Block):
        '''y = k * u'''
        family = "discrete"
        inputs = (In("u"),)
        outputs = (Out("y"),)
        k = Param("float", 1.0, tunable=True, doc="gain")

        def output(self, u):
            return self.k * u

`output(*inputs)` returns the value of the single output, a tuple for several outputs, or
nothing for a sink. A block with state declares `states` and implements `start` (initial
state) and `update(*inputs)` (advance the state once every output of the tick is known).
Inputs are values, not copies: a block must never modify them.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, ClassVar

from .errors import GraphError
from .params import Param

PORT_KINDS = ("scalar", "vector", "array", "image", "any")


class EndOfRun(Exception):
    """Raised by a source that has run out (a recording's last frame): the run ends cleanly
    before the tick in which it was raised completes."""


@dataclass(frozen=True)
class In:
    """An input port. `feedthrough`: the output at tick k uses this input at tick k."""

    name: str
    kind: str = "any"
    feedthrough: bool = True
    optional: bool = False
    default: Any = None  # the value an unconnected optional input reads
    doc: str = ""

    def __post_init__(self) -> None:
        if self.kind not in PORT_KINDS:
            raise TypeError(f"port {self.name!r}: kind {self.kind!r} is not one of {PORT_KINDS}")


@dataclass(frozen=True)
class Out:
    """An output port. `initial` is what readers see before the block first runs."""

    name: str
    kind: str = "any"
    initial: Any = 0.0
    doc: str = ""

    def __post_init__(self) -> None:
        if self.kind not in PORT_KINDS:
            raise TypeError(f"port {self.name!r}: kind {self.kind!r} is not one of {PORT_KINDS}")


class _NoClock:
    tick = 0
    numerator = 0
    denominator = 1


class Block:
    """Base class of every block. See the module docstring for the contract."""

    family: ClassVar[str] = ""
    inputs: ClassVar[tuple[In, ...]] = ()
    outputs: ClassVar[tuple[Out, ...]] = ()
    sample_time: ClassVar[Any] = "inherit"  # default rule: "inherit", "constant" or a period
    states: ClassVar[tuple[str, ...]] = ()  # attributes that hold state across ticks
    abstract: ClassVar[bool] = False
    params: ClassVar[dict[str, Param]] = {}
    type_name: ClassVar[str] = "Block"

    # Filled by the compiler before start():
    path: str = "?"
    Ts: float = 0.0  # own period in seconds (0.0 for constant-rate blocks)
    rate: Any = None  # the resolved Rate, or "constant"
    input_rates: dict[str, Any] = {}
    connected: frozenset[str] = frozenset()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "type_name" not in cls.__dict__:
            cls.type_name = cls.__name__
        merged: dict[str, Param] = {}
        for base in reversed(cls.__mro__):
            for name, value in vars(base).items():
                if isinstance(value, Param):
                    merged[name] = value
        cls.params = merged
        if cls.__dict__.get("abstract", False):
            return
        _check_declaration(cls)

    def __init__(self, path: str = "?", params: dict[str, Any] | None = None):
        self.path = path
        self._clock = _NoClock
        given = params or {}
        unknown = set(given) - set(self.params)
        if unknown:
            from .errors import suggest
            name = sorted(unknown)[0]
            raise self.error(f"unknown parameter '{name}'",
                             hint=suggest(name, self.params, "one of the parameters"))
        for name, decl in self.params.items():
            if name in given:
                try:
                    value = decl.validate(given[name])
                except GraphError as exc:
                    raise exc.located(path=path) from None
            elif decl.required:
                raise self.error(f"parameter '{name}' is required",
                                 hint=f"give it under params: ({decl.accepted()})")
            else:
                value = decl.default
            setattr(self, name, value)
        self.check()

    # -- hooks a block may override ---------------------------------------------------
    def input_ports(self) -> tuple[In, ...]:
        """The input ports; override when they depend on structural parameters."""
        return self.inputs

    def output_ports(self) -> tuple[Out, ...]:
        return self.outputs

    def feedthrough(self) -> dict[str, bool]:
        """Direct feedthrough per input, for this block's configuration and rates."""
        return {p.name: p.feedthrough for p in self.input_ports()}

    def check(self) -> None:
        """Cross-parameter checks; raise self.error(...) naming the parameter."""

    def configure(self) -> None:
        """Reject a configuration that cannot run, once the compiler has set self.Ts, the
        rates and self.connected: raise self.error(..., param=...). Runs at build time, so
        `servolink check` reports it with the file and line of the block."""

    def start(self) -> None:
        """Set the initial state. Called at the start of a run and on a model reset."""

    def output(self, *inputs: Any) -> Any:
        raise NotImplementedError

    def update(self, *inputs: Any) -> None:
        """Advance the state; inputs are this tick's values."""

    def safe(self) -> None:
        """Drive an actuator to its declared safe value (servo parked, motor off). Called
        once on the way out of every run (end, error, SIGINT/SIGTERM), before stop(), on
        every started block that overrides it; the device is still open."""

    def stop(self) -> None:
        """Release resources (files, devices) at the end of a run."""

    def params_changed(self, names: set[str]) -> None:
        """Recompute anything derived from parameters, after a tuning commit."""

    def stats(self) -> dict[str, Any] | None:
        """A device's counters since start (frames, faults, reconnects, ...), as a flat
        dict of numbers, strings and booleans; the run's statistics list every block that
        overrides it (the real-time summary, the tuning API's /api/stats). Called from
        other threads than the scheduler's, so it must only read."""
        return None

    # -- services -------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulation time of the current tick, exact: tick * base period."""
        clock = self._clock
        return clock.tick * clock.numerator / clock.denominator

    def error(self, message: str, param: str | None = None, hint: str | None = None) -> GraphError:
        if param:
            message = f"parameter '{param}': {message}"
        return GraphError(message, path=self.path, hint=hint)

    def warn(self, message: str) -> None:
        """Tell the user something that does not stop the run (on standard error)."""
        import sys
        print(f"warning: {self.path}: {message}", file=sys.stderr)

    def get_state(self) -> dict[str, Any]:
        import copy
        return {name: copy.deepcopy(getattr(self, name)) for name in self.states}

    def set_state(self, state: dict[str, Any]) -> None:
        for name in self.states:
            setattr(self, name, state[name])

    @classmethod
    def has_update(cls) -> bool:
        return cls.update is not Block.update

    @classmethod
    def doc(cls) -> str:
        return inspect.cleandoc(cls.__doc__ or "")


def _check_declaration(cls: type[Block]) -> None:
    """Reject a block class whose declaration cannot work, at import time."""
    where = f"block class {cls.__module__}.{cls.__qualname__}"
    if not cls.__doc__ or not cls.__doc__.strip():
        raise TypeError(f"{where}: a block needs a docstring (its datasheet)")
    if not cls.family:
        raise TypeError(f"{where}: declare its family (the folder it lives in under blocks/)")
    if cls.output is Block.output:
        raise TypeError(f"{where}: implement output(), even a sink consumes its inputs there")
    for group in ("inputs", "outputs"):
        names = [p.name for p in getattr(cls, group)]
        if len(names) != len(set(names)):
            raise TypeError(f"{where}: duplicate {group} port names {names}")
        kind = In if group == "inputs" else Out
        if not all(isinstance(p, kind) for p in getattr(cls, group)):
            raise TypeError(f"{where}: {group} must be {kind.__name__}(...) declarations")
    if cls.has_update() and not cls.states:
        raise TypeError(f"{where}: update() advances state, so declare the attributes in states")
    if cls.states and not cls.has_update():
        raise TypeError(f"{where}: declares states {cls.states} but no update() to advance them")
    if cls.states and cls.start is Block.start:
        raise TypeError(f"{where}: declares states, so start() must set their initial values")
    from . import sampletime
    try:
        sampletime.parse(cls.sample_time)
    except GraphError as exc:
        raise TypeError(f"{where}: sample_time: {exc}") from None
    dynamic_ports = cls.input_ports is not Block.input_ports
    if not dynamic_ports:
        sig = inspect.signature(cls.output)
        positional = [p for p in sig.parameters.values()
                      if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)][1:]
        var = any(p.kind == p.VAR_POSITIONAL for p in sig.parameters.values())
        if not var and len(positional) != len(cls.inputs):
            raise TypeError(f"{where}: output() takes {len(positional)} inputs but the block "
                            f"declares {len(cls.inputs)}: {[p.name for p in cls.inputs]}")
    clash = set(cls.params) & (set(dir(Block)) | {"path", "Ts", "rate", "connected",
                                                   "input_rates"})
    if clash:
        raise TypeError(f"{where}: parameter names {sorted(clash)} are reserved")
