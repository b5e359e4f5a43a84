"""What the back-to-back emitter tests share: a subsystem under test (`dut`) fed by one
periodic Constant per inport (k<inport>), exported as C and built as a shared library;
and its Python simulation with the Constants' values staged before every tick."""
from __future__ import annotations

from servolink.codegen.build import build_shared
from servolink.codegen.extract import extract
from servolink.codegen.model_c import generate
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator


def top_graph(inports) -> str:
    """The top graph: a Constant k<name> per inport of dut.yaml, at the base rate 0.1 s."""
    lines = ["servolink: 1", "rate: 0.1", "blocks:"]
    lines += [f"  k{name}: {{type: Constant, rate: 0.1, params: {{value: 0.0}}}}"
              for name in inports]
    lines += ["  dut: {subsystem: dut.yaml}", "links:"]
    lines += [f"  - k{name}.y -> dut.{name}" for name in inports]
    return "\n".join(lines) + "\n"


def export_graph(folder, dut_text: str, inports) -> dict:
    """dut.yaml and its top graph written to folder; the subsystem extracted, generated and
    built: {"top": path, "sub", "code", "lib"}."""
    (folder / "dut.yaml").write_text(dut_text)
    top = folder / "top.yaml"
    top.write_text(top_graph(inports))
    sub = extract(str(top), "dut")
    code = generate(sub)
    return {"top": str(top), "sub": sub, "code": code,
            "lib": build_shared(code, str(folder / "build"))}


def python_outputs(exported: dict, staged_by_tick) -> dict:
    """{outport: [value per tick]}: the simulation with staged_by_tick[k] (a dict of
    parameter name -> value, e.g. {"ka.value": 1.5}) staged before tick k."""
    sub = exported["sub"]
    signals = sub.model.signals
    outputs = {p.name: signals[p.slot].name for p in sub.outputs}
    sim = Simulator(compile_file(exported["top"]), log=sorted(set(outputs.values())))
    sim.start()
    try:
        for staged in staged_by_tick:
            sim.stage(staged)
            sim.advance(1)
    finally:
        sim.stop()
    ticks = len(staged_by_tick)
    rec = {name: dict(zip(*sim.recorders[name])) for name in outputs.values()}
    return {port: [rec[signal][k] for k in range(ticks)] for port, signal in outputs.items()}
