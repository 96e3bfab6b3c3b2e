"""The integrator registry: one declaration per setting in the core, read by Python, the CLI and the docs."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

import lvox
from lvox.errors import SettingsError
from lvox.integrators import available_integrators, integrator_settings, parse_setting, validate_settings
from lvox.settings_docs import readme_block

ROOT = Path(__file__).resolve().parents[1]
NAMES = set(available_integrators())


def test_every_integrator_declares_every_setting_with_a_full_spec():
    assert NAMES == {"direct", "mc", "pcb", "pcbex"}
    for name in NAMES:
        specs = integrator_settings(name)
        for key, spec in specs.items():
            assert set(spec) >= {"default", "doc", "type", "choices", "range"}, (name, key)
            assert spec["doc"], (name, key)
            assert spec["type"] in ("int", "float", "bool", "str"), (name, key)
            if spec["type"] in ("int", "float"):
                lo, hi = spec["range"]
                assert lo <= spec["default"] <= hi, (name, key, spec)
            if spec["type"] == "str":
                assert spec["default"] in spec["choices"], (name, key)
            # The default is accepted as it is, and the spec's type is the value's.
            assert validate_settings(name, {key: spec["default"]}) == {key: spec["default"]}
            assert type(spec["default"]).__name__ == spec["type"], (name, key)


def test_a_setting_of_another_integrator_is_refused_naming_the_integrator_and_its_settings():
    with pytest.raises(SettingsError, match=r"integrator 'pcb' has no setting 'lvoxel_size'; its settings are: spp, ") as e:
        lvox.render(_tiny(), "pcb", lvoxel_size=2.0)
    assert "gather_samples" in str(e.value) and "lvoxel" not in str(e.value).split("are:")[1]
    assert "lvoxel_size" in integrator_settings("pcbex") and "lvoxel_size" not in integrator_settings("pcb")


@pytest.mark.parametrize("key, text, value", [("gather_spacing", "2", 2), ("cluster_cut", "1", 1.0),
                                               ("lvoxel_adaptive", "false", False), ("volume_indirect", "gather", "gather"),
                                               ("denoise", "oidn", "oidn")])
def test_set_values_are_typed_by_their_spec(key, text, value):
    got = parse_setting("pcbex", key, text)
    assert got == value and type(got) is type(value)


@pytest.mark.parametrize("key, text, needle", [("gather_spacing", "2.5", "is an int"), ("gather_spacing", "65", "[0, 64]"),
                                               ("volume_indirect", "both", "one of: gather, cache"),
                                               ("volume_light_threshold", "0", "(0, 1]"),
                                               ("lvoxel_adaptive", "maybe", "is a bool")])
def test_bad_set_values_name_the_setting_and_what_is_allowed(key, text, needle):
    with pytest.raises(SettingsError, match=re.escape(needle)):
        parse_setting("pcbex", key, text)


def test_validation_does_not_change_a_render():
    """Settings coerced by the registry (4.0 -> 4) render the very image the plain values do."""
    a = lvox.render(_tiny(), "pcbex", spp=1, gather_samples=8.0, seed=3)
    b = lvox.render(_tiny(), "pcbex", spp=1, gather_samples=8, seed=3)
    assert a.settings["gather_samples"] == 8 and type(a.settings["gather_samples"]) is int
    assert np.array_equal(a.image, b.image)


def test_the_readme_settings_tables_are_the_registrys():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert readme_block() in text, "README's settings tables are stale: run `python -m lvox.settings_docs README.md`"


def test_the_cli_lists_an_integrators_settings():
    from lvox.cli import main

    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["render", "--list-settings", "pcb"]) == 0
    text = out.getvalue()
    for key, spec in integrator_settings("pcb").items():
        assert re.search(rf"^  {key} ", text, flags=re.M), key
        assert spec["doc"] in text
    assert main(["render", "--list-settings", "nope"]) == 1


def test_integrator_names_are_written_out_in_one_place_only():
    """No Python module lists the integrators itself: they come from the registry."""
    offenders = []
    for path in (ROOT / "app" / "lvox").rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
                words = {e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)}
                if len(words) >= 2 and words <= NAMES:
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not offenders, f"integrator names listed outside the registry: {offenders}"


def _tiny():
    return lvox.Scene.from_dict({
        "lvox_scene": 1, "film": {"width": 8, "height": 6},
        "camera": {"position": [0, 300, 400], "look_at": [0, 0, 0]},
        "lights": [{"type": "point", "position": [0, 500, 0], "intensity": 250000}],
        "meshes": [{"source": {"kind": "generator", "name": "quad"}}]})
