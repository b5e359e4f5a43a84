"""Real-time soak: the thesis graph paced at 30 Hz (synthetic rig, 640x480) for N minutes.

Run (from the repository root; the machine should be otherwise idle):

    python benchmarks/soak.py --minutes 10

It runs graphs/red_object_localization.yaml with the synthetic rig at 640x480, the
frame rate at 30 Hz (base period 0.0333 s, exactly 30.03 Hz: sample times are decimal;
the thesis's counter at 0.999 s = 30 frames), its video, snapshot and report written to a
temporary folder, under the real-time Runner of `servolink run --mode realtime`
(runtime/pacing.py): monotonic pacing, overruns counted per rate, late releases skipped.

Reported at the end: ticks, overruns per rate and skipped releases, tick time median /
p99 / max per rate, lateness (release -> tick start) median / p99 / max, and the
resident set size (RSS, from /proc/self/statm, sampled every second by a thread):
at the end of the warm-up (default 60 s, or a tenth of the run if shorter), at the end,
its maximum after the warm-up, and the growth = (max after warm-up) - (at warm-up).
Overruns are reported in all and after the warm-up (the first ticks generate code and
warm caches). Goal (issue 6): no overruns after the warm-up while the machine is idle,
growth <= 5 MB. Exit status 1 if either fails.
`--tasking multi` soaks the multi-tasking runtime instead. `--explain MS` says, for each
tick slower than MS milliseconds, which block calls took more than MS/2 and which garbage
collections ran in it (the block calls are timed, which costs about 1 us a call).
"""
from __future__ import annotations

import argparse
import gc
import os
import sys
import tempfile
import threading
import time

import numpy as np
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
THESIS = os.path.join(REPO, "graphs", "red_object_localization.yaml")
PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_bytes() -> int:
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * PAGE


def soak_graph(folder: str, width: int, height: int) -> str:
    """The thesis graph at 30 Hz and width x height, outputs in `folder`; its path."""
    with open(THESIS) as handle:
        graph = yaml.safe_load(handle)
    graph["rate"] = 0.0333
    graph["parameters"]["resolution"] = [width, height]
    blocks = graph["blocks"]
    for block in blocks.values():  # the frame rate and the counter's 1 s (30 frames)
        if block.get("rate") is not None:
            block["rate"] = {0.1: 0.0333, 1.0: 0.999}[block["rate"]]
    for block in blocks.values():
        if "subsystem" in block:
            block["subsystem"] = os.path.join(REPO, "graphs", block["subsystem"])
    blocks["video"]["params"]["file"] = os.path.join(folder, "soak.mp4")
    blocks["snapshot"]["params"]["folder"] = folder
    blocks["report"]["params"]["csv"] = os.path.join(folder, "soak.csv")
    path = os.path.join(folder, "soak.yaml")
    with open(path, "w") as handle:
        yaml.safe_dump(graph, handle)
    return path


