"""The generated documentation and packaging cannot drift from the code."""
import os
import re
import shutil
import subprocess
import sys
import zipfile

import pytest

from servolink.runtime.api import registry
from servolink.runtime.app.reference import reference_page
from tests.unit.runtime.app.datasheets import check_reference
from tests.paths import REPO



def test_block_reference_page_is_up_to_date():
    with open(os.path.join(REPO, "docs", "blocks.md")) as handle:
        committed = handle.read()
    assert committed == reference_page(), (
        "docs/blocks.md is stale: run python -m servolink.runtime.app.reference docs/blocks.md")


def test_every_block_lives_in_its_family_folder():
    for name, cls in registry.all_blocks().items():
        assert cls.__module__.startswith(f"servolink.blocks.{cls.family}."), name


@pytest.mark.slow
def test_a_built_wheel_holds_every_package_folder(tmp_path):
    """The package list is derived (setup.py): build a real wheel and compare what it
    holds with the folders that have an __init__.py."""
    source = tmp_path / "source"  # setuptools writes build/ beside the sources: a copy
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                             check=True).stdout.split()
    for name in tracked:
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(os.path.join(REPO, name), source / name)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                    "-w", str(tmp_path), str(source)], check=True, capture_output=True)
    (wheel,) = tmp_path.glob("servolink-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        held = {os.path.dirname(n).replace("/", ".") for n in archive.namelist()
                if n.endswith("/__init__.py")}
    found = set()
    for top in ("blocks", "runtime", "codegen"):
        for root, _dirs, files in os.walk(os.path.join(REPO, top)):
            if "__init__.py" in files:
                rel = os.path.relpath(root, REPO).replace(os.sep, ".")
                found.add("servolink." + rel)
    assert "servolink.runtime.api" in found and found == held
    with zipfile.ZipFile(wheel) as archive:
        assert any(n.endswith("runtime/tuning/static/app.js") for n in archive.namelist())


def test_new_block_in_twenty_lines():
    from servolink.runtime.api.block import Block, In, Out
    from servolink.runtime.api.params import Param
    from servolink.runtime.api.testing import simulate

    class Deadband(Block):
        """y = 0 inside [-width, width], else u. Feedthrough: u."""

        inputs = (In("u"),)
        outputs = (Out("y"),)
        width = Param("float", 0.5, min=0, tunable=True, doc="half width")

        def output(self, u):
            return 0.0 if abs(u) <= self.width else u

    block = Deadband("db", {"width": 1.0})
    assert simulate(block, [(0.5,), (-2.0,), (1.0,)]) == [0.0, -2.0, 0.0]
    assert re.search(r"width", Deadband.params["width"].describe()["name"])


def test_every_block_reference_states_its_declared_timing_and_feedthrough():
    for cls in registry.all_blocks().values():
        check_reference(cls)
