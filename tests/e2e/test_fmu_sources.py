"""The FMU's sources/ describe their own rebuild (issue 12, items 7 and 8): FMI 3's
buildDescription.xml and FMI 2's SourceFiles list every file to compile, the listed files
and what they #include are all in sources/, and the description carries the compiler
options the bit-identical results need; a build from the description alone gives an FMU
that fmpy validates and runs."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import zipfile
import xml.etree.ElementTree as ET

import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.model_description import read_build_description, read_model_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from servolink.codegen.build import compiler  # noqa: E402
from servolink.codegen.fmi import export_fmu  # noqa: E402
from servolink.codegen.fmi.package import REQUIRED_CFLAGS, fmi_headers, write_zip  # noqa: E402

from .test_fmu_export import CONTROLLER, LOOP  # noqa: E402

HAVE_CC = any(shutil.which(c) for c in (os.environ.get("CC") or "cc", "cc", "gcc", "clang"))
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    root = tmp_path_factory.mktemp("src")
    (root / "pi.yaml").write_text(CONTROLLER)
    (root / "loop.yaml").write_text(LOOP)
    return str(root / "loop.yaml")


def compiler_options(unzipdir) -> list[str]:
    """FMI 3 SourceFileSet compilerOptions (fmpy reads the set but not this attribute)."""
    root = ET.parse(os.path.join(unzipdir, "sources", "buildDescription.xml")).getroot()
    return root.find("BuildConfiguration/SourceFileSet").get("compilerOptions", "").split()


def source_set(unzipdir, fmi):
    if fmi == 3:
        configs = read_build_description(unzipdir, validate=True)  # against the schema
    else:
        configs = read_model_description(unzipdir).buildConfigurations
    assert len(configs) == 1 and len(configs[0].sourceFileSets) == 1
    assert configs[0].modelIdentifier == "controller"
    return configs[0].sourceFileSets[0]


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_listed_sources_are_complete(graph, tmp_path, fmi):
    path = export_fmu(graph, "controller", str(tmp_path / "s.fmu"), fmi=fmi, sources_only=True)
    with zipfile.ZipFile(path) as archive:
        archive.extractall(tmp_path / "fmu")
    sources = tmp_path / "fmu" / "sources"
    files = source_set(str(tmp_path / "fmu"), fmi)
    listed = files.sourceFiles
    assert listed and all((sources / f).is_file() for f in listed), listed
    headers = set(os.listdir(fmi_headers()))
    seen, todo = set(), list(listed)
    while todo:  # every #include "..." of what is compiled ships in sources/ (or is FMI's)
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for inc in INCLUDE.findall((sources / name).read_text()):
            if (sources / inc).is_file():
                todo.append(inc)
            else:
                assert inc in headers, f"{name} includes {inc}, not in sources/"
    # every C file is compiled: listed, or #included by a listed one (fmu_common.c)
    assert {p.name for p in sources.glob("*.c")} <= seen
    if fmi == 3:
        assert files.language == "C99"
        assert all(flag in compiler_options(str(tmp_path / "fmu")) for flag in REQUIRED_CFLAGS)


@pytest.mark.skipif(not HAVE_CC, reason="no C compiler")
def test_a_build_from_the_fmi3_description_alone_runs(graph, tmp_path):
    path = export_fmu(graph, "controller", str(tmp_path / "s.fmu"), fmi=3, sources_only=True)
    unzipdir = tmp_path / "fmu"
    with zipfile.ZipFile(path) as archive:
        archive.extractall(unzipdir)
    files = source_set(str(unzipdir), 3)
    sources = unzipdir / "sources"
    out = unzipdir / "binaries" / fmpy.platform_tuple / "controller.so"
    out.parent.mkdir(parents=True)
    args = [compiler(), "-std=c99", *compiler_options(str(unzipdir)), "-fPIC", "-shared",
            *[f"-D{d.name}" + (f"={d.value}" if d.value else "")
              for d in files.preprocessorDefinitions],
            *[f"-I{sources / d}" for d in files.includeDirectories],
            f"-I{sources}", f"-I{fmi_headers()}", *[str(sources / f) for f in files.sourceFiles],
            "-o", str(out), "-lm"]
    subprocess.run(args, check=True, capture_output=True, text=True)
    files = {p.relative_to(unzipdir).as_posix(): p.read_bytes()
             for p in sorted(unzipdir.rglob("*")) if p.is_file()}
    rebuilt = str(tmp_path / "rebuilt.fmu")
    write_zip(files, rebuilt)
    assert validate_fmu(rebuilt) == []
    assert len(fmpy.simulate_fmu(rebuilt, stop_time=0.2)) == 21
