"""The generated C forbids floating-point contraction in the code itself (issue 12, item
7): a hostile rebuild of the model sources (`-O3 -mfma -ffp-contract=fast`, what a user's
CMake or fmpy's compile may do) emits no fused multiply-add, and where the CPU has FMA
the rebuilt model still computes bit for bit what the Python simulation computes."""
from __future__ import annotations

import os
import platform
import subprocess

import pytest

from servolink.codegen.build import compiler, write_sources

from .test_emitters import ARITH_DUT, ARITH_TOP, PID_TOP, _pid_dut, export

HOSTILE = ["-std=c99", "-O3", "-mfma", "-ffp-contract=fast"]

pytestmark = pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"),
                                reason="-mfma and vfmadd are x86_64")


def cpu_has_fma() -> bool:
    try:
        with open("/proc/cpuinfo") as handle:
            return any(line.startswith("flags") and " fma" in line for line in handle)
    except OSError:
        return False


def fused(obj: str) -> int:
    dump = subprocess.run(["objdump", "-d", obj], capture_output=True, text=True,
                          check=True).stdout
    return sum("vfmadd" in line or "vfmsub" in line or "vfnmadd" in line
               or "vfnmsub" in line for line in dump.splitlines())


def hostile_build(code, folder, shared: bool) -> str:
    write_sources(code, folder, with_main=False)
    source = os.path.join(folder, f"{code.name}_model.c")
    out = os.path.join(folder, f"lib{code.name}_hostile.so" if shared else "model.o")
    args = [compiler(), *HOSTILE, f"-I{folder}", source, "-o", out]
    args += ["-fPIC", "-shared", "-lm"] if shared else ["-c"]
    subprocess.run(args, check=True, capture_output=True, text=True)
    return out


@pytest.mark.parametrize("case", ["pid", "arith"])
def test_hostile_rebuild_has_no_fma_and_stays_bit_identical(tmp_path, case):
    dut, top = (_pid_dut(), PID_TOP) if case == "pid" else (ARITH_DUT, ARITH_TOP)
    ex = export(tmp_path, dut, top)
    assert "#pragma STDC FP_CONTRACT OFF" in ex.code.source
    assert '#pragma GCC optimize ("fp-contract=off")' in ex.code.source
    obj = hostile_build(ex.code, str(tmp_path / "hostile"), shared=False)
    assert fused(obj) == 0, "the hostile rebuild fused multiply-adds"
    if not cpu_has_fma():
        pytest.skip("this CPU has no FMA: checked the instructions only")
    ex.lib = hostile_build(ex.code, str(tmp_path / "hostile"), shared=True)
    assert ex.compare(60) > 0
