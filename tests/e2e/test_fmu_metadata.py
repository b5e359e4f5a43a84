"""FMU variable metadata (issue 12, item 6): ports take the docs and units of the block
ports they connect, workspace parameters the units of what they set, parameters the
exported configuration ignores are left out, and a parameter declared as a list is named
element by element even with one element. Expected values written by hand."""
from __future__ import annotations

import os
import shutil
import zipfile
import xml.etree.ElementTree as ET

import pytest

from servolink.blocks.control.discrete_pid import DiscretePID
from servolink.codegen.extract import extract
from servolink.codegen.model_c import generate
from servolink.runtime.api.block import In, Out

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PAN_LOOP = os.path.join(ROOT, "graphs", "pan_servo_loop.yaml")
HAVE_CC = any(shutil.which(c) for c in (os.environ.get("CC") or "cc", "cc", "gcc", "clang"))

PID = """servolink: 1
inputs: [e]
outputs: [u]
parameters:
  ki: 2.0
  mixed: 0.5
blocks:
  pid: {type: DiscretePID, params: {P: 1.0, I: $ki, upper_limit: 2, lower_limit: -2,
                                    anti_windup: AW, tracking: TRACK}}
  k: {type: Constant, params: {value: $ki}}
  g: {type: Gain, params: {k: $mixed}}
  d: {type: DiscretePID, params: {D: $mixed, N: 5}}
  add: {type: Sum, params: {signs: "++++"}}
links:
  - e -> pid.e, g.u, d.e
  - pid.u -> add.u1
  - k.y -> add.u2
  - g.y -> add.u3
  - d.u -> add.u4
  - add.y -> u
TRACKLINK"""
TOP = """servolink: 1
rate: 0.1
blocks:
  src: {type: Step, params: {step_time: 0.2}}
  dut: {subsystem: dut.yaml}
links:
  - src.y -> dut.e
"""


def _sub(tmp_path, dut, top=TOP):
    (tmp_path / "dut.yaml").write_text(dut)
    (tmp_path / "top.yaml").write_text(top)
    return extract(str(tmp_path / "top.yaml"), "dut")


def _pid(tmp_path, aw="clamping", tracking=False):
    dut = PID.replace("TRACKLINK", "  - e -> pid.track\n" if tracking else "")
    dut = dut.replace("AW", aw).replace("TRACK", "true" if tracking else "false")
    return {v.name: v for v in generate(_sub(tmp_path, dut)).variables}


def test_pid_exports_kb_and_kt_only_where_they_act(tmp_path):
    clamping = _pid(tmp_path)
    assert "pid.Kb" not in clamping and "pid.Kt" not in clamping
    back = _pid(tmp_path, "back_calculation")
    assert "pid.Kb" in back and "pid.Kt" not in back
    track = _pid(tmp_path, "none", tracking=True)
    assert "pid.Kt" in track and "pid.Kb" not in track


def test_workspace_parameter_takes_the_units_of_what_it_sets(tmp_path):
    v = _pid(tmp_path)
    # ki sets pid.I (1/s) and a Constant's value (no units declared): 1/s
    assert v["ki"].units == "1/s"
    assert "pid.I" in v["ki"].description and "k.value" in v["ki"].description
    # mixed sets a Gain's k (none) and a PID's D (s): s
    assert v["mixed"].units == "s"


def test_workspace_parameter_with_disagreeing_units_has_none(tmp_path):
    dut = """servolink: 1
inputs: [e]
outputs: [u]
parameters:
  mixed: 0.5
blocks:
  a: {type: DiscretePID, params: {N: $mixed}}
  b: {type: DiscretePID, params: {D: $mixed, N: 5}}
  add: {type: Sum, params: {signs: "++"}}
links:
  - e -> a.e, b.e
  - a.u -> add.u1
  - b.u -> add.u2
  - add.y -> u
"""
    v = {x.name: x for x in generate(_sub(tmp_path, dut)).variables}
    assert v["mixed"].units == ""  # 1/s (a.N) and s (b.D) disagree
    assert len(v["mixed"].fields) == 2  # it stands for both


