"""Benchmark: a 6-block discrete PID loop, servolink against bdsim, in one run.

Run (from the repository root):

    bash benchmarks/setup_env.sh && benchmarks/.venv/bin/python benchmarks/pid_loop.py

The loop (all blocks at Ts = 0.01 s; parameters come from benchmarks/pid_loop.yaml,
which is also the servolink model, so both engines always run the same numbers):

    setpoint --> error(+-) --> pid --> saturation --> plant --+--> sensor --+
                    ^-(-)---------------------------------------------------+

    setpoint    Constant 1.0
    error       Sum "+-": e = setpoint - measurement
    pid         discrete PID on e
    saturation  clip to [lower, upper]
    plant       first-order lag y[k+1] = a*y[k] + (1-a)*u[k], a = exp(-Ts/tau), i.e.
                (1-a)/(z-a); strictly proper, so it breaks the algebraic loop
    sensor      Gain k on the plant output (the measurement)

What is timed: only the run of N steps (bdsim: ``BDSim.run``; servolink:
``Simulator.run``), with no signal logged or watched. Building/compiling the model is
done before the clock starts.
Each engine gets a short warm-up run, then ``--repeats`` timed runs; the table shows
medians. "us/block-step" = median seconds / (steps * 6) * 1e6 for every row, i.e. per
*logical* block of the loop above, whatever the engine does internally.

bdsim rows (bdsim 1.4.x; purely discrete: one ``bd.clock(Ts)``, sampled ``*_S`` blocks,
run headless with graphics, animation, hold and progress off, MPLBACKEND=Agg):

* ``bdsim PID_S`` -- bdsim's own blocks only: CONSTANT, PID_S(clock, P, I, D),
  CLIP(lower, upper), LTI_SISO_S(clock, N=num, D=den), GAIN(k). PID_S takes
  (measurement, setpoint) and contains the error summing junction ("-+"), so the
  error Sum of the loop is the one inside PID_S. PID_S is a subsystem that bdsim
  flattens into GAIN (P), INTEGRATOR_S (I), DERIV_S (D), SUM errsum, SUM "+++" plus
  INPORT/OUTPORT, so bdsim really evaluates 11 blocks per step for the 6 logical ones
  (the table prints this count). Difference: bdsim's discrete PID has no derivative
  filter; its D term is the plain backward difference D*(e[k]-e[k-1])/Ts (the limit
  N -> inf of a backward-Euler filter), so the parameter N is not used in this row.
* ``bdsim 6-block`` -- the same loop with exactly 6 bdsim blocks, the PID being one
  custom SampledBlock subclass (defined below, ``PIDN_S``) that computes the filtered
  PID the servolink model asks for, so it computes the same numbers as servolink's
  DiscretePID (parallel form, forward-Euler integrator and filter, its defaults; the
  engine writes the filter state as D times the xf here, which is the same thing):
      u[k]   = P*e + xi + D*N*(e - xf)
      xi'    = xi + I*Ts*e
      xf'    = xf + Ts*N*(e - xf)          (D-part = D*N/(1 + N*Ts/(z-1)))
  The other five are bdsim's CONSTANT, SUM("+-"), CLIP, LTI_SISO_S and GAIN.

Every engine row is also checked, in a separate untimed run of ``--check-steps`` steps
that logs plant.y (servolink ``Simulator(model, log=["plant.y"])``, bdsim
``watch=[plant]``), against a hand-written Python loop of the same equations (the
"notes" column; equal to a relative 1e-9 at every step). bdsim always records its
clock's states every step, which cannot be switched off, so that is included in its
time. bdsim also evaluates the outputs once at t = 0
before its first clock tick; "steps" counts its clock ticks (full steps), so that extra
output-only pass (1 in 100,000) is charged to bdsim.

``bare method call``: a loop of ``steps`` iterations calling six trivial pre-bound
methods, for context (the cost floor of a Python engine that makes one call per block).

``servolink chart+LUT+Fcn loop`` (issue 13): benchmarks/chart_loop.yaml, a second closed
loop of 6 blocks through the expression and table blocks, run exactly as the servolink
PID row (same steps, repeats, warm-up; median; us/block-step = median / (steps * 6) * 1e6
on its own 6 blocks):

    setpoint --> error(+-) --+--> supervisor (StateChart) --m--+
                    ^        |                                 v
                    |        +-------------------e---------> law (Fcn) --> actuator
                    |                                                    (Lookup1D)
                    +------------------------- plant <-------------------------+

    supervisor  mode chart NORMAL/BOOST with hysteresis and a minimum dwell:
                NORMAL -> BOOST when e > hi and n >= dwell, BOOST -> NORMAL when
                e < lo and n >= dwell (transition action: switches += 1); entry
                actions set m (0 / 1) and n = 0, the during actions count n
    law         u = min(max(kp*e + (boost if m else -boost), -lim), lim)
    actuator    linear interpolation in a 7-point table (clipped at the ends)
    plant       the same first-order lag as the PID loop

The hysteresis makes a limit cycle, so the chart keeps switching (about every 12
steps). Its check compares plant.y and supervisor.state at every ``--check-steps`` step
with a hand-written Python loop of the same equations (``chart_reference``). Goal lines:
the chart loop's us/block-step at most 2x the PID row's, and the PID row's at most ~15x
the bare call's (the issue: "no slower than today", recorded as 15.6x; PASS up to 16x).

The timed runs of the bare call, the servolink PID row and the chart row are interleaved
(one run of each in turn, ``--repeats`` times; each row's own warm-up first), so that a
change in the load of a shared machine hits the three alike and the ratios compare runs
made at the same moments. The bdsim rows run afterwards, one after the other.

bdsim takes ~15 us per block-step, so 100,000 steps take ~9 s per repeat. With
``--bdsim-steps`` it can run fewer steps; its per-block-step figure is then computed
on its own step count (the table says how many steps each row ran).

The servolink side is one small function, ``servolink_setup``; adjust it if the
engine's API names change.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import math
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")  # never open a window
os.environ.setdefault("BDSIM_NO_GRAPHICS", "1")

HERE = Path(__file__).resolve().parent
MODEL_PATH = HERE / "pid_loop.yaml"
CHART_MODEL_PATH = HERE / "chart_loop.yaml"
BLOCKS = 6  # logical blocks in the loop: the divisor for us/block-step in every row
CHART_BLOCKS = 6  # logical blocks of chart_loop.yaml (its row's divisor)
CHART_GOAL = 2.0  # issue 13: chart loop per block-step <= 2x the PID loop's
BARE_GOAL = 16.0  # issue 13: the PID loop "about 15x" the bare call (recorded 15.6x)
CHART_LABEL = "servolink chart+LUT+Fcn loop"


# --------------------------------------------------------------------------- model


def _model_blocks(path: Path, expected: dict[str, str]) -> tuple[dict, dict]:
    """The YAML model and its blocks' params, after checking its block types are the
    ones the plain-Python reference assumes."""
    import yaml

    doc = yaml.safe_load(path.read_text())
    types = {name: b["type"] for name, b in doc["blocks"].items()}
    if types != expected:
        raise SystemExit(f"{path}: expected blocks {expected}, found {types}")
    return doc, {name: b.get("params", {}) for name, b in doc["blocks"].items()}


def load_params(path: Path = MODEL_PATH) -> dict:
    """Read the loop's parameters from the servolink YAML model."""
    doc, blocks = _model_blocks(path, {
        "setpoint": "Constant",
        "error": "Sum",
        "pid": "DiscretePID",
        "saturation": "Saturation",
        "plant": "DiscreteTransferFunction",
        "sensor": "Gain",
    })
    num = [float(c) for c in blocks["plant"]["num"]]
    den = [float(c) for c in blocks["plant"]["den"]]
    if len(num) != 1 or len(den) != 2:
        raise SystemExit(f"{path}: the plant must be first order, b/(z + a1)")
    return {
        "Ts": float(doc["rate"]),
        "setpoint": float(blocks["setpoint"]["value"]),
        "P": float(blocks["pid"]["P"]),
        "I": float(blocks["pid"]["I"]),
        "D": float(blocks["pid"]["D"]),
        "N": float(blocks["pid"]["N"]),
        "lower": float(blocks["saturation"]["lower"]),
        "upper": float(blocks["saturation"]["upper"]),
        "num": num,
        "den": den,
        "k": float(blocks["sensor"]["k"]),
    }


