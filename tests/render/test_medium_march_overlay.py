"""The medium gather overlay's march (lvox.viz.overlays, no Qt): it takes the renderer's own steps
(checked against the core's majorant pieces and step rule, against a real render's step count, and
against the shadow-ray transmittance of each step on a heterogeneous head), the renderer's depth
and weight rules, and the gather's cut and cache from the scene's settings."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pyvista")

from lvox._assemble import assemble  # noqa: E402
from lvox.render import render  # noqa: E402
from lvox.scene import Scene  # noqa: E402
from lvox.transfer import preset  # noqa: E402
from lvox.viz import overlays  # noqa: E402

OPTICAL_STEP = 2.0


def _slab(sigma, extinction_color=(1.0, 1.0, 1.0), floor=False):
    """A 16 x 16 x 4 mm homogeneous slab (z in [-2, 2]) of 1 mm voxels with extinction ``sigma`` times
    the colour, seen from z = 20; with ``floor`` a quad at z = -5 behind it."""
    tf = {"opacity": [[-1000, 0], [0, 1]], "color": [[0, 0.9, 0.9, 0.9]], "density_scale": sigma,
          "extinction_color": list(extinction_color)}
    d = {"lvox_scene": 1, "film": {"width": 5, "height": 5}, "camera": {"position": [0, 0, 20], "look_at": [0, 0, 0]},
         "volumes": [{"source": {"kind": "generator", "name": "homogeneous_box",
                                 "params": {"size": [16, 16, 4], "hu": 100}}, "transfer_function": tf}],
         "integrator": {"name": "pcbex"}}
    if floor:
        d["meshes"] = [{"source": {"kind": "generator", "name": "quad", "params": {"size": [40, 40]}},
                        "transform": {"rotate": [90, 0, 0], "translate": [0, 0, -5]}}]
    scene = Scene.from_dict(d)
    return scene, assemble(scene)


@pytest.fixture(scope="module")
def bone_head():
    """The review's case: a 64^3 Shepp-Logan head (2 mm voxels) with the bone preset at density_scale 20,
    seen head-on from -y."""
    tf = preset("bone").model_dump(mode="json")
    tf["density_scale"] = 20.0
    scene = Scene.from_dict({
        "lvox_scene": 1, "film": {"width": 1, "height": 1},
        "camera": {"position": [0.0, -300.0, 4.0], "look_at": [0.0, 0.0, 4.0], "up": [0.0, 0.0, 1.0], "fov_y": 1e-3},
        "volumes": [{"source": {"kind": "generator", "name": "shepp_logan_head", "params": {"size": [64, 64, 64]}},
                     "transfer_function": tf}],
        "integrator": {"name": "pcbex"}})
    return scene, assemble(scene)


def _expected_steps(pieces, step, optical_step):
    """The core's march_steps, in float32 as it computes them, for each (t0, t1, sigma_maj) piece."""
    f = np.float32
    out = []
    for t0, t1, maj in np.asarray(pieces, np.float32):
        length = f(t1 - t0)
        by_length, by_depth = f(length / f(step)), f(maj * length / f(optical_step))
        out.append(int(min(65536.0, math.ceil(max(1.0, by_length, by_depth)))))
    return out


def test_the_head_is_marched_by_the_renderers_pieces_and_steps(bone_head):
    scene, a = bone_head
    m = overlays.camera_medium_march(a, scene, 0, 0)
    assert m["sees_medium"] and not m["truncated"]
    pieces = a.core.majorant_pieces(m["origin"].tolist(), m["direction"].tolist(), m["t_surface"])
    assert np.allclose(m["pieces"], pieces)
    # Heterogeneous: pieces of different majorant (a homogeneous slab could not tell the rules apart).
    assert len(np.unique(pieces[:, 2].round(4))) >= 2
    step = 0.5 * min(float(np.min(v.spacing)) for v in a.volumes)
    counts = _expected_steps(pieces, step, OPTICAL_STEP)
    assert m["steps_taken"] == sum(counts)
    # Each lit step lies on its piece's grid of equal steps, sampled in the middle.
    piece = np.searchsorted(pieces[:, 0], m["t_start"] + 1e-4, side="right") - 1
    length = pieces[piece, 1] - pieces[piece, 0]
    n = np.asarray(counts)[piece]
    assert np.allclose(m["dt"], length / n, rtol=1e-5)
    k = (m["t_start"] - pieces[piece, 0]) / m["dt"]
    assert np.allclose(k, np.round(k), atol=1e-3) and np.all((k > -0.5) & (k < n - 0.5))
    assert np.allclose(m["t"], m["t_start"] + 0.5 * m["dt"], atol=1e-4)
    # No step thicker than optical_step: by the majorant, and by the real optical depth across it
    # (the shadow-ray march of each step, max channel: the densest), which the old rule broke in the skull.
    assert np.all(pieces[piece, 2] * m["dt"] <= OPTICAL_STEP * (1 + 1e-5))
    p0 = m["origin"] + m["direction"] * m["t_start"][:, None]
    p1 = m["origin"] + m["direction"] * (m["t_start"] + m["dt"])[:, None]
    f = a.core.transmittance(p0.astype(np.float32), p1.astype(np.float32), 0.05)
    tau = -np.log(np.clip(f.min(axis=1), 1e-30, 1.0))
    assert tau.max() <= OPTICAL_STEP * 1.01, f"a step of optical depth {tau.max():.2f}"
    # ... and the ray is optically thick: the step rule matters here.
    whole = a.core.transmittance(p0[:1].astype(np.float32), p1[-1:].astype(np.float32), 0.05)
    assert -np.log(max(float(whole.min()), 1e-30)) > 10 * OPTICAL_STEP


