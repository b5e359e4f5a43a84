"""The one exception type for mistakes a user can make, and name suggestions for it."""
from __future__ import annotations

import difflib
from collections.abc import Iterable


class GraphError(Exception):
    """A mistake in a graph file, a parameter value or a command line.

    Printed as ``file:line: block path: what is wrong; what would be accepted``. The CLI
    prints it without a traceback and exits with status 2.
    """

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 path: str | None = None, hint: str | None = None, param: str | None = None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.path = path
        self.hint = hint
        self.param = param  # the block parameter the mistake is in, when there is one

    def located(self, file: str | None = None, line: int | None = None,
                path: str | None = None) -> GraphError:
        """Fill in location fields that are still unknown (innermost location wins)."""
        if self.file is None:
            self.file = file
        if self.line is None:
            self.line = line
        if self.path is None:
            self.path = path
        return self

    def __str__(self) -> str:
        where = ""
        if self.file:
            where = self.file + (f":{self.line}" if self.line else "") + ": "
        elif self.line:
            where = f"line {self.line}: "
        who = f"{self.path}: " if self.path else ""
        hint = f"; {self.hint}" if self.hint else ""
        return f"{where}{who}{self.message}{hint}"


def suggest(name: str, choices: Iterable[str], what: str = "one of") -> str:
    """A hint naming the nearest valid names, then (briefly) the rest."""
    choices = sorted(set(choices))
    if not choices:
        return f"there is no {what.removeprefix('one of ').strip() or 'name'} to choose here"
    close = difflib.get_close_matches(name, choices, n=3, cutoff=0.5)
    listed = ", ".join(choices[:12]) + (", ..." if len(choices) > 12 else "")
    if close:
        return f"did you mean {' or '.join(repr(c) for c in close)}? ({what}: {listed})"
    return f"expected {what}: {listed}"
