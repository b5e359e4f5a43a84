"""The FMU's binary lands in the binaries/ folder of the machine that built it, as fmpy
names it (issue 12): not a hard-coded linux64 / x86_64-linux."""
from __future__ import annotations

import os
import shutil
import zipfile

import pytest

fmpy = pytest.importorskip("fmpy")

from servolink.codegen.extract import extract  # noqa: E402
from servolink.codegen.fmi import export_fmu, package  # noqa: E402
from servolink.codegen.model_c import generate  # noqa: E402

from .test_fmu_export import CONTROLLER, LOOP  # noqa: E402

HAVE_CC = any(shutil.which(c) for c in (os.environ.get("CC") or "cc", "cc", "gcc", "clang"))


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    root = tmp_path_factory.mktemp("platform")
    (root / "pi.yaml").write_text(CONTROLLER)
    (root / "loop.yaml").write_text(LOOP)
    return str(root / "loop.yaml")


@pytest.mark.skipif(not HAVE_CC, reason="no C compiler")
@pytest.mark.parametrize("fmi", [2, 3])
def test_the_binary_is_in_the_folder_fmpy_reports(graph, tmp_path, fmi):
    path = export_fmu(graph, "controller", str(tmp_path / "c.fmu"), fmi=fmi)
    with zipfile.ZipFile(path) as archive:
        binaries = [n for n in archive.namelist() if n.startswith("binaries/")]
    folder = fmpy.platform if fmi == 2 else fmpy.platform_tuple
    assert binaries == [f"binaries/{folder}/controller.so"]
    assert folder in fmpy.supported_platforms(path) or fmi == 3


@pytest.mark.parametrize("fmi, tuple_, legacy, want", [
    (3, "aarch64-linux", "linux64", "binaries/aarch64-linux/"),
    (2, "aarch64-linux", "linux64", "binaries/linux64/"),  # FMI 2 has no aarch64 name
    (3, "x86_64-darwin", "darwin64", "binaries/x86_64-darwin/"),
])
def test_the_folder_follows_the_detected_platform(graph, monkeypatch, fmi, tuple_, legacy,
                                                  want):
    monkeypatch.setattr(fmpy, "platform_tuple", tuple_)
    monkeypatch.setattr(fmpy, "platform", legacy)
    monkeypatch.setattr(package, "build_binary", lambda code, fmi: b"not compiled")
    code = generate(extract(graph, "controller"))
    files = package.fmu_files(code, fmi)
    assert [n for n in files if n.startswith("binaries/")] == [want + "controller.so"]
