"""Benchmark: how fast `servolink check` refuses hostile graph files.

Run (from the repository root):

    .venv/bin/python benchmarks/hostile_yaml.py [--repeats 5]

The inputs are those of tests/unit/runtime/build/test_errors.py, which checks that each is
refused with the right message and how much YAML was composed before the refusal (a count,
the same on every machine). The time it takes is this script's business: each input is
written to a temporary folder, then `servolink check` is run on it in-process `--repeats`
times; the median is compared with the input's budget and a PASS/FAIL line printed.

| input | what it is | budget |
| --- | --- | --- |
| billion laughs | 12 lines; nested aliases expanding to 5 * 10**9 values | 2 s |
| deep nesting | 10 000 nested flow lists on one line | 2 s |
| huge file | 5 MiB of comments after a valid graph | 2 s |
| many values | a flow list of 520 000 numbers, just under the 1 MiB limit | 20 s |

The machines are shared and noisy: compare figures of one run.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

from servolink.runtime.app.cli import main


def billion_laughs() -> str:
    lines = ["servolink: 1", "rate: 0.1", 'a0: &a0 ["lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]")
    lines += ["blocks:", "  src: {type: Step, params: {final: *a9}}"]
    return "\n".join(lines) + "\n"


def deep_nesting() -> str:
    return "servolink: 1\nrate: 0.1\nblocks: " + "[" * 10_000 + "]" * 10_000 + "\n"


def huge_file() -> str:
    line = "# " + "x" * 1022 + "\n"
    return "servolink: 1\nrate: 0.1\nblocks:\n  src: {type: Step}\n" + line * (5 * 1024)


def many_values() -> str:
    values = ",".join(["0"] * 520_000)
    return ("servolink: 1\nrate: 0.1\nblocks:\n"
            f"  src: {{type: Step, params: {{final: [{values}]}}}}\n")


INPUTS = [("billion laughs", billion_laughs, 2.0), ("deep nesting", deep_nesting, 2.0),
          ("huge file", huge_file, 2.0), ("many values", many_values, 20.0)]


def time_check(path: Path) -> float:
    err = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err):
        status = main(["check", str(path)])
    elapsed = time.perf_counter() - start
    if status != 2:
        raise SystemExit(f"{path.name}: exit status {status}, expected 2: {err.getvalue()}")
    return elapsed


def run(repeats: int) -> bool:
    ok = True
    with tempfile.TemporaryDirectory() as folder:
        print(f"{'input':<16} {'median s':>9} {'max s':>7} {'budget s':>9}")
        for name, make, budget in INPUTS:
            path = Path(folder) / (name.replace(" ", "_") + ".yaml")
            path.write_text(make())
            times = [time_check(path) for _ in range(repeats)]
            median = statistics.median(times)
            verdict = "PASS" if median <= budget else "FAIL"
            ok &= verdict == "PASS"
            print(f"{name:<16} {median:>9.3f} {max(times):>7.3f} {budget:>9.1f}  {verdict}")
    return ok


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    sys.exit(0 if run(parser.parse_args().repeats) else 1)
