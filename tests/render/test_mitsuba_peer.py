"""`mc` agrees with Mitsuba 3's volpath on a shared scene: a Cornell room with a heterogeneous
CT-phantom medium under a quad light, same camera, same sigma_t/albedo grid, isotropic phase and
the same depth (direct light plus one bounce)."""

from __future__ import annotations

import numpy as np
import pytest

import lvox

mi = pytest.importorskip("mitsuba", reason="Mitsuba 3 (PyPI 'mitsuba') is the external peer")

from lvox.bench.mitsuba_peer import classification_commutes, render_mitsuba  # noqa: E402


def shared_scene(width=32, height=24):
    from lvox.bench.scenes import mitsuba_shared

    return mitsuba_shared(width, height)


def _mean_and_variance(images):
    x = np.stack(images)
    return x.mean(axis=0), x.var(axis=0, ddof=1) / len(images)


def test_shared_scene_classification_commutes():
    scene = shared_scene()
    from lvox._assemble import load_volume

    vol = load_volume(scene, scene.volumes[0], 0)
    assert classification_commutes(scene.transfer_function(scene.volumes[0]), vol.hu)
    assert vol.hu.min() < -900 and vol.hu.max() > 1000  # air, tissue and bone are all there


def test_mc_agrees_with_mitsuba_volpath():
    scene = shared_scene()
    seeds = range(4)
    ours = [lvox.render(scene, "mc", spp=256, max_depth=2, seed=k).image for k in seeds]
    theirs = [render_mitsuba(scene, spp=256, max_depth=2, seed=k, variant="scalar_rgb") for k in seeds]
    ma, va = _mean_and_variance(ours)
    mb, vb = _mean_and_variance(theirs)
    assert ma.shape == mb.shape
    # The light's own pixels are excluded: their edge coverage is noise of a different kind.
    mask = (ma < 2) & (mb < 2)
    rel = ma[mask].mean() / mb[mask].mean() - 1
    sigma_rel = np.sqrt(va[mask].sum() + vb[mask].sum()) / mask.sum() / mb[mask].mean()
    assert abs(rel) < 0.01, (rel, sigma_rel)
    assert abs(rel) < 5 * sigma_rel + 1e-3
    # Per pixel: differences consistent with both estimators' noise.
    z = (ma - mb)[mask] / np.sqrt(va[mask] + vb[mask] + 1e-12)
    assert np.abs(z).mean() < 1.0
    assert (np.abs(z) > 5).mean() < 0.01
    # Same picture, not just the same mean: the colour channels agree too.
    for c in range(3):
        assert ma[..., c][mask[..., c]].mean() == pytest.approx(mb[..., c][mask[..., c]].mean(), rel=0.02)


def sky_scene(width=32, height=24):
    """The shared phantom on a floor under the built-in sky (turned about the vertical), no walls:
    an environment-lit scene both renderers describe the same way."""
    d = shared_scene(width, height).to_dict()
    d["meshes"] = [{"name": "floor", "source": {"kind": "generator", "name": "quad", "params": {"size": [4000, 4000]}},
                    "albedo": [0.6, 0.55, 0.5]}]
    d["lights"] = [{"type": "environment", "map": "builtin:sky", "rotate": [0, 30, 0], "intensity": 0.5}]
    return lvox.Scene.from_dict(d)


def test_mc_agrees_with_mitsuba_under_an_environment_map():
    scene = sky_scene()
    seeds = range(4)
    ours = [lvox.render(scene, "mc", spp=256, max_depth=2, seed=k).image for k in seeds]
    theirs = [render_mitsuba(scene, spp=256, max_depth=2, seed=k, variant="scalar_rgb") for k in seeds]
    ma, va = _mean_and_variance(ours)
    mb, vb = _mean_and_variance(theirs)
    assert ma.shape == mb.shape
    rel = ma.mean() / mb.mean() - 1
    sigma_rel = np.sqrt(va.sum() + vb.sum()) / ma.size / mb.mean()
    assert abs(rel) < 0.01, (rel, sigma_rel)
    assert abs(rel) < 5 * sigma_rel + 1e-3, (rel, sigma_rel)
    z = (ma - mb) / np.sqrt(va + vb + 1e-12)
    assert np.abs(z).mean() < 1.0
    assert (np.abs(z) > 5).mean() < 0.01
    for c in range(3):
        assert ma[..., c].mean() == pytest.approx(mb[..., c].mean(), rel=0.02)
