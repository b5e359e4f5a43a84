"""A block written in someone else's package, with its C emitter, reaches every derived
view of servolink with nothing in servolink edited: `servolink blocks`, the JSON Schema,
/api/model of a running graph and an exported FMU's modelDescription (and the FMU itself).

The package is a real one on PYTHONPATH with a dist-info that names it in the
`servolink.blocks` entry-point group, exactly what `pip install` of a package with
`[project.entry-points."servolink.blocks"]` leaves behind. Every command is the real
CLI in a subprocess. Expected values are the block's declared bounds, written by hand,
and the deadband's outputs worked out by hand from its formula."""
import json
import os
import re
import subprocess
import sys
import textwrap
import urllib.request
import xml.etree.ElementTree as ET
import zipfile

import jsonschema
import pytest

fmpy = pytest.importorskip("fmpy", reason="needs the fmu extra (fmpy)")
from fmpy.fmi2 import FMU2Slave  # noqa: E402

BLOCK = '''
from servolink.runtime.api.block import Block, In, Out
from servolink.runtime.api.params import Param


class Deadband(Block):
    """Zero inside a dead band, the input clipped to a window outside it."""

    emitter = "acme_blocks.c_code:DeadbandEmitter"
    inputs = (In("u"),)
    outputs = (Out("y"),)
    width = Param("float", 0.5, min=0.0, max=10.0, units="V", tunable=True,
                  doc="half width of the dead band")
    window = Param("pair", [-1.0, 1.0], min=-5.0, max=5.0, units="V", tunable=True,
                   doc="output limits")

    def output(self, u):
        if abs(u) < self.width:
            return 0.0
        lo, hi = self.window
        return min(max(u, float(lo)), float(hi))
'''

EMITTER = '''
from servolink.codegen.emitter import Emitter


class DeadbandEmitter(Emitter):
    def parameters(self):
        return [self.param("width"), self.param("window")]

    def output(self, ins, outs):
        u, w = ins[0], self.param_ref("width")
        lo, hi = self.param_ref("window", 0), self.param_ref("window", 1)
        clipped = f"(({hi}) < (({lo}) > ({u}) ? ({lo}) : ({u})) ? ({hi}) : " \\
                  f"(({lo}) > ({u}) ? ({lo}) : ({u})))"
        return [f"{outs[0]} = (fabs({u}) < {w}) ? 0.0 : {clipped};"]
'''

SUBSYSTEM = """
servolink: 1
inputs: [u]
outputs: [y]
blocks:
  db: {type: Deadband, params: {width: 0.2}}
links:
  - u -> db.u
  - db.y -> y
"""

TOP = """
servolink: 1
rate: 0.1
blocks:
  wave: {type: Sine, params: {amplitude: 3.0, frequency: 1.0}}
  ctl: {subsystem: ctl.yaml}
links:
  - wave.y -> ctl.u
"""


@pytest.fixture(scope="module")
def acme(tmp_path_factory):
    root = tmp_path_factory.mktemp("acme")
    package = root / "acme_blocks"
    (package / "filters").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "filters" / "__init__.py").write_text('"""Filters."""\n')
    (package / "filters" / "deadband.py").write_text(textwrap.dedent(BLOCK))
    (package / "c_code.py").write_text(textwrap.dedent(EMITTER))
    info = root / "acme_blocks-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: acme-blocks\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[servolink.blocks]\nacme = acme_blocks\n")
    (root / "ctl.yaml").write_text(SUBSYSTEM.lstrip())
    (root / "top.yaml").write_text(TOP.lstrip())
    env = {**os.environ, "PYTHONPATH": str(root)}
    return root, env


def servolink(env, *args, **kwargs):
    return subprocess.run([sys.executable, "-m", "servolink.runtime.app.cli", *args],
                          env=env, capture_output=True, text=True, timeout=120, **kwargs)


def test_listed_by_servolink_blocks_in_its_family(acme):
    root, env = acme
    listing = servolink(env, "blocks")
    assert listing.returncode == 0, listing.stderr
    row = next(line for line in listing.stdout.splitlines() if line.startswith("Deadband "))
    assert row.split()[1] == "filters"  # the package it lives in
    page = servolink(env, "blocks", "Deadband").stdout
    assert "[lo, hi] with lo <= hi in [-5, 5] (V)" in page
    assert "a number in [0, 10] (V)" in page