def reference_outputs(p: dict, steps: int, filtered: bool) -> list[float]:
    """Plain-Python loop of the same equations: the plant output at each step."""
    Ts, sp, P, I, D, N = p["Ts"], p["setpoint"], p["P"], p["I"], p["D"], p["N"]  # noqa: E741
    lo, hi, k = p["lower"], p["upper"], p["k"]
    b = p["num"][0] / p["den"][0]
    a = -p["den"][1] / p["den"][0]
    y = xi = xf = e_prev = 0.0
    ys = []
    for _ in range(steps):
        ys.append(y)
        e = sp - k * y
        if filtered:
            u = P * e + xi + D * N * (e - xf)
            xf += Ts * N * (e - xf)
        else:
            u = P * e + xi + D * (e - e_prev) / Ts
            e_prev = e
        xi += I * Ts * e
        u = min(max(u, lo), hi)
        y = a * y + b * u
    return ys


def load_chart_params(path: Path = CHART_MODEL_PATH) -> dict:
    """Read the chart loop's numbers from its YAML model (the equations are written out in
    chart_reference; the types and the expression are checked to be the ones it assumes)."""
    doc, blocks = _model_blocks(path, {
        "setpoint": "Constant",
        "error": "Sum",
        "supervisor": "StateChart",
        "law": "Fcn",
        "actuator": "Lookup1D",
        "plant": "DiscreteTransferFunction",
    })
    law = blocks["law"]
    if law["expression"] != "min(max(kp * e + (boost if m else -boost), -lim), lim)":
        raise SystemExit(f"{path}: chart_reference assumes law's expression as shipped")
    chart = blocks["supervisor"]
    num = [float(c) for c in blocks["plant"]["num"]]
    den = [float(c) for c in blocks["plant"]["den"]]
    return {
        "Ts": float(doc["rate"]),
        "setpoint": float(blocks["setpoint"]["value"]),
        "hi": float(chart["local_data"]["hi"]),
        "lo": float(chart["local_data"]["lo"]),
        "dwell": float(chart["local_data"]["dwell"]),
        "kp": float(law["constants"]["kp"]),
        "boost": float(law["constants"]["boost"]),
        "lim": float(law["constants"]["lim"]),
        "bp": [float(v) for v in blocks["actuator"]["breakpoints"]],
        "table": [float(v) for v in blocks["actuator"]["table"]],
        "b": num[0] / den[0],
        "a": -den[1] / den[0],
    }


