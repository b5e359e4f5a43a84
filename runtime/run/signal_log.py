"""Recorded signals to files: .npz (any numeric signal), .csv (long format) or .mcap
(Foxglove's format, images too: mcap_log.py).

Each signal keeps its own time vector, because signals run at different rates:
in .npz the values are under the signal's name ('pid.u') and the times under
'time:pid.u'; in .csv every row is `signal,time,value`.
"""
from __future__ import annotations

import csv
import json
import os
from typing import Any

import numpy as np

from ..api.errors import GraphError
from ..build.model import Model


def default_signals(model: Model) -> list[str]:
    """Every signal a user can watch, except images (too big to keep by default)."""
    return [s.name for s in model.watchable_signals() if s.kind != "image"]


def _stack(values: list[Any]) -> tuple[np.ndarray, np.ndarray | None]:
    """Values as one array; ragged values are NaN-padded, with their lengths beside."""
    try:
        array = np.asarray(values, dtype=float)
        if array.dtype != object:
            return array, None
    except (TypeError, ValueError):
        pass
    rows = [np.atleast_1d(np.asarray(v, dtype=float)) for v in values]
    longest = max((len(r) for r in rows), default=0)
    tail = max((r.shape[1:] for r in rows), key=len, default=())
    padded = np.full((len(rows), longest) + tuple(tail), np.nan)
    for i, row in enumerate(rows):
        padded[(i, slice(0, len(row))) + tuple(slice(0, d) for d in row.shape[1:])] = row
    return padded, np.array([len(r) for r in rows])


def _atomic_write(path: str, write: Any, suffix: str) -> None:
    """Write to a temporary file beside `path`, then rename it over `path`. The temporary
    file is created with mode 0666 less the umask, as open() would create the log itself
    (mkstemp's 0600 would stay on the renamed file); it is removed if anything fails."""
    folder = os.path.dirname(os.path.abspath(path))
    temp = None
    try:
        os.makedirs(folder, exist_ok=True)
        while temp is None:
            name = os.path.join(folder, f".{os.path.basename(path)}.{os.urandom(4).hex()}"
                                        f"{suffix}")
            try:
                os.close(os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
                temp = name
            except FileExistsError:
                continue
        write(temp)
        os.replace(temp, path)
        temp = None
    except OSError as exc:
        raise GraphError(f"cannot write the log: {exc.strerror}", file=path) from None
    finally:
        if temp is not None:
            try:
                os.remove(temp)
            except OSError:
                pass


def write_log(path: str, recorded: dict[str, tuple[np.ndarray, list[Any]]],
              signals: dict[str, dict[str, str]] | None = None) -> None:
    """`signals`: each name's kind and units (mcap_log.signal_descriptions), for .mcap."""
    if path.endswith(".mcap"):
        from .mcap_log import write_mcap

        def write_mcap_file(temp: str) -> None:
            with open(temp, "wb") as handle:
                write_mcap(handle, recorded, signals)

        _atomic_write(path, write_mcap_file, ".mcap")
        return
    if path.endswith(".npz"):
        arrays: dict[str, np.ndarray] = {}
        for name, (times, values) in recorded.items():
            arrays[name], lengths = _stack(values)
            arrays[f"time:{name}"] = times
            if lengths is not None:
                arrays[f"length:{name}"] = lengths

        def write_npz(temp: str) -> None:
            with open(temp, "wb") as handle:
                np.savez(handle, **arrays)

        _atomic_write(path, write_npz, ".npz")
        return

    def write_csv(temp: str) -> None:
        with open(temp, "w", newline="") as handle:
            out = csv.writer(handle)
            out.writerow(["signal", "time", "value"])
            for name, (times, values) in recorded.items():
                for t, v in zip(times, values):
                    if isinstance(v, np.ndarray):
                        v = v.item() if v.size == 1 else json.dumps(v.tolist())
                    elif isinstance(v, (bool, np.bool_)):
                        v = int(v)
                    out.writerow([name, repr(float(t)), v])

    _atomic_write(path, write_csv, ".csv")
