"""Wording shared by the messages that count things."""
from __future__ import annotations


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """A count and its noun in the right number: counted(1, "overrun") is '1 overrun',
    counted(2, "overrun") '2 overruns', counted(0, "tick") '0 ticks'; `plural` for a
    noun that takes more than an s (counted(2, "reconnection attempt") needs none)."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"
