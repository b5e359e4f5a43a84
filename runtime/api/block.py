"""The block API: ports, parameters, sample time, feedthrough, output and update phases.

A block is a class whose declaration is the one statement of its contract, checked when
the class is defined::

    class Gain(Block):
        '''Multiply the input by a gain: y = k * u.'''
        inputs = (In("u"),)
        outputs = (Out("y"),)
        k = Param("float", 1.0, tunable=True, doc="gain")

        def output(self, u):
            return self.k * u

The family is the package the class lives in (blocks/discrete/gain.py: discrete); the
registry discovers the class there. `output(*inputs)` returns the value of the single
output, a tuple for several outputs, or nothing for a sink. A block with state declares
`states` and implements `start` (initial state) and `update(*inputs)` (advance the state
once every output of the tick is known). Inputs are values, not copies: a block must
never modify them. Its C emitter is found by convention or named by `emitter`
(docs/writing-blocks.md).
"""
from __future__ import annotations

import copy
import inspect
import sys
from dataclasses import dataclass
from typing import Any, ClassVar

from . import sampletime
from .errors import GraphError, suggest
from .params import Param

PORT_KINDS = ("scalar", "vector", "array", "image", "any")
# The type of a port's values (elementwise): float, int (whole numbers) or bool. An
# exported FMU gives a port of type int an Integer/Int32-Int64 variable, bool a Boolean.
PORT_DTYPES = ("float", "int", "bool")
_DTYPE_INITIAL = {"float": 0.0, "int": 0, "bool": False}


class _ZeroOfDtype:
    """Out's default initial: the zero of the port's dtype (None means None: no image)."""

    def __repr__(self) -> str:
        return "<zero of dtype>"


_ZERO_OF_DTYPE = _ZeroOfDtype()


def _check_dtype(name: str, dtype: str) -> None:
    if dtype not in PORT_DTYPES:
        raise TypeError(f"port {name!r}: dtype {dtype!r} is not one of {PORT_DTYPES}")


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
    units: str = ""  # of the signal (an exported FMU port takes them); "": not declared
    dtype: str = "float"  # what the block reads: int where only whole numbers make sense

    def __post_init__(self) -> None:
        if self.kind not in PORT_KINDS:
            raise TypeError(f"port {self.name!r}: kind {self.kind!r} is not one of {PORT_KINDS}")
        _check_dtype(self.name, self.dtype)


@dataclass(frozen=True)
class Out:
    """An output port. `initial` is what readers see before the block first runs (by
    default the zero of its dtype: 0.0, 0 or False)."""

    name: str
    kind: str = "any"
    initial: Any = _ZERO_OF_DTYPE
    doc: str = ""
    units: str = ""  # of the signal (an exported FMU port takes them); "": not declared
    dtype: str = "float"  # of its values: int for counts and indices, bool for flags

    def __post_init__(self) -> None:
        if self.kind not in PORT_KINDS:
            raise TypeError(f"port {self.name!r}: kind {self.kind!r} is not one of {PORT_KINDS}")
        _check_dtype(self.name, self.dtype)
        if self.initial is _ZERO_OF_DTYPE:
            object.__setattr__(self, "initial", _DTYPE_INITIAL[self.dtype])
        elif self.dtype == "bool" and not isinstance(self.initial, bool) or \
                self.dtype == "int" and (isinstance(self.initial, bool) or
                                         not isinstance(self.initial, int)):
            raise TypeError(f"port {self.name!r}: initial {self.initial!r} is not a "
                            f"{self.dtype}")


class _NoClock:
    tick = 0
    numerator = 0
    denominator = 1
    stop_requested = False


