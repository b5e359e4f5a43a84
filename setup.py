"""The package list is derived from the folders: the user's top level (blocks/, runtime/,
codegen/) maps onto the import package `servolink`, so every folder with an __init__.py
below them is a package, and a new block family needs no entry here or in pyproject.toml."""
from setuptools import find_packages, setup

TOP_LEVEL = ("blocks", "runtime", "codegen")

setup(
    packages=[f"servolink.{name}" for name in find_packages(
        include=[pattern for top in TOP_LEVEL for pattern in (top, f"{top}.*")])],
    package_dir={f"servolink.{top}": top for top in TOP_LEVEL},
)