def chart_reference(p: dict, steps: int) -> dict[str, list[float]]:
    """Plain-Python loop of the chart loop's equations: plant.y and supervisor.state."""
    sp, hi, lo, dwell = p["setpoint"], p["hi"], p["lo"], p["dwell"]
    kp, boost, lim, bp, tab, a, b = (p[k] for k in ("kp", "boost", "lim", "bp", "table",
                                                    "a", "b"))
    NORMAL, BOOST = 1, 2  # noqa: N806 -- the leaf numbers (declaration order)
    y = 0.0
    mode = 0  # not yet entered
    m = n = switches = 0.0
    ys, modes = [], []
    for _ in range(steps):
        ys.append(y)
        e = sp - y
        if mode == 0:  # first tick: enter the default state
            mode, m, n = NORMAL, 0.0, 0.0
        elif mode == NORMAL and e > hi and n >= dwell:
            switches += 1
            mode, m, n = BOOST, 1.0, 0.0
        elif mode == BOOST and e < lo and n >= dwell:
            switches += 1
            mode, m, n = NORMAL, 0.0, 0.0
        else:
            n = n + 1
        modes.append(mode)
        x = kp * e + (boost if m else -boost)
        u = min(max(x, -lim), lim)
        if u < bp[0]:
            v = tab[0]
        elif u >= bp[-1]:
            v = tab[-1]
        else:
            i = max(j for j in range(len(bp) - 1) if bp[j] <= u)
            v = tab[i] + (u - bp[i]) / (bp[i + 1] - bp[i]) * (tab[i + 1] - tab[i])
        y = a * y + b * v
    return {"plant.y": ys, "supervisor.state": modes}


# ----------------------------------------------------------------------- servolink


def servolink_setup(path: Path, signals=("plant.y",)):
    """Compile the model once; return (run, check, info).

    run(steps) -> (seconds, steps run) times a plain Simulator.run, nothing logged;
    check(steps) -> {signal: values at each step}, from an untimed run that logs them.
    """
    from servolink.runtime.run.scheduler import Simulator
    from servolink.runtime.build.compiler import compile_file

    model = compile_file(str(path))

    def run(steps: int):
        sim = Simulator(model)
        gc.collect()
        t0 = time.perf_counter()
        n = sim.run(steps=steps)
        return time.perf_counter() - t0, n

    def check(steps: int):
        sim = Simulator(model, log=list(signals))
        sim.run(steps=steps)
        recorded = sim.recorded()
        return {name: recorded[name][1] for name in signals}

    return run, check, ""


