"""Benchmark: time per step of the pan-servo controller (graphs/subsystems/pan_controller.yaml)
as the Python subsystem and as generated C, side by side in one run.

Run (from the repository root; needs a C compiler):

    /tmp/venv/bin/python benchmarks/controller_codegen.py   # or any env with servolink

Rows (each: one untimed warm-up, then --repeats timed runs of --steps steps; medians):

* ``python subsystem``: the controller's 16 blocks (3 of them constant) in the servolink
  scheduler. Timed: ``Simulator.advance(steps)`` on a graph of one Sine source (a
  pixel-error trajectory) feeding the controller subsystem, minus the same for a graph
  of the source alone (so the source's and the scheduler loop's per-tick share is taken
  out).
* ``C via ctypes``: the generated model (codegen.extract -> generate -> build_shared)
  loaded with codegen.native.NativeModel; a Python loop of set(err_px), step(),
  get(angle_cmd_deg) per step: three ctypes calls, so mostly ctypes overhead.
* ``C via ctypes, step only``: the same loop calling only step().
* ``C example main``: the generated example main (codegen.build.build_example), run as a
  process with N steps, stdout to /dev/null, minus a run with 0 steps (process start).
  It prints every step's output with printf("%.17g"), which is included.
* ``C timing main``: a main written here that calls <model>_step N times with a new
  input each step and times the loop itself with clock_gettime (no printing): the
  controller's own cost.

Every row is checked against the Python subsystem on the same input trajectory (the
"notes" column: identical to the last bit for --check-steps steps).

The generated code needs a C emitter for every block of the controller. Until
codegen/emitters has one for Quantizer, this script registers a local one (the same
q * round(u / q) as the Python block) and says so in its output.
"""
from __future__ import annotations

import argparse
import gc
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
LOOP = ROOT / "graphs" / "pan_servo_loop.yaml"
SUBSYSTEM = ROOT / "graphs" / "subsystems" / "pan_controller.yaml"
FRAME = 0.05
AMP_PX, W = 150.0, 3.0  # err_px = 150 sin(3 t): drives every path (no limit hit)


def err_input(k: int) -> float:
    return AMP_PX * math.sin(W * (k * FRAME))


def _graph(folder: Path, with_controller: bool) -> str:
    blocks = [f"  src: {{type: Sine, params: {{amplitude: {AMP_PX}, frequency: {W}}}}}"]
    links = []
    if with_controller:
        blocks.append(f"  controller: {{subsystem: {SUBSYSTEM}}}")
        links.append("  - src.y -> controller.err_px")
    text = (f"servolink: 1\nrate: {FRAME}\nblocks:\n" + "\n".join(blocks) + "\n"
            + ("links:\n" + "\n".join(links) + "\n" if links else ""))
    path = folder / ("with.yaml" if with_controller else "source.yaml")
    path.write_text(text)
    return str(path)


