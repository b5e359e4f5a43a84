"""Drive one block outside a graph, for block-level tests (output then update per tick)."""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from fractions import Fraction
from typing import Any

from . import registry
from .block import Block
from .sampletime import Rate, exact


class _Clock:
    def __init__(self, period: Fraction):
        self.tick = 0
        self.numerator = period.numerator
        self.denominator = period.denominator


def make_block(type_name: str, Ts: float = 0.1, connected: Iterable[str] | None = None,
               **params: Any) -> Block:
    """Instantiate a registered block as the compiler would, at period Ts."""
    cls = registry.get(type_name)
    block = cls(f"test_{type_name.lower()}", params)
    period = exact(Ts)
    block.rate = Rate(period)
    block.Ts = float(period)
    block._clock = _Clock(period)
    ports = [p.name for p in block.input_ports()]
    block.connected = frozenset(ports if connected is None else connected)
    block.configure()
    return block


def simulate(block: Block, inputs: Sequence[Sequence[Any]] | int) -> list[Any]:
    """Run start, then output and update for each row of inputs; return the outputs.

    `inputs` is one tuple of input values per tick, or a tick count for a block with no
    inputs. Unconnected optional inputs read their port default.
    """
    ports = block.input_ports()
    rows = [()] * inputs if isinstance(inputs, int) else inputs
    block.start()
    results = []
    for tick, row in enumerate(rows):
        block._clock.tick = tick
        values = list(row)
        if len(values) != len(ports):
            # Fill unconnected optional inputs so tests list only what they drive.
            given = iter(values)
            values = [next(given) if p.name in block.connected else p.default for p in ports]
        results.append(block.output(*values))
        block.update(*values)
    return results