# --------------------------------------------------------------------------- bdsim


def bdsim_runtime():
    import bdsim

    with contextlib.redirect_stdout(io.StringIO()):
        sim = bdsim.BDSim(
            banner=False,
            toolboxes=False,
            sysargs=False,  # do not parse this script's command line
            graphics=False,
            animation=False,
            hold=False,
            progress=False,
            quiet=True,
        )
    return sim


def pidn_block_class():
    """A filtered discrete PID as one bdsim SampledBlock (see the module docstring)."""
    import numpy as np
    from bdsim.block import SampledBlock

    class PIDN_S(SampledBlock):
        nin = 1
        nout = 1

        def __init__(self, clock, P, I, D, N, **blockargs):  # noqa: E741
            super().__init__(clock=clock, x0=[0.0, 0.0], feedthrough=True, nin=1, nout=1,
                             **blockargs)
            self.P, self.I, self.D, self.N = P, I, D, N

        def output(self, t, u, x):
            e = u[0]
            return [self.P * e + float(x[0]) + self.D * self.N * (e - float(x[1]))]

        def next(self, t, u, x):
            e = u[0]
            xi, xf = float(x[0]), float(x[1])
            return np.array([xi + self.I * self.T * e, xf + self.T * self.N * (e - xf)])

    return PIDN_S


def bdsim_build(sim, p: dict, variant: str):
    """Build and compile the loop; return (diagram, plant block, blocks evaluated/step)."""
    bd = sim.blockdiagram()
    clock = bd.clock(p["Ts"], "s", name="clk")  # results appear as out.clk
    setpoint = bd.CONSTANT(p["setpoint"], name="setpoint")
    saturation = bd.CLIP(p["lower"], p["upper"], name="saturation")
    plant = bd.LTI_SISO_S(clock, N=p["num"], D=p["den"], name="plant")
    sensor = bd.GAIN(p["k"], name="sensor")
    if variant == "PID_S":
        pid = bd.PID_S(clock, P=p["P"], I=p["I"], D=p["D"], name="pid")
        bd.connect(sensor, pid[0])  # input 0: measurement x (the "-" of "-+")
        bd.connect(setpoint, pid[1])  # input 1: demand x*
    elif variant == "6-block":
        error = bd.SUM("+-", name="error")
        pid = pidn_block_class()(clock, p["P"], p["I"], p["D"], p["N"], bd=bd, name="pid")
        bd.connect(setpoint, error[0])
        bd.connect(sensor, error[1])
        bd.connect(error, pid)
    else:
        raise ValueError(variant)
    bd.connect(pid, saturation)
    bd.connect(saturation, plant)
    bd.connect(plant, sensor)
    with contextlib.redirect_stdout(io.StringIO()):
        bd.compile(verbose=False)
    evaluated = sum(len(group) for group in bd.plan)
    return bd, plant, evaluated


def bdsim_setup(p: dict, variant: str):
    """Return (run, check, info) for one bdsim variant, as servolink_setup does."""
    sim = bdsim_runtime()
    # bdsim evaluates the outputs once at t = 0 (no state update), then does a full step
    # (outputs + state update) at every clock tick Ts, 2Ts, ..., T. The first tick still
    # sees the initial state, so T = steps * Ts gives `steps` full steps (read back from
    # the clock's log) plus one output-only pass, which is included in the time.

    def run(steps: int):
        bd, _, _ = bdsim_build(sim, p, variant)  # a fresh diagram (fresh state) per run
        gc.collect()
        t0 = time.perf_counter()
        out = sim.run(bd, T=steps * p["Ts"])
        elapsed = time.perf_counter() - t0
        return elapsed, len(out.clk.t)

    def check(steps: int):
        bd, plant, _ = bdsim_build(sim, p, variant)
        out = sim.run(bd, T=steps * p["Ts"], watch=[plant])
        return {"plant.y": out.y[1:, 0]}  # out.y[0] is the t = 0 pass; out.y[k] is step k-1

    evaluated = bdsim_build(sim, p, variant)[2]
    return run, check, f"{evaluated} blocks evaluated/step"


# ------------------------------------------------------------------------ baseline


class _Trivial:
    def step(self):
        return None