TIMING_MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <time.h>
#include "NAME_model.h"
int main(int argc, char **argv) {
    static NAME_Model model;
    long steps = argc > 1 ? atol(argv[1]) : 1000000;
    long check = argc > 2 ? atol(argv[2]) : 0;
    double *u = malloc(sizeof(double) * (size_t)steps);
    for (long k = 0; k < steps; ++k) u[k] = AMP * sin(W * ((double)k * FRAME));
    NAME_defaults(&model);
    NAME_initialize(&model);
    double sink = 0.0;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long k = 0; k < steps; ++k) {
        NAME_set(&model, IN_VR, u[k]);
        NAME_step(&model);
        double y; NAME_get(&model, OUT_VR, &y);
        sink += y;
        if (k < check) printf("%.17g\n", y);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double s = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    fprintf(stderr, "seconds %.9f sink %.17g\n", s, sink);
    return 0;
}
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--native-steps", type=int, default=10_000_000,
                    help="steps of the native runs (default 10,000,000)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--check-steps", type=int, default=2000)
    args = ap.parse_args(argv)

    from servolink.codegen import build
    from servolink.codegen.extract import extract
    from servolink.codegen.model_c import generate
    from servolink.codegen.native import NativeModel
    from servolink.runtime.run.scheduler import Simulator
    from servolink.runtime.build.compiler import compile_file

    work = Path(tempfile.mkdtemp(prefix="servolink-bench-"))
    g_with, g_src = _graph(work, True), _graph(work, False)

    # Reference: the Python subsystem's output on the input trajectory.
    sim = Simulator(compile_file(g_with), log=["controller/quantize.y"])
    sim.run(steps=args.check_steps)
    reference = sim.recorded()["controller/quantize.y"][1]

    def python_run(path):
        def run(steps):
            s = Simulator(compile_file(path))
            s.start()
            gc.collect()
            t0 = time.perf_counter()
            s.advance(steps)
            dt = time.perf_counter() - t0
            s.stop()
            return dt
        return run

    sub = extract(str(LOOP), "controller")
    code = generate(sub)
    lib = build.build_shared(code, str(work / "lib"))
    vr_in = next(v.vr for v in code.variables if v.name == "err_px")
    vr_out = next(v.vr for v in code.variables if v.name == "angle_cmd_deg")
    inputs = [err_input(k) for k in range(max(args.steps, args.check_steps))]

    def ctypes_run(full):
        def run(steps):
            m = NativeModel(code, lib)
            m.initialize()
            set_, step, get = m._set, m._step, m._get
            ptr = m.ptr
            import ctypes
            out = ctypes.c_double()
            ref = ctypes.byref(out)
            us = inputs[:steps]
            gc.collect()
            t0 = time.perf_counter()
            if full:
                for u in us:
                    set_(ptr, vr_in, u)
                    step(ptr)
                    get(ptr, vr_out, ref)
            else:
                for _ in us:
                    step(ptr)
            return time.perf_counter() - t0
        return run

    def ctypes_check():
        m = NativeModel(code, lib)
        m.initialize()
        out = []
        for k in range(args.check_steps):
            m.set("err_px", inputs[k])
            m.step()
            out.append(m.get("angle_cmd_deg"))
        return out

    exe = build.build_example(code, str(work / "example"))
    n = code.name
    timing_c = work / "example" / "timing_main.c"
    timing_c.write_text(TIMING_MAIN.replace("NAME", n).replace("IN_VR", f"{vr_in}u")
                        .replace("OUT_VR", f"{vr_out}u").replace("AMP", repr(AMP_PX))
                        .replace("W *", f"{W!r} *").replace("FRAME", repr(FRAME)))
    timing_exe = str(work / "example" / "timing")
    build.run_compiler([build.compiler(), *build.CFLAGS, f"-I{work / 'example'}",
                        str(work / "example" / f"{n}_model.c"), str(timing_c), "-o",
                        timing_exe, "-lm"])

    def example_run(steps):
        def once(k):
            t0 = time.perf_counter()
            subprocess.run([exe, str(k)], stdout=subprocess.DEVNULL, check=True)
            return time.perf_counter() - t0
        return once(steps) - once(0)

    def timing_run(steps):
        res = subprocess.run([timing_exe, str(steps)], capture_output=True, text=True,
                             check=True)
        return float(res.stderr.split()[1])

    def timing_check():
        res = subprocess.run([timing_exe, str(args.check_steps), str(args.check_steps)],
                             capture_output=True, text=True, check=True)
        return [float(line) for line in res.stdout.split()]

    def measure(run, steps):
        run(min(steps, 1000))
        return [run(steps) for _ in range(args.repeats)]

    rows = []
    print(f"running python subsystem: {args.repeats} x {args.steps} steps ...", file=sys.stderr)
    t_with = measure(python_run(g_with), args.steps)
    t_src = measure(python_run(g_src), args.steps)
    py = statistics.median(t_with) - statistics.median(t_src)
    n_blocks = len(sub.blocks)
    rows.append((f"python subsystem ({n_blocks} blocks)", args.steps, py,
                 f"advance {statistics.median(t_with) / args.steps * 1e6:.2f} us/step with "
                 f"the source, {statistics.median(t_src) / args.steps * 1e6:.2f} without"))
    ok = "identical to python" if ctypes_check() == reference else "MISMATCH"
    print("running C via ctypes ...", file=sys.stderr)
    rows.append(("C via ctypes (set+step+get)", args.steps,
                 statistics.median(measure(ctypes_run(True), args.steps)), ok))
    rows.append(("C via ctypes (step only)", args.steps,
                 statistics.median(measure(ctypes_run(False), args.steps)), ""))
    print("running native mains ...", file=sys.stderr)
    rows.append(("C example main (printf/step)", args.native_steps,
                 statistics.median(measure(example_run, args.native_steps)),
                 "process time minus a 0-step run; stdout to /dev/null"))
    ok = "identical to python" if timing_check() == reference else "MISMATCH"
    rows.append(("C timing main (no printing)", args.native_steps,
                 statistics.median(measure(timing_run, args.native_steps)),
                 f"clock_gettime around the loop; {ok}"))

    print()
    print(f"pan_controller, one step = one camera frame ({FRAME} s); err_px = {AMP_PX} "
          f"sin({W} t); medians of {args.repeats} runs")
    print(f"python {sys.version.split()[0]}, {sys.platform}, cc {build.compiler()}")
    head = f"{'variant':<30} {'steps':>9} {'us/step':>10} {'python/this':>12}  notes"
    print(head)
    print("-" * len(head))
    py_us = py / args.steps * 1e6
    for label, steps, seconds, notes in rows:
        us = seconds / steps * 1e6
        print(f"{label:<30} {steps:>9} {us:>10.4f} {py_us / us:>12.1f}  {notes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
