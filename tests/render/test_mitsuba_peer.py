"""`mc` agrees with Mitsuba 3's volpath on a shared scene: a Cornell room with a heterogeneous
CT-phantom medium under a quad light, same camera, same sigma_t/albedo grid, isotropic phase and
the same depth (direct light plus one bounce)."""

from __future__ import annotations

import pytest

import lvox

from conftest import assert_mc_agrees_with_mitsuba

mi = pytest.importorskip("mitsuba", reason="Mitsuba 3 (PyPI 'mitsuba') is the external peer")

from lvox.bench.mitsuba_peer import classification_commutes  # noqa: E402


def shared_scene(width=32, height=24):
    from lvox.bench.scenes import mitsuba_shared

    return mitsuba_shared(width, height)



def test_shared_scene_classification_commutes():
    scene = shared_scene()
    from lvox._assemble import load_volume

    vol = load_volume(scene, scene.volumes[0], 0)
    assert classification_commutes(scene.transfer_function(scene.volumes[0]), vol.hu)
    assert vol.hu.min() < -900 and vol.hu.max() > 1000  # air, tissue and bone are all there


def test_mc_agrees_with_mitsuba_volpath():
    assert_mc_agrees_with_mitsuba(shared_scene())


def sky_scene(width=32, height=24):
    """The shared phantom on a floor under the built-in sky (turned about the vertical), no walls:
    an environment-lit scene both renderers describe the same way."""
    d = shared_scene(width, height).to_dict()
    d["meshes"] = [{"name": "floor", "source": {"kind": "generator", "name": "quad", "params": {"size": [4000, 4000]}},
                    "albedo": [0.6, 0.55, 0.5]}]
    d["lights"] = [{"type": "environment", "map": "builtin:sky", "rotate": [0, 30, 0], "intensity": 0.5}]
    return lvox.Scene.from_dict(d)


def test_mc_agrees_with_mitsuba_under_an_environment_map():
    assert_mc_agrees_with_mitsuba(sky_scene())
