"""The layering rules of DESIGN.md, checked on the source (not left to goodwill):

- only ``lvox.gui`` imports PySide6; only ``lvox.viz`` imports vtk / pyvista / pyvistaqt;
- only the demo and bench entry points import ``datasets_synthetic``; only ``lvox.bench`` imports Mitsuba;
  only ``lvox.denoise`` imports pyoidn;
- the C++ core (``core/include``, ``core/src``) never includes pybind11 or Python.h;
- ``import lvox`` loads none of Qt, VTK or the synthetic data package.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "app" / "lvox"

RULES = {
    # imported top-level module -> package paths (relative to app/lvox) allowed to import it
    "PySide6": ("gui/",),
    "vtk": ("viz/",),
    "vtkmodules": ("viz/",),
    "pyvista": ("viz/",),
    "pyvistaqt": ("viz/",),
    "datasets_synthetic": ("demo.py", "bench/"),
    "mitsuba": ("bench/",),
    "pyoidn": ("denoise.py",),  # one door to Open Image Denoise
}


def _imported_top_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) in (
                "import_module", "__import__"):
            if node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                found.add(node.args[0].value.split(".")[0])
    return found


def _python_files():
    return sorted(PACKAGE.rglob("*.py"))


def test_the_package_sources_are_found():
    names = {p.relative_to(PACKAGE).as_posix() for p in _python_files()}
    assert {"__init__.py", "scene.py", "render.py", "demo.py"} <= names


@pytest.mark.parametrize("module", sorted(RULES))
def test_import_rules(module):
    offenders = []
    for path in _python_files():
        rel = path.relative_to(PACKAGE).as_posix()
        if module in _imported_top_modules(path) and not rel.startswith(RULES[module]):
            offenders.append(rel)
    assert not offenders, f"{module} may only be imported from {RULES[module]}, found in {offenders}"


def test_the_rule_checker_catches_a_violation(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import os\nfrom PySide6.QtWidgets import QWidget\nimportlib.import_module('pyvista')\n")
    assert {"PySide6", "pyvista"} <= _imported_top_modules(bad)


def test_core_knows_nothing_of_python():
    offenders = []
    for folder in ("include", "src"):
        for path in (ROOT / "core" / folder).rglob("*"):
            if path.suffix in (".h", ".hpp", ".cpp", ".cc") and any(
                    word in path.read_text(encoding="utf-8") for word in ("pybind11", "Python.h", "PyObject")):
                offenders.append(str(path.relative_to(ROOT)))
    assert not offenders, f"Python in the C++ core: {offenders}"


def test_importing_lvox_loads_no_gui_vtk_or_synthetic_data():
    code = ("import sys, lvox, lvox.render, lvox.scene, lvox.transfer, lvox.io.image, lvox.cli;"
            "bad = [m for m in ('PySide6', 'vtk', 'vtkmodules', 'pyvista', 'datasets_synthetic') if m in sys.modules];"
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
