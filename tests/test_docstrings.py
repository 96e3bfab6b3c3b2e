"""Every public function and class of lvox has a docstring with a runnable example, and every
example runs (doctest)."""

from __future__ import annotations

import doctest
import gc
import importlib
import inspect
import pkgutil
import sys

import pytest

import lvox

# Modules that need optional GUI/VTK packages are checked where those are installed.
OPTIONAL_PREFIXES = ("lvox.gui", "lvox.viz")


def _modules():
    names = ["lvox", "lvox_cli"]  # the package and the command's entry point beside it
    names += [m.name for m in pkgutil.walk_packages(lvox.__path__, "lvox.") if m.name != "lvox._core"]
    return sorted(names)


def _import(name):
    try:
        return importlib.import_module(name)
    except ImportError as e:
        if name.startswith(OPTIONAL_PREFIXES):
            pytest.skip(f"{name} needs an optional package: {e}")
        raise


def _public_objects(module):
    if module.__name__.split(".")[-1].startswith("_"):
        return  # private modules: their doctests still run below
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield name, obj
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if attr.startswith("_") or attr.startswith("model_"):  # pydantic's own hooks
                        continue
                    if attr.endswith("Event") and module.__name__.startswith("lvox.gui."):  # Qt's event handlers
                        continue
                    fn = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
                    fn = fn.fget if isinstance(fn, property) else fn
                    if inspect.isfunction(fn):
                        yield f"{name}.{attr}", fn


@pytest.mark.parametrize("name", _modules())
def test_public_api_has_examples(name):
    module = _import(name)
    missing = [qual for qual, obj in _public_objects(module) if ">>>" not in (inspect.getdoc(obj) or "")]
    assert not missing, f"{name}: public objects without a docstring example: {missing}"


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples_run(name):
    module = _import(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = finder.find(module, name)
    try:
        for test in tests:
            runner.run(test)
    finally:
        # Examples' off-screen plotters hold X connections of VTK's own: closed now, while the test
        # run's X server is still there (it stops before the interpreter exits).
        if "pyvista" in sys.modules:
            sys.modules["pyvista"].close_all()
        gc.collect()
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest examples failed in {name}"
