"""One wheel for every Python: the extension is built against the stable ABI of
CPython 3.9 (pyo3 ``abi3-py39``), and the pure-Python part is valid Python 3.9. The
wheel itself is built, installed into a fresh environment and imported by
``.ci/wheel`` (README, "A wheel for a machine without Rust")."""

from __future__ import annotations

import ast
import pathlib
import re
import sys

import lqgltr
from lqgltr import _core

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_extension_is_built_for_the_stable_abi():
    name = pathlib.Path(_core.__file__).name
    if sys.platform == "win32":
        assert name == "_core.pyd", name
    else:
        # a version-specific build (a stale one in an old checkout, too) would be
        # _core.cpython-3XY-….so: delete it and reinstall
        assert name.startswith("_core.abi3."), name


def test_abi3_floor_and_requires_python_agree():
    cargo = (ROOT / "Cargo.toml").read_text(encoding="utf-8")
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    floor = re.search(r'features = \["abi3-py3(\d+)"\]', cargo)
    assert floor, "pyo3 must be built with an abi3-py3X feature"
    assert f'requires-python = ">=3.{floor.group(1)}"' in pyproject
    assert ".ci/wheel" in (ROOT / ".ci" / "run").read_text(encoding="utf-8")


def test_package_is_valid_python_39():
    for path in sorted(pathlib.Path(lqgltr.__file__).parent.glob("*.py")):
        ast.parse(path.read_text(encoding="utf-8"), filename=str(path), feature_version=(3, 9))