class SlowTickExplainer:
    """Attributes slow ticks: block calls over half the threshold, and GC passes."""

    def __init__(self, model, threshold_s: float):
        self.threshold = threshold_s
        self.calls: list[tuple[float, float, str]] = []  # (start, duration, block.phase)
        self.collections: list[tuple[float, float, int]] = []  # (start, duration, gen)
        self.slow: list[tuple[int, float, float]] = []  # (tick, start, duration)
        self._gc_start = 0.0
        for cb in model.blocks:
            for phase in ("output", "update"):
                setattr(cb.block, phase, self._timed(f"{cb.path}.{phase}",
                                                     getattr(cb.block, phase)))
        gc.callbacks.append(self._gc)

    def _timed(self, name, fn):
        clock, half, calls = time.perf_counter, self.threshold / 2, self.calls

        def timed(*args):
            start = clock()
            result = fn(*args)
            took = clock() - start
            if took > half:
                calls.append((start, took, name))
            return result
        return timed

    def _gc(self, phase, info):
        now = time.perf_counter()
        if phase == "start":
            self._gc_start = now
        elif now - self._gc_start > 0.001 or info["generation"] == 2:
            self.collections.append((self._gc_start, now - self._gc_start,
                                     info["generation"]))

    def record(self, k: int, elapsed: float) -> None:
        if elapsed > self.threshold:
            end = time.perf_counter()
            self.slow.append((k, end - elapsed, elapsed))

    def report(self, began: float) -> str:
        lines = [f"ticks over {self.threshold * 1e3:g} ms: {len(self.slow)}; garbage "
                 f"collections of generation 2: "
                 f"{sum(1 for c in self.collections if c[2] == 2)}"]
        for k, start, took in self.slow:
            lines.append(f"  tick {k} at {start - began:.2f} s: {took * 1e3:.1f} ms")
            end = start + took
            for at, dt, name in self.calls:
                if start - 1e-4 <= at <= end:
                    lines.append(f"    {name} {dt * 1e3:.1f} ms")
            for at, dt, gen in self.collections:
                if start - 1e-4 <= at <= end:
                    lines.append(f"    gc generation {gen} {dt * 1e3:.1f} ms")
        return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from servolink.runtime.api.text import counted
    from servolink.runtime.build.compiler import compile_file
    from servolink.runtime.run.pacing import Runner, TickStats
    from servolink.runtime.run.scheduler import Simulator

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="run length (default 10)")
    ap.add_argument("--warmup", type=float, default=60.0,
                    help="seconds before the RSS baseline (default 60, at most a tenth "
                         "of the run)")
    ap.add_argument("--resolution", default="640x480", help="WIDTHxHEIGHT (default 640x480)")
    ap.add_argument("--tasking", choices=["single", "multi"], default="single")
    ap.add_argument("--max-growth-mb", type=float, default=5.0)
    ap.add_argument("--explain", type=float, default=None, metavar="MS",
                    help="attribute each tick slower than MS ms to block calls and GC")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.resolution.lower().split("x"))
    duration = args.minutes * 60.0
    warmup = min(args.warmup, duration / 10)

    with tempfile.TemporaryDirectory(prefix="servolink-soak-") as folder:
        model = compile_file(soak_graph(folder, width, height))
        explainer = SlowTickExplainer(model, args.explain / 1e3) if args.explain else None
        if args.tasking == "multi":
            from servolink.runtime.run.multitask import MultiTaskSimulator
            sim = MultiTaskSimulator(model, realtime=True)
        else:
            sim = Simulator(model)
        stats = TickStats(sim, window=1_000_000)
        sim.monitor = stats.record
        if explainer is not None:
            def monitor(k: int, elapsed: float) -> None:
                stats.record(k, elapsed)
                explainer.record(k, elapsed)
            sim.monitor = monitor
        if hasattr(sim, "on_overrun"):
            sim.on_overrun = stats.subrate_overrun
        period = float(model.base_period)
        steps = int(round(duration / period))
        runner = Runner(sim, stats, steps=steps)
        samples: list[tuple[float, int]] = []
        at_warmup: list[int] = []  # overruns per rate when the warm-up ended
        done = threading.Event()

        def sample() -> None:
            start = time.monotonic()
            while not done.wait(1.0):
                t = time.monotonic() - start
                if t >= warmup and not at_warmup:
                    at_warmup.extend(r["overruns"] for r in stats.snapshot())
                samples.append((t, rss_bytes()))

        load = os.getloadavg()
        print(f"soak: {model.name} at {1 / period:.2f} Hz, {width}x{height}, "
              f"{args.tasking}-tasking, {args.minutes:g} min ({counted(steps, 'tick')}), warm-up "
              f"{warmup:g} s; load average before {load[0]:.2f} {load[1]:.2f} "
              f"{load[2]:.2f}, {os.cpu_count()} CPUs", file=sys.stderr, flush=True)
        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        began, began_perf = time.monotonic(), time.perf_counter()
        ran = runner.run()
        wall = time.monotonic() - began
        done.set()
        sampler.join()

    print(stats.summary())
    if explainer is not None:
        print(explainer.report(began_perf))
    print(f"ran {counted(ran, 'tick')} in {wall:.1f} s (model time {ran * period:.1f} s)")
    for rate in stats.snapshot():
        times = np.array(stats.times[stats.periods.index(rate["period"])], dtype=float)
        if times.size:
            print(f"  rate {rate['period']:g} s: max tick {times.max() * 1e3:.3f} ms")
    after = [(t, r) for t, r in samples if t >= warmup]
    ok = True
    if after:
        base = after[0][1]
        peak = max(r for _, r in after)
        growth = (peak - base) / 2**20
        print(f"RSS: {base / 2**20:.1f} MB after the warm-up, {after[-1][1] / 2**20:.1f} MB at "
              f"the end, max {peak / 2**20:.1f} MB; growth {growth:+.2f} MB "
              f"({len(samples)} samples)")
        if growth > args.max_growth_mb:
            print(f"FAIL: memory grew {growth:.2f} MB > {args.max_growth_mb:g} MB")
            ok = False
    total = [r["overruns"] for r in stats.snapshot()]
    since = [a - b for a, b in zip(total, at_warmup or [0] * len(total))]
    print(f"overruns per rate (fastest first): {total} in all, {since} after the warm-up")
    if sum(since):
        print(f"FAIL: {counted(sum(since), 'overrun')} after the warm-up")
        ok = False
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
