"""The compiled model: flat blocks in execution order, signal slots, rates, parameters.

Also the parameter side of live tuning: a change request names parameters
('block.param', or a workspace parameter such as 'baseline_m' or 'detect_right.sat'),
is validated whole, and yields the new values of every block parameter it touches; the
scheduler applies them between two ticks.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from ..api.block import Block
from ..api.errors import GraphError
from .changes import ParameterNames
from .graph import Where
from ..api.sampletime import Rate, TickRate
from .workspace import Entry


@dataclass
class SignalInfo:
    name: str  # 'block.port'
    kind: str
    rate: Rate | str
    initial: Any
    producer: str
    internal: bool = False


@dataclass(eq=False)
class CompiledBlock:
    path: str
    block: Block
    where: Where
    rate: Rate | str
    index: int
    inserted: bool = False
    output_hit: TickRate | None = None  # None: constant (runs at start and after tuning)
    output_task: TickRate | None = None
    update_hit: TickRate | None = None
    update_task: TickRate | None = None
    transition_mode: str | None = None
    tick_rate: TickRate | None = None  # the block's own sample time, in base ticks
    in_slots: tuple[int, ...] = ()
    out_slots: tuple[int, ...] = ()
    param_sources: dict[str, tuple] = field(default_factory=dict)
    param_deps: dict[str, set[Entry]] = field(default_factory=dict)
    # the control blocks of the conditional subsystems the block is in, outermost first:
    # it runs only while every one of them is on (conditional.py)
    guards: tuple["CompiledBlock", ...] = ()


# A trial tick (plan_changes) stops trying further blocks once it has run this long; the
# blocks it did not reach are covered by the scheduler's rollback (Simulator._commit).
TRIAL_BUDGET_S = 0.5

# trial_inputs(blocks, slots): deep copies of those blocks (a block that cannot be copied is
# left out) and copies of those signal slots' last values, taken between two ticks; None
# when no tick has run yet (the slots hold only initial values).
TrialInputs = Callable[[list["CompiledBlock"], set[int]],
                       "tuple[dict[CompiledBlock, Block], dict[int, Any]] | None"]


def triable(cb: CompiledBlock) -> bool:
    """Whether a trial tick may run a copy of the block: it has outputs (a sink's only
    effect is outside the process) and holds no device or file (it does not override
    stop() or safe(): a copy would share the handle)."""
    block = type(cb.block)
    return bool(cb.out_slots) and not block.overrides("stop") and not block.overrides("safe")


@dataclass
class ChangePlan:
    """A validated change request: new block parameter values and workspace values."""

    blocks: dict[CompiledBlock, dict[str, Any]] = field(default_factory=dict)
    workspace: dict[Entry, Any] = field(default_factory=dict)
    # every workspace value with the change in force (when it changes the workspace)
    workspace_values: dict[str, Any] = field(default_factory=dict)


@dataclass
class Model:
    name: str
    file: str
    description: str
    base_period: Fraction
    tasks: list[TickRate]  # fastest first
    blocks: list[CompiledBlock]  # execution order
    signals: list[SignalInfo]
    slot_of: dict[str, int]
    workspace: dict[str, Entry]
    inserted_transitions: list
    files: list[str]
    threads: int = 1  # the graph's `threads:`: concurrent units within a rate group
    stop_time: float = 10.0  # the graph's `stop_time:`, s: a simulated run's default length
    instance_ports: dict = field(default_factory=dict)  # subsystem instance -> port sources
    # conditional subsystem instances: instance path -> Conditional (compiler), outermost first
    conditionals: dict = field(default_factory=dict)
    # The Simulator whose clocks the blocks read (runtime/run/scheduler.py): the blocks are
    # one set of objects, so one simulation at a time owns them.
    simulation: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.by_path = {cb.path: cb for cb in self.blocks}
        # plan_changes tries workspace values on the shared entries and restores them:
        # apply() and every reader of workspace values from another thread hold this too
        self.workspace_lock = threading.RLock()
        self.names = ParameterNames({cb.path: cb.block for cb in self.blocks}, self.workspace)

    # -- description ----------------------------------------------------------------
    def rate_of_task(self, task: TickRate) -> str:
        period = task.period * self.base_period
        offset = task.offset * self.base_period
        return str(Rate(period, offset))

    def task_index(self, task: TickRate | None) -> int | None:
        return None if task is None else self.tasks.index(task)

    def tunable_parameters(self) -> list[tuple[str, Any, Any]]:
        """(full name, declaration or workspace entry, current value), in order."""
        found = []
        for cb in self.blocks:
            for name, decl in cb.block.params.items():
                if decl.tunable:
                    found.append((f"{cb.path}.{name}", decl, getattr(cb.block, name)))
        for name, entry in self.workspace.items():
            if self.workspace_tunable(entry) is None:
                found.append((name, entry, entry.value))
        return found

    def watchable_signals(self) -> list[SignalInfo]:
        return [s for s in self.signals if not s.internal]

    # -- parameter changes ----------------------------------------------------------
    def workspace_dependents(self, entry: Entry) -> list[tuple[CompiledBlock, str]]:
        """The block parameters (block, parameter name) whose value uses the entry."""
        return [(cb, name) for cb in self.blocks for name, deps in cb.param_deps.items()
                if entry in deps]

    def workspace_tunable(self, entry: Entry) -> str | None:
        """None when every parameter that uses the entry is tunable, else the culprit."""
        for cb, name in self.workspace_dependents(entry):
            if not cb.block.params[name].tunable:
                return f"{cb.path}.{name}"
        return None

    def downstream(self, changed: Iterable[CompiledBlock]) -> list[CompiledBlock]:
        """The changed blocks and every block that reads, directly or not, a signal one
        of them produces; in execution order."""
        readers: dict[int, list[CompiledBlock]] = {}
        for cb in self.blocks:
            for slot in cb.in_slots:
                readers.setdefault(slot, []).append(cb)
        reached = set(changed)
        todo = list(reached)
        while todo:
            for slot in todo.pop().out_slots:
                for reader in readers.get(slot, ()):
                    if reader not in reached:
                        reached.add(reader)
                        todo.append(reader)
        return [cb for cb in self.blocks if cb in reached]

    def plan_changes(self, changes: dict[str, Any], require_tunable: bool = True,
                     trial_inputs: TrialInputs | None = None) -> ChangePlan:
        """Validate a whole change request into a ChangePlan; nothing changes yet.

        Each block's values are checked on a copy (Block.changed): the running block is
        never touched. Workspace values are tried on the entries and restored before
        returning, so a reader of workspace values must not overlap it (the tuning server
        holds one lock around both). apply() sets the values, between two ticks.
        With `trial_inputs` (the scheduler's), a trial tick then runs copies of the changed
        blocks and of those downstream of them on the last recorded inputs (trial()).
        Raises GraphError naming the first bad entry.
        """
        plan = ChangePlan()
        requested: dict[CompiledBlock, dict[str, Any]] = {}  # validated once, below
        for name, value in changes.items():
            ref = self.names.lookup(name)
            if ref.is_workspace:
                entry = ref.entry
                culprit = self.workspace_tunable(entry)
                if require_tunable and culprit:
                    raise GraphError(f"workspace parameter '{name}' is not tunable",
                                     path=name, hint=f"it sets {culprit}, which only changes "
                                                     "with a restart")
                plan.workspace[entry] = value
                continue
            cb, pname, decl = self.by_path[ref.path], ref.param, ref.decl
            if require_tunable and not decl.tunable:
                raise GraphError(f"parameter '{pname}' is not tunable", path=cb.path,
                                 hint="it changes the block's structure; set it in the graph "
                                      "file or with --set before the run")
            requested.setdefault(cb, {})[pname] = value
        if plan.workspace:
            self.workspace_lock.acquire()
            saved = {e: (e.raw, e.value, e.evaluated, e.depends_on)
                     for e in self.workspace.values()}
            try:
                self._set_workspace(plan.workspace)
                plan.workspace_values = {name: self.workspace_value(e)
                                         for name, e in self.workspace.items()}
                for cb in self.blocks:
                    for pname, deps in cb.param_deps.items():
                        if deps & set(plan.workspace):
                            text, scope, where = cb.param_sources[pname]
                            value, _ = scope.evaluate(text, where.file, where.line, cb.path)
                            # a value given for the parameter itself wins, as with --set
                            requested.setdefault(cb, {}).setdefault(pname, value)
            finally:
                for entry, (raw, value, evaluated, deps) in saved.items():
                    entry.raw, entry.value, entry.evaluated, entry.depends_on = \
                        raw, value, evaluated, deps
                self.workspace_lock.release()
        for cb, values in requested.items():  # on a copy: the running block is never touched
            plan.blocks[cb] = cb.block.changed(values)
        if trial_inputs is not None and plan.blocks:
            self.trial(plan, trial_inputs)
        return plan

    def trial(self, plan: ChangePlan, trial_inputs: TrialInputs,
              budget_s: float | None = None) -> None:
        """One tick of deep copies of the changed blocks and of the blocks downstream of
        them (triable ones only), in execution order, the changed ones with the planned
        values: each runs output() then update() on the last recorded values of its
        inputs, or on what a tried block upstream of it produced. A block is tried only
        when it is changed or reads a tried block's output. Raises GraphError with the
        failing block's own message (the values are refused before anything is
        committed). Runs in the planning thread; stops trying blocks once `budget_s` has
        passed (default TRIAL_BUDGET_S; what it did not reach, the scheduler's rollback
        covers). Costs one tick
        of the affected blocks, plus copying them."""
        deadline = time.monotonic() + (TRIAL_BUDGET_S if budget_s is None else budget_s)
        reach = [cb for cb in self.downstream(plan.blocks) if triable(cb)]
        taken = trial_inputs(reach, {slot for cb in reach for slot in cb.in_slots})
        if taken is None:
            return
        copies, values = taken
        producer = {slot: cb for cb in self.blocks for slot in cb.out_slots}
        fresh: set[CompiledBlock] = set()
        for cb in reach:
            if time.monotonic() > deadline:
                return
            trial = copies.get(cb)
            if trial is None or (cb not in plan.blocks and not any(
                    producer.get(slot) in fresh for slot in cb.in_slots)):
                continue
            new = plan.blocks.get(cb)
            args = [values[slot] for slot in cb.in_slots]
            try:
                if new:
                    for name, value in new.items():
                        setattr(trial, name, value)
                    trial.params_changed(set(new))
                out = trial.output(*args)
                outs = cb.out_slots  # as the scheduler's s[a], s[b] = o(...)
                got = [out] if len(outs) == 1 else list(zip(outs, out, strict=True))
                if trial.has_update():
                    trial.update(*args)
            except GraphError as exc:
                raise GraphError("the change would make this block fail: "
                                 f"{exc.message}", path=cb.path, hint=exc.hint) from None
            except Exception as exc:  # noqa: BLE001 - whatever the block raises
                raise GraphError("the change would make this block fail: "
                                 f"{type(exc).__name__}: {str(exc)[:200]}", path=cb.path,
                                 hint="a trial tick on a copy of the blocks, with their "
                                      "last inputs, failed; the run is unchanged") from None
            if len(outs) == 1:
                values[outs[0]] = out
            else:
                values.update(got)
            fresh.add(cb)

    @staticmethod
    def workspace_value(entry: Entry) -> Any:
        """An entry's value; one that no block uses is not evaluated by the compiler (its
        .value is None), so it is evaluated here, without being changed."""
        if entry.evaluated:
            return entry.value
        return entry.scope.evaluate(entry.raw, entry.file, entry.line, entry.full_name)[0]

    def _set_workspace(self, raws: dict[Entry, Any]) -> None:
        changed = set(raws)
        for entry, raw in raws.items():
            entry.raw = raw
        stale = [e for e in self.workspace.values() if e in changed or e.depends_on & changed]
        for entry in stale:
            entry.evaluated = False
        for entry in stale:
            if not entry.evaluated:
                entry.value, entry.depends_on = entry.scope.evaluate(
                    entry.raw, entry.file, entry.line, entry.full_name)
                entry.evaluated = True

    def apply(self, plan: ChangePlan) -> None:
        """Set planned values and tell each block once. Call only between ticks."""
        if plan.workspace:
            with self.workspace_lock:
                self._set_workspace(plan.workspace)
        for cb, values in plan.blocks.items():
            for name, value in values.items():
                setattr(cb.block, name, value)
            cb.block.params_changed(set(values))

