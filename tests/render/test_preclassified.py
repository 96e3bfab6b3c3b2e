"""Pre-classified volumes (issue 17 item 3): a grid of sigma_t and RGB albedo renders as the HU volume
it was classified from; a colour volume renders its colour; the albedo grid is part of the scene's
hash in its albedo part only; Mitsuba 3 agrees on a grid whose albedo no HU transfer function can
express."""

from __future__ import annotations

import numpy as np
import pytest

import lvox

from conftest import assert_mc_agrees_with_mitsuba
from lvox.errors import SceneError


def _hu_scene_dict(width=32, height=24):
    from lvox.bench.scenes import mitsuba_shared

    return mitsuba_shared(width, height).to_dict()


def _classified_twin(tmp_path, width=32, height=24):
    """(the shared HU scene, the same scene with its volume replaced by the classified grids)."""
    from lvox._assemble import load_volume

    hu_scene = lvox.Scene.from_dict(_hu_scene_dict(width, height))
    entry = hu_scene.volumes[0]
    vol = load_volume(hu_scene, entry, 0)
    tf = hu_scene.transfer_function(entry)
    sigma, albedo = tf.evaluate(vol.hu.astype(np.float64))
    path = tmp_path / "classified.npz"
    np.savez(path, sigma_t=sigma.astype(np.float32), albedo=albedo.astype(np.float32),
             world_from_voxel=vol.world_from_voxel)  # placed already: the twin has no transform
    d = _hu_scene_dict(width, height)
    v = d["volumes"][0]
    v["source"] = {"kind": "file", "path": str(path)}
    v.pop("transform", None)
    v.pop("transfer_function", None)  # a classified volume takes the identity ramp
    return hu_scene, lvox.Scene.from_dict(d)


def test_the_identity_ramp_is_exact_in_the_core():
    from lvox.transfer import TransferFunction

    tf = TransferFunction.identity(0.37).to_core()
    # The core's table is linear between entries: an identity in, an identity out.
    assert float(tf.max_sigma_t(0.0, 0.37)) == pytest.approx(0.37, rel=1e-6)
    assert float(tf.max_sigma_t(0.0, 0.1)) == pytest.approx(0.1, rel=1e-3)  # one table step of slack
    s, a = TransferFunction.identity(0.37).evaluate([0.0, 0.1, 0.37])
    assert s.tolist() == pytest.approx([0.0, 0.1, 0.37])
    assert TransferFunction.identity(0.0).density_scale == 1.0  # an empty grid still makes a valid ramp


@pytest.mark.parametrize("integrator, settings", [("direct", {"spp": 16}), ("mc", {"spp": 16, "max_depth": 2})])
def test_a_classified_grid_renders_as_its_hu_volume(tmp_path, integrator, settings):
    hu_scene, classified = _classified_twin(tmp_path)
    a = lvox.render(hu_scene, integrator, seed=3, **settings).image
    b = lvox.render(classified, integrator, seed=3, **settings).image
    assert np.isfinite(b).all() and b.mean() > 0
    # The same optical field up to float rounding: the same random numbers make the same paths, so the
    # images are equal but for the rare path whose decision a rounding difference flips.
    same = np.isclose(a, b, rtol=1e-3, atol=1e-5)
    assert same.mean() > 0.97, same.mean()
    assert b.mean() == pytest.approx(a.mean(), rel=0.01)


def test_a_classified_volume_refuses_a_hu_preset(tmp_path):
    _hu, classified = _classified_twin(tmp_path)
    d = classified.to_dict()
    d["volumes"][0]["transfer_function"] = "bone"
    with pytest.raises(SceneError, match=r"volumes\[0\].*pre-classified.*'bone'"):
        lvox.render(lvox.Scene.from_dict(d), "direct", spp=1)


def _colour_box_scene(tmp_path, rgb, name):
    """A 12^3 colour volume (a box of colour ``rgb`` in air) lit by a white point light from the camera's side."""
    grid = np.zeros((12, 12, 12, 3), np.uint8)
    grid[2:10, 2:10, 2:10] = rgb
    path = tmp_path / f"{name}.npz"
    np.savez(path, rgb=grid, spacing=[5.0, 5.0, 5.0], origin=[-27.5, -27.5, -27.5])
    return lvox.Scene.from_dict({
        "lvox_scene": 1,
        "film": {"width": 16, "height": 16},
        "camera": {"position": [0, 0, 200], "look_at": [0, 0, 0], "fov_y": 30},
        "background": [0, 0, 0],
        "lights": [{"type": "point", "position": [60, 60, 150], "color": [1, 1, 1], "intensity": 2e4}],
        "volumes": [{"name": name, "source": {"kind": "file", "path": str(path)},
                     # Luminance in [0, 1]: anything above 0.05 is dense.
                     "transfer_function": {"opacity": [[0.0, 0.0], [0.05, 1.0]], "color": [[0.0, 1, 1, 1]],
                                           "density_scale": 0.2}}],
    })