def bare_calls(steps: int):
    m0, m1, m2, m3, m4, m5 = (_Trivial().step for _ in range(BLOCKS))
    gc.collect()
    t0 = time.perf_counter()
    for _ in range(steps):
        m0()
        m1()
        m2()
        m3()
        m4()
        m5()
    return time.perf_counter() - t0, steps


# ----------------------------------------------------------------------------- run


def measure(run, steps: int, repeats: int, warmup: int):
    run(min(warmup, steps))
    times, counts = [], set()
    for _ in range(repeats):
        elapsed, n = run(steps)
        times.append(elapsed)
        counts.add(n)
    if len(counts) != 1:
        raise RuntimeError(f"step counts differ between repeats: {sorted(counts)}")
    return {"times": times, "steps": counts.pop()}


def measure_interleaved(runs, steps: int, repeats: int, warmup: int):
    """measure() for several runs at once, their timed runs taken in turn (one of each,
    `repeats` times), so that a change in a shared machine's load hits them alike."""
    for run in runs:
        run(min(warmup, steps))
    times = [[] for _ in runs]
    counts = [set() for _ in runs]
    for _ in range(repeats):
        for i, run in enumerate(runs):
            elapsed, n = run(steps)
            times[i].append(elapsed)
            counts[i].add(n)
    if any(len(c) != 1 for c in counts):
        raise RuntimeError(f"step counts differ between repeats: {counts}")
    return [{"times": t, "steps": c.pop()} for t, c in zip(times, counts, strict=True)]


