"""Benchmark: compile time against graph size (it should grow linearly).

Run (from the repository root):

    .venv/bin/python benchmarks/compile_scale.py [--sizes 10000 20000 40000 100000]
                                                 [--repeats 3] [--budget 10]

Two graphs per size, both chains of Gain blocks fed by one Constant at 0.01 s and read
by one Print:

- `flat`: the FlatGraph (blocks and drivers) built in memory, as flatten would make it
  (a graph file of 10,000 blocks is already over the loader's 50,000-value limit);
  `compile_flat` is timed (rates, order, slots, Model).
- `subsystem`: files; `chain.yaml` holds 1,000 Gains in a chain (in u, out y), `top.yaml`
  chains size/1000 instances of it; `compile_file` is timed (parse, expand, compile).

Each is compiled `--repeats` times (medians, a fresh graph each time); the script prints
the time, the microseconds per block and that per-block figure relative to the smallest
size (1.0 everywhere is linear growth), and a PASS/FAIL line: the largest size compiles
in under `--budget` seconds in both variants.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from servolink.runtime.api import registry, sampletime
from servolink.runtime.build.compiler import compile_file, compile_flat
from servolink.runtime.build.flatten import FlatBlock, FlatGraph, Source
from servolink.runtime.build.graph import GraphSpec, Where
from servolink.runtime.build.yamldoc import Map

CHAIN = 1000  # Gains per subsystem file


def flat_chain(n: int) -> FlatGraph:
    """n blocks: Constant -> (n - 2) Gains -> Print, as flatten would produce them."""
    where = Where("<generated>", 1)
    top = GraphSpec(file="<generated>", name=f"chain{n}", description="", rate=None,
                    rate_line=0, parameters=Map(), blocks={}, links=[], inputs=[],
                    outputs=[], auto_rate_transition=False, where=where)
    blocks: dict[str, FlatBlock] = {}
    drivers: dict[tuple[str, str], Source] = {}

    def add(path: str, type_name: str, rate, params: dict) -> None:
        block = registry.get(type_name)(path, params)
        decl = rate if rate is not None else sampletime.parse(block.sample_time)
        blocks[path] = FlatBlock(path, where, block, decl, where)

    add("src", "Constant", sampletime.parse(0.01), {"value": 1.0})
    previous = "src"
    for i in range(n - 2):
        path = f"g{i}"
        add(path, "Gain", None, {"k": 1.0})
        drivers[(path, "u")] = Source(previous, "y", where)
        previous = path
    add("show", "Print", None, {})
    drivers[("show", "u")] = Source(previous, "y", where)
    return FlatGraph(top, blocks, drivers, {}, sampletime.parse(0.01), [])


def write_subsystem_chain(folder: Path, n: int) -> Path:
    """top.yaml: Constant -> n // CHAIN instances of chain.yaml -> Print (n + 2 blocks)."""
    lines = ["servolink: 1", "inputs: [u]", "outputs: [y]", "blocks:"]
    lines += [f"  g{i}: {{type: Gain, params: {{k: 1.0}}}}" for i in range(CHAIN)]
    lines += ["links:", "  - u -> g0.u"]
    lines += [f"  - g{i}.y -> g{i + 1}.u" for i in range(CHAIN - 1)]
    lines += [f"  - g{CHAIN - 1}.y -> y"]
    (folder / "chain.yaml").write_text("\n".join(lines) + "\n")
    count = n // CHAIN
    lines = ["servolink: 1", "rate: 0.01", "blocks:", "  src: {type: Constant}"]
    lines += [f"  c{i}: {{subsystem: chain.yaml}}" for i in range(count)]
    lines += ["  show: {type: Print}", "links:", "  - src.y -> c0.u"]
    lines += [f"  - c{i}.y -> c{i + 1}.u" for i in range(count - 1)]
    lines += [f"  - c{count - 1}.y -> show.u"]
    top = folder / "top.yaml"
    top.write_text("\n".join(lines) + "\n")
    return top


def timed(fn) -> tuple[float, int]:
    start = time.perf_counter()
    model = fn()
    return time.perf_counter() - start, len(model.blocks)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 20_000, 40_000,
                                                                  100_000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--budget", type=float, default=10.0,
                        help="seconds the largest size may take (default 10)")
    args = parser.parse_args()
    print(f"{'variant':<10} {'blocks':>8} {'median s':>9} {'min s':>7} {'us/block':>9} "
          f"{'ratio':>6}")
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for variant in ("flat", "subsystem"):
            base = None
            for size in args.sizes:
                times, blocks = [], 0
                for _ in range(args.repeats):
                    if variant == "flat":
                        graph = flat_chain(size)  # built afresh, not timed
                        seconds, blocks = timed(lambda g=graph: compile_flat(g))
                    else:
                        folder = Path(tmp) / f"{size}"
                        folder.mkdir(exist_ok=True)
                        top = write_subsystem_chain(folder, size)
                        seconds, blocks = timed(lambda t=top: compile_file(str(t)))
                    times.append(seconds)
                median = statistics.median(times)
                per_block = median / blocks * 1e6
                base = base or per_block
                print(f"{variant:<10} {blocks:>8} {median:>9.2f} {min(times):>7.2f} "
                      f"{per_block:>9.1f} {per_block / base:>6.2f}", flush=True)
                if size == max(args.sizes) and median >= args.budget:
                    ok = False
    print(f"{'PASS' if ok else 'FAIL'}: the {max(args.sizes)}-block graphs compile in under "
          f"{args.budget:g} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
