"""The compiled model: flat blocks in execution order, signal slots, rates, parameters.

Also the parameter side of live tuning: a change request names parameters
('block.param', or a workspace parameter such as 'baseline_m' or 'detect_right.sat'),
is validated whole, and yields the new values of every block parameter it touches; the
scheduler applies them between two ticks.
"""
from __future__ import annotations

import threading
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
    instance_ports: dict = field(default_factory=dict)  # subsystem instance -> port sources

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

    def plan_changes(self, changes: dict[str, Any], require_tunable: bool = True) -> ChangePlan:
        """Validate a whole change request into a ChangePlan; nothing changes yet.

        Each block's values are checked on a copy (Block.changed): the running block is
        never touched. Workspace values are tried on the entries and restored before
        returning, so a reader of workspace values must not overlap it (the tuning server
        holds one lock around both). apply() sets the values, between two ticks.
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
        return plan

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