def check_outputs(got: dict, ref: dict) -> str:
    """Every signal of `ref` equal (relative 1e-9) to the engine's at every step."""
    for name, values in ref.items():
        ys = [float(y) for y in got[name]]
        if len(ys) != len(values):
            return f"check MISMATCH: {name}: {len(ys)} values for {len(values)} steps"
        for i, (y, r) in enumerate(zip(ys, values, strict=True)):
            if not math.isclose(y, r, rel_tol=1e-9, abs_tol=1e-12):
                return f"check MISMATCH: {name} from step {i}: {y!r}, reference {r!r}"
    names = ", ".join(ref)
    return f"check ok: {names} = reference at all {len(values)} steps"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000, help="steps per run (default 100000)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per engine (default 5)")
    ap.add_argument("--bdsim-steps", type=int, default=None,
                    help="steps per bdsim run (default: --steps)")
    ap.add_argument("--bdsim-repeats", type=int, default=None,
                    help="timed bdsim runs (default: --repeats)")
    ap.add_argument("--no-bdsim", action="store_true", help="skip the bdsim rows")
    ap.add_argument("--warmup", type=int, default=1000, help="steps of the untimed warm-up run")
    ap.add_argument("--check-steps", type=int, default=3000,
                    help="steps of the untimed check run against the reference (default 3000)")
    args = ap.parse_args(argv)
    bd_steps = args.bdsim_steps or args.steps
    bd_repeats = args.bdsim_repeats or args.repeats

    p = load_params()
    rows = []  # (label, result dict or None, note, logical blocks)

    def prepare(label, setup, reference=None, unavailable="not available", blocks=BLOCKS):
        try:
            run, check, info = setup()
        except Exception as exc:  # noqa: BLE001 -- engine missing or not ready: report, go on
            rows.append((label, None, f"{unavailable}: {type(exc).__name__}: {exc}",
                         blocks))
            return None
        return {"label": label, "run": run, "check": check, "info": info,
                "reference": reference, "blocks": blocks}

    def finish(entry, res):
        notes = [entry["info"]] if entry["info"] else []
        if entry["check"] is not None:
            try:
                ref = entry["reference"](args.check_steps)
                notes.append(check_outputs(entry["check"](args.check_steps), ref))
            except Exception as exc:  # noqa: BLE001 -- report it in the table
                notes.append(f"check failed: {type(exc).__name__}: {exc}")
        rows.append((entry["label"], res, "; ".join(notes), entry["blocks"]))

    def row(label, setup, steps, repeats, **kw):
        entry = prepare(label, setup, **kw)
        if entry is not None:
            print(f"running {label}: {repeats} x {steps} steps ...", file=sys.stderr,
                  flush=True)
            finish(entry, measure(entry["run"], steps, repeats, args.warmup))

    def pid_reference(filtered):
        return lambda steps: {"plant.y": reference_outputs(p, steps, filtered=filtered)}

    # the bare call, the PID loop and the chart loop: their timed runs in turn, so that
    # the ratios between them (the goals) compare runs made at the same moments
    cp = load_chart_params()
    entries = [e for e in (
        prepare("bare method call (6/step)", lambda: (bare_calls, None, "")),
        prepare("servolink", lambda: servolink_setup(MODEL_PATH),
                reference=pid_reference(True), unavailable="servolink engine not available"),
        prepare(CHART_LABEL,
                lambda: servolink_setup(CHART_MODEL_PATH, ("plant.y", "supervisor.state")),
                reference=lambda steps: chart_reference(cp, steps),
                unavailable="servolink engine not available", blocks=CHART_BLOCKS),
    ) if e is not None]
    print(f"running {', '.join(e['label'] for e in entries)}, interleaved: "
          f"{args.repeats} x {args.steps} steps each ...", file=sys.stderr, flush=True)
    results = measure_interleaved([e["run"] for e in entries], args.steps, args.repeats,
                                  args.warmup)
    for entry, res in zip(entries, results, strict=True):
        finish(entry, res)
    if not args.no_bdsim:
        from importlib.metadata import version

        v = version("bdsim")
        row(f"bdsim {v} PID_S", lambda: bdsim_setup(p, "PID_S"), bd_steps, bd_repeats,
            reference=pid_reference(False))
        row(f"bdsim {v} 6-block", lambda: bdsim_setup(p, "6-block"), bd_steps, bd_repeats,
            reference=pid_reference(True))

    def us_per_block_step(res, blocks=BLOCKS):
        return statistics.median(res["times"]) / (res["steps"] * blocks) * 1e6

    def found(name):
        r = next(((r, b) for label, r, _, b in rows if label == name and r), None)
        return us_per_block_step(*r) if r else None

    sl_us = found("servolink")

    print()
    print(f"6-block discrete PID loop, Ts = {p['Ts']} s; medians of the timed runs; "
          f"us/block-step = median / (steps * {BLOCKS}) * 1e6")
    print(f"python {sys.version.split()[0]}, {sys.platform}")
    head = (f"{'engine':<28} {'steps':>7} {'runs':>4} {'median s':>10} {'min s':>10} "
            f"{'max s':>10} {'us/blk-step':>11} {'/servolink':>11}  notes")
    print(head)
    print("-" * len(head))
    for label, res, note, blocks in rows:
        if res is None:
            print(f"{label:<28} {'-':>7} {'-':>4} {'-':>10} {'-':>10} {'-':>10} {'-':>11} "
                  f"{'-':>11}  {note}")
            continue
        us = us_per_block_step(res, blocks)
        ratio = f"{us / sl_us:.1f}" if sl_us else "n/a"
        t = res["times"]
        print(f"{label:<28} {res['steps']:>7} {len(t):>4} {statistics.median(t):>10.4f} "
              f"{min(t):>10.4f} {max(t):>10.4f} {us:>11.3f} {ratio:>11}  {note}")
    print()
    bd_rows = [(label, r) for label, r, _, _ in rows if label.startswith("bdsim") and r]
    if sl_us is None:
        print("goal (<= 1 us/block-step, >= 15x faster than bdsim): "
              "not measured, servolink engine not available")
    else:
        print(f"goal: servolink {sl_us:.3f} us/block-step (target <= 1): "
              f"{'PASS' if sl_us <= 1.0 else 'FAIL'}")
        for label, r in bd_rows:
            ratio = us_per_block_step(r) / sl_us
            print(f"goal: {label} / servolink = {ratio:.1f}x (target >= 15): "
                  f"{'PASS' if ratio >= 15 else 'FAIL'}")
        bare_us = found("bare method call (6/step)")
        ratio = sl_us / bare_us
        print(f"goal: PID loop / bare method call = {ratio:.1f}x per block-step "
              f"(<= ~15x bare, PASS up to {BARE_GOAL:g}x): "
              f"{'PASS' if ratio <= BARE_GOAL else 'FAIL'}")
        chart_us = found(CHART_LABEL)
        if chart_us is None:
            print(f"goal: chart loop <= {CHART_GOAL:g}x PID loop per block-step: "
                  "not measured")
        else:
            ratio = chart_us / sl_us
            print(f"goal: chart loop {chart_us:.3f} / PID loop {sl_us:.3f} us/block-step = "
                  f"{ratio:.2f}x; chart loop <= {CHART_GOAL:g}x PID loop per block-step: "
                  f"{'PASS' if ratio <= CHART_GOAL else 'FAIL'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