def test_the_head_takes_as_many_steps_as_the_render(bone_head):
    # All of a 1-pixel film's rays are the overlay's ray (fov 1e-3 degrees): with roulette off the
    # renderer's camera march takes exactly the overlay's steps per ray (`direct` marches as pcbex).
    scene, a = bone_head
    m = overlays.camera_medium_march(a, scene, 0, 0)
    r = render(scene, "direct", spp=4, min_transmittance=0.0, light_samples=1, threads=1)
    assert r.stats["camera_rays"] == 4
    assert r.stats["medium_steps"] == 4 * m["steps_taken"]


def test_the_march_of_a_homogeneous_slab_is_analytic():
    colour = np.array([1.0, 0.5, 0.25])
    sigma = 0.4 * colour
    _, a = _slab(0.4, colour)
    origin = np.array([0.0, 0.0, 20.0])
    d = np.array([0.2, 0.1, -1.0])
    d /= np.linalg.norm(d)
    m = overlays.medium_march(a.core, origin, d, step_size=0.5, optical_step=2.0)
    t_in, t_out = (20.0 - 2.0) / -d[2], (20.0 + 2.0) / -d[2]
    assert np.isclose(m["segments"][0][0], t_in, atol=1e-3) and np.isclose(m["segments"][-1][1], t_out, atol=1e-3)
    assert np.all(m["dt"] <= 0.5 + 1e-6)
    assert np.isclose(m["dt"].sum(), t_out - t_in, atol=1e-3)
    assert np.all((m["t"] > t_in) & (m["t"] < t_out))
    assert np.allclose(m["transmittance"], np.exp(-sigma[None] * (m["t"] - t_in)[:, None]), rtol=1e-4, atol=1e-6)
    assert np.allclose(m["sigma_t"], sigma[None], rtol=1e-3)
    weight = np.exp(-sigma[None] * (m["t_start"] - t_in)[:, None]) * (1 - np.exp(-sigma[None] * m["dt"][:, None]))
    assert np.allclose(m["weight"], weight, rtol=1e-4, atol=1e-7)
    assert np.allclose(m["wmax"], (weight * 0.9).max(axis=1), rtol=1e-4)
    assert overlays.brightest_step(m) == 0  # in a homogeneous slab the first step weighs most


def test_a_dense_slab_is_marched_by_optical_depth():
    _, a = _slab(10.0)
    m = overlays.medium_march(a.core, [0, 0, 20], [0, 0, -1], step_size=0.5, optical_step=2.0)
    assert len(m["t"]) == 20  # 4 mm of optical depth 40, at most 2 per step
    assert np.all(m["dt"] * m["sigma_t"][:, 0] <= 2.0 + 1e-3)
    assert np.allclose(m["transmittance"][:, 0], np.exp(-10.0 * (m["t"] - 18.0)), rtol=1e-3)


def test_steps_past_max_steps_are_flagged():
    _, a = _slab(10.0)
    m = overlays.medium_march(a.core, [0, 0, 20], [0, 0, -1], max_steps=3)
    assert m["truncated"] and len(m["t"]) == 3 and m["steps_taken"] == 20
    assert not overlays.medium_march(a.core, [0, 0, 20], [0, 0, -1], max_steps=20)["truncated"]


def test_a_slab_sees_the_medium_by_its_clearest_channel():
    # Red all but stopped, green and blue at 0.55: the mean falls under 1/2, the largest channel does
    # not, and the renderer's depth stays on the floor behind.
    scene, a = _slab(3.0, (1.0, 0.05, 0.05), floor=True)
    m = overlays.camera_medium_march(a, scene, 2, 2)
    assert np.isfinite(m["t_surface"])
    T_end = m["transmittance"][-1] * np.exp(-m["sigma_t"][-1] * (m["t_start"][-1] + m["dt"][-1] - m["t"][-1]))
    assert T_end.mean() < 0.5 < T_end.max()
    assert m["depth"] is None and not m["sees_medium"]
    r = render(scene, "pcbex", spp=1, threads=1, width=5, height=5)
    assert np.isclose(r.aovs["depth"][2, 2], m["t_surface"], rtol=1e-3)
    # Denser, every channel goes under 1/2 in front of the floor: the pixel shows the medium.
    scene, a = _slab(20.0, (1.0, 0.5, 0.5), floor=True)
    m = overlays.camera_medium_march(a, scene, 2, 2)
    assert m["depth"] is not None and m["sees_medium"]


