"""Software in the loop: the pan-servo closed loop (graphs/pan_servo_loop.yaml) run twice,
once with the Python controller subsystem and once with that subsystem exported as an
FMU (`servolink export-fmu`, FMI 2 and 3) in an FMU block; the trajectories must be
identical to the last bit, including a controller gain tuned mid-run."""
from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
import yaml

from servolink.runtime.run.scheduler import Simulator
from servolink.runtime.build.compiler import compile_file
from tests.paths import REPO

ROOT = REPO
LOOP = os.path.join(ROOT, "graphs", "pan_servo_loop.yaml")
SCENARIOS = {
    "step": {},
    "limits": {"sine_amp_deg": 150.0, "sine_w": 0.5, "target_step_deg": 0.0},
    "moving": {"target_step_deg": 17.3, "sine_amp_deg": 10.0, "sine_w": 2.0},
}


def _export_unavailable() -> str | None:
    try:
        from servolink.runtime.app import cli
        parser = getattr(cli, "build_parser", None)
        text = open(cli.__file__).read()
    except Exception as exc:  # noqa: BLE001
        return f"servolink CLI not importable: {exc}"
    del parser
    if "export-fmu" not in text:
        return "the export-fmu command is not there yet (codegen/fmi, runtime/cli.py)"
    if shutil.which(os.environ.get("CC", "cc")) is None and shutil.which("gcc") is None:
        return "no C compiler"
    from servolink.codegen.emitters import EMITTERS
    if "Quantizer" not in EMITTERS:
        return "Quantizer has no C emitter yet (codegen/emitters), so the controller " \
               "cannot be exported"
    return None


pytestmark = pytest.mark.skipif(_export_unavailable() is not None,
                                reason=str(_export_unavailable()))


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def sil_graph(request, tmp_path_factory):
    """Export the controller; write the loop with the controller instance replaced by an
    FMU block of the same name (its ports are named as the subsystem's)."""
    from servolink.runtime.app.cli import main
    folder = tmp_path_factory.mktemp(f"sil{request.param}")
    fmu = str(folder / "pan_controller.fmu")
    rc = main(["export-fmu", LOOP, "--subsystem", "controller", "-o", fmu,
               "--fmi", str(request.param)])
    assert rc in (0, None) and os.path.isfile(fmu)
    doc = yaml.safe_load(open(LOOP))
    assert "subsystem" in doc["blocks"]["controller"]
    doc["blocks"]["controller"] = {"type": "FMU", "params": {"file": fmu}}
    path = folder / "pan_servo_loop_sil.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


def _run(graph, sets, output, steps=300, tune=None):
    model = compile_file(graph, sets)
    sim = Simulator(model, log=["servo.y", "frame_delay.y", output])
    sim.start()
    if tune is None:
        sim.advance(steps)
    else:
        sim.advance(steps // 2)
        sim.stage(tune)
        sim.advance(steps - steps // 2)
    sim.stop()
    return {name: list(values) for name, (_, values) in sim.recorded().items()}


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_python_and_fmu_controllers_give_identical_trajectories(sil_graph, scenario):
    sets = SCENARIOS[scenario]
    py = _run(LOOP, sets, "controller/quantize.y")
    fmu = _run(sil_graph, sets, "controller.angle_cmd_deg")
    assert fmu["controller.angle_cmd_deg"] == py["controller/quantize.y"]
    assert fmu["servo.y"] == py["servo.y"]
    assert fmu["frame_delay.y"] == py["frame_delay.y"]
    assert len(set(py["controller/quantize.y"])) > 5  # the loop really moved


def test_identical_with_a_gain_tuned_mid_run(sil_graph):
    sets = SCENARIOS["moving"]
    py = _run(LOOP, sets, "controller/quantize.y", tune={"controller.Kp": 0.2})
    fmu = _run(sil_graph, sets, "controller.angle_cmd_deg",
               tune={"controller.parameters": {"Kp": 0.2}})
    untuned = _run(LOOP, sets, "controller/quantize.y")
    assert py["servo.y"] != untuned["servo.y"]  # the tuning did something
    assert fmu["servo.y"] == py["servo.y"]
    assert fmu["controller.angle_cmd_deg"] == py["controller/quantize.y"]
    assert np.all(np.isfinite(fmu["servo.y"]))