def test_transfer_function_with_one_numerator_coefficient_is_indexed(tmp_path):
    dut = """servolink: 1
inputs: [e]
outputs: [y]
blocks:
  tf: {type: DiscreteTransferFunction, params: {num: [0.25], den: [1, -0.5]}}
  ud: {type: UnitDelay, params: {initial: [0.5]}}
  ud2: {type: UnitDelay, params: {initial: 0.5}}
  add: {type: Sum, params: {signs: "+++"}}
links:
  - e -> tf.u, ud.u, ud2.u
  - tf.y -> add.u1
  - ud.y -> add.u2
  - ud2.y -> add.u3
  - add.y -> y
"""
    v = {x.name: x for x in generate(_sub(tmp_path, dut)).variables}
    assert {"tf.num[1]", "tf.den[1]", "tf.den[2]", "ud.initial[1]", "ud2.initial"} <= set(v)
    assert "tf.num" not in v and "ud.initial" not in v
    assert v["tf.num[1]"].start == 0.25 and v["ud.initial[1]"].start == 0.5


def _md(fmu, folder):
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    return ET.parse(os.path.join(folder, "modelDescription.xml")).getroot(), \
        open(os.path.join(folder, "documentation", "index.html")).read()


def _vars(root, fmi):
    if fmi == 2:
        return {sv.get("name"): (sv, sv.find("Real")) for sv in root.iter("ScalarVariable")}
    return {v.get("name"): (v, v) for v in root.iter("Float64")}


@pytest.mark.skipif(not HAVE_CC, reason="no C compiler")
@pytest.mark.parametrize("fmi", [2, 3])
def test_pan_controller_ports_carry_the_block_port_docs(tmp_path, fmi):
    from fmpy.validation import validate_fmu
    from servolink.codegen.fmi import export_fmu
    fmu = export_fmu(PAN_LOOP, "controller", str(tmp_path / "pan.fmu"), fmi=fmi)
    assert validate_fmu(fmu) == []
    root, doc = _md(fmu, tmp_path / "x")
    v = _vars(root, fmi)
    assert v["err_px"][0].get("causality") == "input"
    assert v["err_px"][0].get("description") == \
        "err_pos.a and err_neg.a: left operand; pid.e: error signal; direct feedthrough"
    assert v["angle_cmd_deg"][0].get("description") == \
        "quantize.y: u rounded to a multiple of interval"
    assert "subsystem inport" not in doc and "subsystem outport" not in doc
    text = open(os.path.join(tmp_path / "x", "modelDescription.xml")).read()
    assert "subsystem inport" not in text and "subsystem outport" not in text
    assert "pid.Kb" not in v and "pid.Kt" not in v  # clamping, no tracking
    assert v["Ki"][1].get("unit") == "1/s"


@pytest.mark.skipif(not HAVE_CC, reason="no C compiler")
@pytest.mark.parametrize("fmi", [2, 3])
def test_port_units_declared_on_block_ports_reach_the_model_description(tmp_path, fmi,
                                                                        monkeypatch):
    from fmpy.validation import validate_fmu
    from servolink.codegen.fmi import export_fmu
    monkeypatch.setattr(DiscretePID, "inputs", (
        In("e", kind="scalar", doc="error signal", units="deg"),
        *DiscretePID.inputs[1:]))
    monkeypatch.setattr(DiscretePID, "outputs", (
        Out("u", kind="scalar", doc="controller output", units="deg/s"),))
    dut = """servolink: 1
inputs: [e]
outputs: [u]
blocks:
  pid: {type: DiscretePID, params: {P: 1.0, I: 2.0}}
links:
  - e -> pid.e
  - pid.u -> u
"""
    _sub(tmp_path, dut)
    fmu = export_fmu(str(tmp_path / "top.yaml"), "dut", str(tmp_path / "dut.fmu"), fmi=fmi)
    assert validate_fmu(fmu) == []
    root, doc = _md(fmu, tmp_path / "x")
    v = _vars(root, fmi)
    assert v["e"][1].get("unit") == "deg" and v["u"][1].get("unit") == "deg/s"
    assert v["e"][0].get("description") == "pid.e: error signal"
    assert v["u"][0].get("description") == "pid.u: controller output"
    units = {u.get("name") for u in root.iter("Unit")}
    assert {"deg", "deg/s", "1/s"} <= units
    assert "deg/s" in doc