def test_the_brightest_step_is_weighted_by_albedo():
    # A dense black (albedo 0) box in front of a thin white one: the front steps stop the most light
    # but scatter none; the step the pixel's light comes from is in the white box.
    def box(z, sigma, albedo):
        return {"source": {"kind": "generator", "name": "homogeneous_box", "params": {"size": [8, 8, 4], "hu": 100}},
                "transform": {"translate": [0, 0, z]},
                "transfer_function": {"opacity": [[-1000, 0], [0, 1]], "color": [[0, albedo, albedo, albedo]],
                                      "density_scale": sigma}}
    scene = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 20], "look_at": [0, 0, 0]},
                             "volumes": [box(4.0, 0.5, 0.0), box(0.0, 0.2, 0.9)]})
    a = assemble(scene)
    m = overlays.medium_march(a.core, [0, 0, 20], [0, 0, -1])
    front = m["positions"][:, 2] > 2.0
    assert front.any() and (~front).any()
    assert int(np.argmax(m["weight"].mean(axis=1))) == 0  # the mean weight would pick the black box
    assert m["positions"][overlays.brightest_step(m), 2] < 2.0
    assert np.all(m["wmax"][front] == 0.0)


@pytest.fixture(scope="module")
def cloud_box():
    """A homogeneous box with a cloud, gathered with cluster_cut 0.25 and 4 volume gather samples."""
    box = {"kind": "generator", "name": "homogeneous_box", "params": {"size": [8, 8, 8], "hu": 100}}
    tf = {"opacity": [[-1000, 0], [0, 1]], "color": [[0, 0.8, 0.8, 0.8]], "density_scale": 0.2}
    scene = Scene.from_dict({"lvox_scene": 1, "film": {"width": 8, "height": 6},
                             "camera": {"position": [0, 0, 20], "look_at": [0, 0, 0], "fov_y": 20},
                             "volumes": [{"source": box, "transfer_function": tf}],
                             "lights": [{"type": "point", "position": [0, 0, 15], "intensity": 50}],
                             "integrator": {"name": "pcbex", "settings": {"cluster_cut": 0.25,
                                                                          "volume_gather_samples": 4}}})
    cloud, a = overlays.build_cloud(scene, settings=dict(scene.integrator.settings))
    return scene, a, cloud


def test_the_gather_of_a_step_takes_its_cut_from_the_settings(cloud_box):
    scene, a, cloud = cloud_box
    m = overlays.camera_medium_march(a, scene, 4, 3)
    assert m["settings"]["cluster_cut"] == 0.25 and m["settings"]["volume_gather_samples"] == 4
    g = overlays.medium_gather_rays(cloud, m, count=16, phase_g=0.4)  # anisotropic: gathered per step
    assert g["mode"] == "gather" and g["lvoxel"] is None
    assert math.isclose(g["cut"], 0.25 * 4 * math.pi / 32, rel_tol=1e-9)  # pcb.cpp gather_volume
    assert np.allclose(g["hit"], m["positions"][g["step"]])
    assert "gathers 4 ray(s)" in g["note"]
    # The directions lean forward along the camera ray (HG, g = 0.4: mean cosine 0.4).
    assert abs(float((g["directions"] @ m["direction"]).mean()) - 0.4) < 0.25


def test_an_isotropic_step_reads_the_lvoxel_cache(cloud_box):
    scene, a, cloud = cloud_box
    m = overlays.camera_medium_march(a, scene, 4, 3)
    step = overlays.brightest_step(m)
    g = overlays.medium_gather_rays(cloud, m, step, count=16)
    lv = cloud.lvoxels()
    i = g["lvoxel"]
    assert g["mode"] == "cache" and i is not None
    # The lvoxel is the one whose box holds the step; the rays start at its centre.
    half = float(lv["half_size"][i])
    assert np.all(np.abs(m["positions"][step] - lv["center"][i]) <= half + 1e-5)
    assert np.allclose(g["hit"], lv["center"][i])
    assert math.isclose(g["cut"], 0.25 * 4 * math.pi / 32, rel_tol=1e-9)  # 8 x 4 rays: 4 x 8 strata
    assert g["note"].startswith(f"the renderer reads lvoxel {i}'s cached light here")
    assert len(g["kinds"]) == 16 and set(g["kinds"]) <= set(overlays.RAY_COLORS)