class Block:
    """Base class of every block. See the module docstring for the contract."""

    family: ClassVar[str] = ""  # derived: the package the class is defined in
    # The C emitter, "module:Class"; empty: servolink.codegen.emitters.<module>, class
    # <TypeName>Emitter, when that module exists (codegen/emitter.py).
    emitter: ClassVar[str] = ""
    inputs: ClassVar[tuple[In, ...]] = ()
    outputs: ClassVar[tuple[Out, ...]] = ()
    sample_time: ClassVar[Any] = "inherit"  # default rule: "inherit", "constant" or a period
    states: ClassVar[tuple[str, ...]] = ()  # attributes that hold state across ticks
    abstract: ClassVar[bool] = False
    # Most of output()'s time is spent in a few calls that release the GIL (OpenCV on a
    # whole image): worth running beside another branch (runtime/run/concurrency.py).
    releases_gil: ClassVar[bool] = False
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
        if "family" in cls.__dict__:
            raise TypeError(f"block class {cls.__module__}.{cls.__qualname__}: do not set "
                            "`family`: it is the package the class is defined in")
        package, _, module = cls.__module__.rpartition(".")
        cls.family = package.rpartition(".")[2] or module
        merged: dict[str, Param] = {}
        for base in reversed(cls.__mro__):
            for name, value in vars(base).items():
                if isinstance(value, Param):
                    merged[name] = value
        cls.params = _dependency_order(cls, merged)
        if cls.__dict__.get("abstract", False):
            return
        _check_declaration(cls)

    def __init__(self, path: str = "?", params: dict[str, Any] | None = None):
        self.path = path
        self._clock = _NoClock
        given = params or {}
        unknown = set(given) - set(self.params)
        if unknown:
            name = sorted(unknown)[0]
            raise self.error(f"unknown parameter '{name}'", param=name,
                             hint=suggest(name, self.params, "one of the parameters"))
        for name, decl in self.params.items():
            if name not in given and decl.required:
                raise self.error(f"parameter '{name}' is required", param=name,
                                 hint=f"give it under params: ({decl.accepted()})")
            setattr(self, name, decl.default)
        try:
            validated(self, given)
            self.check()
        except GraphError as exc:
            raise exc.located(path=path) from None

    def changed(self, changes: dict[str, Any]) -> dict[str, Any]:
        """New values for some parameters, validated against the block's other values and
        its cross-parameter check() on a copy; the block itself is not touched (it may be
        running on another thread). The one check of a parameter change: --set, --params,
        live tuning, saving and code generation all come here or through the constructor.
        Raises GraphError with .param and .path."""
        trial = copy.copy(self)
        try:
            values = validated(trial, changes)
            trial.check()
        except GraphError as exc:
            raise exc.located(path=self.path) from None
        return values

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

    def configure_rates(self, in_rate: Any, out_rate: Any) -> dict | None:
        """A rate transition overrides this (its one input is named `in`): given the
        TickRate of its input's rate and of its own (None for constant), return
        {"output": (hit, task), "update": (hit, task) or None, "mode": a short name of the
        transfer shown by `servolink check`}. Links into such a block may cross rates."""
        return None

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

    def wait_frame(self, timeout: float | None = None) -> bool:
        """A frame source overrides this: block until a new frame has arrived (True) or
        `timeout` seconds passed (False). `--follow BLOCK` paces the ticks by it."""
        raise NotImplementedError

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

    def request_stop(self) -> None:
        """End the run once the current tick has completed (Simulink's Stop Simulation):
        every output and update of this tick runs, no later tick does. From a block of a
        slower rate group under --tasking multi, the run ends at the next base tick."""
        self._clock.stop_requested = True

    def error(self, message: str, param: str | None = None, hint: str | None = None) -> GraphError:
        if param and not message.startswith(f"parameter '{param}'"):
            message = f"parameter '{param}': {message}"
        return GraphError(message, path=self.path, hint=hint, param=param)

    def warn(self, message: str) -> None:
        """Tell the user something that does not stop the run (on standard error)."""
        print(f"warning: {self.path}: {message}", file=sys.stderr)

    def get_state(self) -> dict[str, Any]:
        return {name: copy.deepcopy(getattr(self, name)) for name in self.states}

    def set_state(self, state: dict[str, Any]) -> None:
        for name in self.states:
            setattr(self, name, state[name])

    @classmethod
    def has_update(cls) -> bool:
        return cls.update is not Block.update

    @classmethod
    def overrides(cls, hook: str) -> bool:
        """Whether the class implements one of Block's optional hooks (configure_rates,
        wait_frame, safe, stats, ...)."""
        return getattr(cls, hook) is not getattr(Block, hook)

    @classmethod
    def doc(cls) -> str:
        return inspect.cleandoc(cls.__doc__ or "")


def _check_declaration(cls: type[Block]) -> None:
    """Reject a block class whose declaration cannot work, at import time."""
    where = f"block class {cls.__module__}.{cls.__qualname__}"
    if not cls.__doc__ or not cls.__doc__.strip():
        raise TypeError(f"{where}: a block needs a docstring (its datasheet)")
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
    for name, decl in cls.params.items():
        for other in decl.depends_on():
            ruler = cls.params.get(other)
            by = [b for b in (decl.min, decl.max) if getattr(b, "param", None) == other]
            if ruler is None or ruler.kind != "choice":
                raise TypeError(f"{where}: parameter {name!r} follows {other!r}, which is not "
                                "a choice parameter of the block")
            missing = [c for b in by for c in ruler.choices if c not in b.by_choice]
            if missing:
                raise TypeError(f"{where}: parameter {name!r}: By({other!r}) has no bound "
                                f"for {missing[0]!r}")
    # defaults in their canonical form (a block sees the same types whether a value was
    # given or not), checked against the other defaults that their bounds follow
    defaults = type("Defaults", (), {})()
    for name, decl in cls.params.items():
        if not decl.required and decl.default is not None:
            try:
                decl.default = decl.validate(decl.default, defaults)
            except GraphError as exc:
                raise TypeError(f"{where}: the default of {name!r}: {exc}") from None
        setattr(defaults, name, decl.default)


def _dependency_order(cls: type, params: dict[str, Param]) -> dict[str, Param]:
    """Declaration order, except that a parameter whose bounds follow another comes
    after it (so it is validated against the value in force)."""
    ordered: dict[str, Param] = {}

    def place(name: str, seen: tuple[str, ...]) -> None:
        if name in ordered:
            return
        if name in seen:
            raise TypeError(f"block class {cls.__qualname__}: parameter bounds follow each "
                            f"other in a circle: {' -> '.join(seen + (name,))}")
        for other in sorted(params[name].depends_on()):
            if other in params:
                place(other, seen + (name,))
        ordered[name] = params[name]

    for name in params:
        place(name, ())
    return ordered


def validated(block: Block, changes: dict[str, Any]) -> dict[str, Any]:
    """The canonical values of `changes`, each checked once against the block's other
    values (set on `block` as they are validated, in dependency order), and every
    parameter whose bounds follow a changed one checked again at its current value."""
    values: dict[str, Any] = {}
    for name, decl in block.params.items():
        if name in changes:
            value = decl.validate(changes[name], block)
            setattr(block, name, value)
            values[name] = value
        elif decl.depends_on() & set(values):
            current = getattr(block, name)
            if current is not None:
                decl.validate(current, block)
    return values