def test_in_the_json_schema_with_its_bounds_and_pair(acme):
    root, env = acme
    done = servolink(env, "schema", "-o", str(root / "schema.json"))
    assert done.returncode == 0, done.stderr
    validator = jsonschema.Draft202012Validator(json.loads((root / "schema.json").read_text()))

    def errors(params):
        graph = {"servolink": 1, "blocks": {"d": {"type": "Deadband", "params": params}}}
        return list(validator.iter_errors(graph))

    assert errors({"width": 0.2, "window": [-2, 3]}) == []
    assert errors({"width": 11})  # above max 10
    assert errors({"window": [3, -2]})  # lo > hi
    assert errors({"window": [-6, 1]})  # below min -5
    assert errors({"window": [1]})  # not a pair
    assert errors({"gain": 1})  # not a parameter of it


def test_in_api_model_of_a_running_graph(acme):
    root, env = acme
    run = subprocess.Popen([sys.executable, "-m", "servolink.runtime.app.cli", "run",
                            str(root / "top.yaml"), "--tune", "0", "--duration", "600"],
                           env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                           text=True)
    try:
        url = None
        for line in run.stderr:
            found = re.search(r"tuning server: (http://\S+)", line)
            if found:
                url = found.group(1)
                break
        assert url, "the run printed no tuning server address"
        base = url.split("?")[0].rstrip("/")
        with urllib.request.urlopen(base + "/api/secret", timeout=30) as reply:
            secret = json.load(reply)["secret"]  # a client that is not a browser asks
        request = urllib.request.Request(base + "/api/model",
                                         headers={"X-Servolink-Secret": secret})
        with urllib.request.urlopen(request, timeout=30) as reply:
            model = json.load(reply)
    finally:
        run.terminate()
        run.communicate(timeout=60)
    block = next(b for b in model["blocks"] if b["path"] == "ctl/db")
    assert block["type"] == "Deadband"
    params = {p["name"]: p for p in block["params"]}
    assert (params["width"]["kind"], params["width"]["min"], params["width"]["max"],
            params["width"]["units"], params["width"]["value"]) == ("float", 0.0, 10.0, "V",
                                                                    0.2)
    window = params["window"]
    assert (window["kind"], window["min"], window["max"], window["wrap"], window["value"]) == \
        ("pair", -5.0, 5.0, False, [-1.0, 1.0])


def test_in_an_exported_fmu(acme):
    root, env = acme
    fmu = root / "ctl.fmu"
    done = servolink(env, "export-fmu", str(root / "top.yaml"), "--subsystem", "ctl",
                     "-o", str(fmu))
    assert done.returncode == 0, done.stderr
    with zipfile.ZipFile(fmu) as archive:
        description = ET.fromstring(archive.read("modelDescription.xml"))
    variables = {v.get("name"): v for v in description.iter("ScalarVariable")}
    width = variables["db.width"].find("Real")
    assert (width.get("unit"), float(width.get("min")), float(width.get("max")),
            float(width.get("start"))) == ("V", 0.0, 10.0, 0.2)
    for j, start in ((1, -1.0), (2, 1.0)):
        real = variables[f"db.window[{j}]"].find("Real")
        assert (float(real.get("min")), float(real.get("max")), float(real.get("start"))) == \
            (-5.0, 5.0, start)
    assert "V" in [u.get("name") for u in description.iter("Unit")]

    # the compiled FMU computes the deadband: |u| < 0.2 -> 0, else u clipped to [-1, 1]
    md = fmpy.read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="acme")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    outputs = []
    t = 0.0
    for u in (0.1, -0.15, 0.7, 3.0, -4.0):
        slave.setReal([refs["u"]], [u])
        slave.doStep(t, 0.1)
        t += 0.1
        outputs.append(slave.getReal([refs["y"]])[0])
    slave.terminate()
    slave.freeInstance()
    assert outputs == [0.0, 0.0, 0.7, 1.0, -1.0]


def test_a_broken_block_package_is_named_not_a_traceback(tmp_path):
    """A package whose block cannot be defined (a parameter named `rate`, which is
    reserved) stops every command with one line naming the package and the entry point."""
    package = tmp_path / "broken_blocks"
    package.mkdir()
    (package / "__init__.py").write_text(textwrap.dedent('''
        from servolink.runtime.api.block import Block, Out
        from servolink.runtime.api.params import Param

        class Clash(Block):
            """A parameter with a reserved name."""
            outputs = (Out("y"),)
            rate = Param("float", 1.0)

            def output(self):
                return 1.0
    '''))
    info = tmp_path / "broken_blocks-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-blocks\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[servolink.blocks]\nbroken = broken_blocks\n")
    done = servolink({**os.environ, "PYTHONPATH": str(tmp_path)}, "blocks")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert "the block package 'broken_blocks' (entry point 'broken' of broken-blocks 0.1)" \
        in done.stderr and "reserved" in done.stderr