def test_a_colour_volume_renders_its_colour(tmp_path):
    red = lvox.render(_colour_box_scene(tmp_path, (255, 0, 0), "red"), "direct", spp=8, seed=1).image
    green = lvox.render(_colour_box_scene(tmp_path, (0, 255, 0), "green"), "direct", spp=8, seed=1).image
    centre = (slice(5, 11), slice(5, 11))
    r, g = red[centre].mean(axis=(0, 1)), green[centre].mean(axis=(0, 1))
    assert r[0] > 0.01 and r[0] > 50 * max(r[1], r[2], 1e-9), r
    assert g[1] > 0.01 and g[1] > 50 * max(g[0], g[2], 1e-9), g


def test_a_colour_volume_needs_curves_over_luminance(tmp_path):
    d = _colour_box_scene(tmp_path, (255, 0, 0), "red").to_dict()
    del d["volumes"][0]["transfer_function"]
    with pytest.raises(SceneError, match=r"colour volume.*skin_and_bone"):
        lvox.render(lvox.Scene.from_dict(d), "direct", spp=1)


def test_the_albedo_grid_is_in_the_content_hash_but_not_the_extinction_hash(tmp_path):
    from lvox._assemble import assemble

    _hu, classified = _classified_twin(tmp_path, 8, 6)
    base = assemble(classified).core
    d = classified.to_dict()
    with np.load(d["volumes"][0]["source"]["path"]) as z:
        arrays = dict(z)
    arrays["albedo"] = arrays["albedo"][..., ::-1].copy()  # a colour-only change
    path = tmp_path / "recoloured.npz"
    np.savez(path, **arrays)
    d["volumes"][0]["source"]["path"] = str(path)
    other = assemble(lvox.Scene.from_dict(d)).core
    assert base.extinction_hash() == other.extinction_hash()
    assert base.content_hash() != other.content_hash()


def test_add_medium_validates_the_albedo_grid():
    tf = lvox.TransferFunction.identity(1.0).to_core() if hasattr(lvox, "TransferFunction") else None
    if tf is None:
        from lvox.transfer import TransferFunction

        tf = TransferFunction.identity(1.0).to_core()
    from lvox import _core

    hu = np.zeros((2, 3, 4), np.float32)
    scene = _core.Scene()
    with pytest.raises(ValueError, match=r"albedo must have shape \(nz, ny, nx, 3\) = \(2, 3, 4, 3\)"):
        scene.add_medium(hu, tf, np.eye(4), albedo=np.zeros((2, 3, 4)))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        scene.add_medium(hu, tf, np.eye(4), albedo=np.full((2, 3, 4, 3), 1.5))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        scene.add_medium(hu, tf, np.eye(4), albedo=np.full((2, 3, 4, 3), np.nan))
    assert scene.add_medium(hu, tf, np.eye(4), albedo=np.full((2, 3, 4, 3), 0.5)) == 0


# ---------------------------------------------------------------------------- Mitsuba 3 agreement

def _gradient_scene(tmp_path, width=32, height=24):
    """The shared room with a pre-classified grid: sigma_t rises along y while the albedo's colour
    runs from red to blue along x, which no HU transfer function (one scalar for both) can express."""
    n = 24
    k, j, i = np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij")
    r = np.sqrt((i - 11.5) ** 2 + (j - 11.5) ** 2 + (k - 11.5) ** 2)
    sigma = np.where(r < 10.5, 0.004 + 0.04 * j / (n - 1), 0.0).astype(np.float32)
    t = i / (n - 1)
    albedo = np.stack([0.95 - 0.7 * t, 0.5 + 0.0 * t, 0.25 + 0.7 * t], axis=-1).astype(np.float32)
    path = tmp_path / "gradient.npz"
    spacing = 8.0
    np.savez(path, sigma_t=sigma, albedo=albedo, spacing=[spacing] * 3,
             origin=[-11.5 * spacing, 120.0 - 11.5 * spacing, -40.0 - 11.5 * spacing])
    d = _hu_scene_dict(width, height)
    v = d["volumes"][0]
    v["source"] = {"kind": "file", "path": str(path)}
    v.pop("transform", None)
    v.pop("transfer_function", None)
    return lvox.Scene.from_dict(d)



def test_mc_agrees_with_mitsuba_on_a_classified_grid(tmp_path):
    pytest.importorskip("mitsuba", reason="Mitsuba 3 (PyPI 'mitsuba') is the external peer")
    assert_mc_agrees_with_mitsuba(_gradient_scene(tmp_path))


@pytest.mark.parametrize("tf, g, expected", [("identity", None, 0.0), (None, None, 0.0), ("identity", 0.4, 0.4)])
def test_the_gather_overlay_takes_the_renderers_phase_g(tmp_path, tf, g, expected):
    pytest.importorskip("pyvista", reason="the overlays need pyvista")
    from lvox._assemble import assemble
    from lvox.viz.overlays import phase_g_at

    path = tmp_path / "c.npz"
    np.savez(path, sigma_t=np.full((4, 4, 4), 0.1, np.float32), albedo=np.full((4, 4, 4, 3), 0.5, np.float32))
    entry = {"source": {"kind": "file", "path": str(path)}}
    if tf:
        entry["transfer_function"] = tf
    if g is not None:
        entry["phase_g"] = g
    scene = lvox.Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 50], "look_at": [0, 0, 0]},
                                  "volumes": [entry]})
    assert phase_g_at(scene, assemble(scene), [1.5, 1.5, 1.5]) == expected
