"""The layering rules of DESIGN.md, checked on the source (not left to goodwill):

- only ``lvox.gui`` imports PySide6; only ``lvox.viz`` (and the readers of ``lvox.io._vtk``) import vtk / pyvista;
- only the demo and bench entry points import ``datasets_synthetic``; only ``lvox.bench`` imports Mitsuba;
  only ``lvox.denoise`` imports pyoidn;
- the C++ core (``core/include``, ``core/src``) never includes pybind11 or Python.h;
- ``import lvox`` loads none of Qt, VTK or the synthetic data package;
- lvox's own modules import only downward through the layers of ``LAYERS`` (io below the domain,
  the domain below rendering, rendering below the model, views and front ends).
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
    "vtk": ("viz/", "io/_vtk.py"),
    "vtkmodules": ("viz/", "io/_vtk.py"),
    "pyvista": ("viz/", "io/_vtk.py"),
    "pyvistaqt": ("viz/",),
    "datasets_synthetic": ("demo.py", "bench/"),
    "mitsuba": ("bench/",),
    "pyoidn": ("denoise.py",),  # one door to Open Image Denoise
    "distributed": ("batch/",),  # Dask runs batches, nothing else
    "dask": ("batch/",),
    "av": ("batch/video.py",),  # one door to PyAV
    "tqdm": ("progress.py",),  # every progress bar goes through lvox.progress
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


#: lvox's own layers, lowest first: a module imports only from its own layer or below (lazy imports
#: inside functions count too). Names are modules or packages, relative to ``lvox``.
LAYERS = [
    # base: errors, the core extension, file primitives, the data types
    {"errors", "_core", "atomic", "io.files", "io.memory", "volume", "mesh", "denoise", "progress",
     "sky"},
    {"_validation"},  # reading and checking JSON documents
    {"io", "generators", "volume_cache"},  # loaders and synthetic sources
    {"integrators", "transfer", "scene"},  # the domain model
    {"environment", "_assemble", "render", "settings_docs"},  # scene -> core, and the render call
    {"model", "viz", "demo", "bench", "batch", "contact_sheet"},  # the app's model (no Qt), VTK views, demo,
    # benchmarks, batches, the presets' contact sheet
    {"gui", "cli", "__main__", ""},  # the front ends; "" is lvox/__init__.py, the public API
]


def _layer_of(module: str) -> int:
    """The layer of ``lvox.<module>``: its longest listed prefix decides (``io.files`` before ``io``)."""
    best, depth = None, -1
    for i, layer in enumerate(LAYERS):
        for name in layer:
            if (module == name or (name and module.startswith(name + "."))) and len(name) > depth:
                best, depth = i, len(name)
    assert best is not None, f"lvox.{module} is in no layer: add it to LAYERS"
    return best


def _internal_imports(path: Path) -> set[str]:
    """``lvox.*`` modules a file imports, relative to ``lvox`` (``from lvox import _core`` -> ``_core``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and node.module.split(".")[0] == "lvox":
            base = node.module[len("lvox."):] if node.module != "lvox" else ""
            if base:
                found.add(base)
            else:
                found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name[len("lvox."):] for a in node.names if a.name.startswith("lvox."))
    return found


def test_internal_layers_import_only_downward():
    offenders = []
    for path in _python_files():
        rel = path.relative_to(PACKAGE).with_suffix("").as_posix().replace("/", ".")
        module = "" if rel == "__init__" else rel.removesuffix(".__init__")
        mine = _layer_of(module)
        for target in _internal_imports(path):
            if _layer_of(target) > mine:
                offenders.append(f"{module or 'lvox'} (layer {mine}) imports {target} (layer {_layer_of(target)})")
    assert not offenders, "imports against the layers:\n" + "\n".join(sorted(offenders))


def test_the_layer_checker_catches_an_upward_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from lvox.render import render\n    from lvox import _core\n")
    assert _internal_imports(bad) == {"render", "_core"}
    assert _layer_of("io.files") < _layer_of("io.raw") < _layer_of("scene") < _layer_of("render") < _layer_of("gui")
