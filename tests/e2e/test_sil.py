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


HAVE_CC = any(shutil.which(c) for c in (os.environ.get("CC") or "cc", "cc", "gcc"))
# Only a missing compiler skips: a missing export-fmu command or C emitter fails the
# fixture below (it runs `servolink export-fmu` and checks the FMU was written).
pytestmark = pytest.mark.skipif(not HAVE_CC, reason="no C compiler")


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def sil_graph(request, tmp_path_factory):
    """Export the controller; write the loop with the controller instance replaced by an
    FMU block of the same name (its ports are named as the subsystem's)."""
    from servolink.runtime.app.cli import main
    folder = tmp_path_factory.mktemp(f"sil{request.param}")
    fmu = str(folder / "pan_controller.fmu")
    rc = main(["export-fmu", LOOP, "--subsystem", "controller", "-o", fmu,
               "--fmi", str(request.param)])
    assert rc == 0 and os.path.isfile(fmu)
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
