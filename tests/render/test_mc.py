"""The `mc` reference against closed-form answers, with tolerances from its own variance."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lvox
from lvox import _core

from conftest import homogeneous_medium_scene


# ----------------------------------------------------------------------------- tracking estimators

@pytest.mark.parametrize("method", ["ratio", "delta"])
def test_tracking_transmittance_of_a_homogeneous_box(rng, method):
    sigma_t, tint = 0.04, (1.0, 0.5, 0.1)  # a spectrally varying extinction
    scene, m = homogeneous_medium_scene(sigma_t=sigma_t, size=(16, 16, 16), spacing=(2.0, 2.0, 2.0),
                                        extinction_color=tint)
    scene.build()
    # Chords through the box [-16, 16]^3 along x at random heights, of known length 32 - |x0| ...
    n = 60
    y = rng.uniform(-15, 15, n)
    z = rng.uniform(-15, 15, n)
    x0 = rng.uniform(-40, 10, n)
    p0 = np.stack([x0, y, z], axis=1).astype(np.float32)
    p1 = np.stack([np.full(n, 30.0), y, z], axis=1).astype(np.float32)
    d = 16.0 - np.clip(x0, -16, 16)
    mean, stderr = scene.transmittance_estimate(p0, p1, method=method, samples=4000, seed=3)
    expected = np.exp(-sigma_t * np.outer(d, tint))
    z_scores = (mean - expected) / np.maximum(stderr, 1e-6)
    assert np.abs(z_scores).max() < 5.0, np.abs(z_scores).max()
    # Pooled over all chords the estimate is unbiased to well under a percent.
    assert abs(mean.sum() - expected.sum()) < 4 * math.sqrt((stderr**2).sum())


def test_ratio_tracking_agrees_with_ray_marching_in_a_heterogeneous_volume(rng):
    hu = np.full((24, 24, 24), -1000, np.int16)
    hu[4:20, 6:14, 8:20] = 400
    hu[10:16, 4:22, 2:22] = 1200
    tf = _core.TransferFunction(np.array([[-1000, 0], [0, 0], [1500, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), 0.3)
    scene = _core.Scene()
    scene.add_medium(hu, tf, np.diag([1.5, 1.5, 1.5, 1.0]))
    scene.build()
    p0 = rng.uniform(-5, 40, size=(40, 3)).astype(np.float32)
    p1 = rng.uniform(-5, 40, size=(40, 3)).astype(np.float32)
    marched = scene.transmittance(p0, p1, step=0.05)
    mean, stderr = scene.transmittance_estimate(p0, p1, method="ratio", samples=3000, seed=11)
    assert (marched[:, 0] < 0.8).sum() > 10
    # The marched reference has its own quadrature error of ~1e-3.
    assert (np.abs(mean - marched) < 5 * stderr + 3e-3).all()


# ----------------------------------------------------------------------------- furnace

def _closed_box(scene, half, albedo, emission):
    """An inward-facing closed cube (emission toward the inside)."""
    c = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], np.float32) * half
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    outward = [tri for a, b, cc, d in quads for tri in ((a, b, cc), (a, cc, d))]
    inward = np.array([t[::-1] for t in outward], np.int32)
    mat = scene.add_material(list(albedo), list(emission))
    scene.add_mesh(c, inward, mat, np.eye(4))


@pytest.mark.parametrize("with_medium", [False, True])
def test_furnace_gives_the_analytic_radiance(with_medium):
    # Walls of albedo a emitting Le: everywhere L = Le / (1 - a). An albedo-1 medium inside scatters
    # but neither adds nor removes energy, so the answer is the same with it.
    a, le = 0.5, 1.0
    scene = _core.Scene()
    _closed_box(scene, 100.0, (a, a, a), (le, le, le))
    if with_medium:
        hu = np.zeros((10, 10, 10), np.int16)
        tf = _core.TransferFunction(np.array([[0, 1.0]], np.float32), np.array([[0, 1, 1, 1]], np.float32), 0.02)
        scene.add_medium(hu, tf, np.diag([12.0, 12.0, 12.0, 1.0]) + np.array([[0, 0, 0, -54]] * 3 + [[0, 0, 0, 0]]))
    scene.set_camera([0, 0, 50], [0, 0, -50], [0, 1, 0], 60)
    scene.build()
    out = _core.render(scene, "mc", {"spp": 64, "max_depth": -1}, 16, 12, seed=1, threads=2)
    image, var = out["image"], out["variance"]
    expected = le / (1 - a)
    assert np.isfinite(image).all() and np.isfinite(var).all()
    sigma_mean = math.sqrt(var.sum()) / var.size
    assert abs(image.mean() - expected) < 5 * sigma_mean + 1e-3, (image.mean(), sigma_mean)
    # No pixel brighter than physically possible beyond its own noise.
    assert (image < expected + 6 * np.sqrt(var) + 1e-3).all()


# ----------------------------------------------------------------------------- single scattering

def test_single_scattering_in_a_thin_medium_matches_quadrature():
    sigma_t, albedo, intensity = 0.01, 0.8, 2.0e4
    scene, _ = homogeneous_medium_scene(sigma_t=sigma_t, albedo=(albedo,) * 3, size=(16, 16, 16), spacing=(2, 2, 2))
    scene.add_point_light([0.0, 100.0, 0.0], [intensity] * 3)
    scene.set_camera([-2000, 0, 0], [0, 0, 0], [0, 1, 0], 0.05)
    scene.build()
    out = _core.render(scene, "mc", {"spp": 256, "max_depth": 1}, 6, 6, seed=2, threads=2)
    # Quadrature along the camera ray through the box (x from -16 to 16 at y = z = 0): light path
    # from (x, 0, 0) to (0, 100, 0) stays in the box for 16% of its length (until y = 16).
    x = np.linspace(-16, 16, 20001)
    dist = np.sqrt(x**2 + 100.0**2)
    integrand = (sigma_t * albedo * np.exp(-sigma_t * (x + 16)) / (4 * math.pi)
                 * intensity / dist**2 * np.exp(-sigma_t * 0.16 * dist))
    expected = np.trapezoid(integrand, x)
    sigma_mean = math.sqrt(out["variance"][..., 0].sum()) / out["variance"][..., 0].size
    assert out["image"][..., 0].mean() == pytest.approx(expected, abs=5 * sigma_mean + 1e-4 * expected)


# ----------------------------------------------------------------------------- surfaces

def _cornell(width=40, height=30):
    from lvox.demo import demo_scene

    s = demo_scene()
    s.volumes = []
    s.film.width, s.film.height = width, height
    return s


def test_mc_at_depth_one_equals_direct_on_the_cornell_room():
    scene = _cornell()
    mc = lvox.render(scene, "mc", spp=256, max_depth=1, seed=3)
    direct = lvox.render(scene, "direct", spp=256, seed=4)
    diff = mc.image - direct.image
    var = mc.aovs["variance"] + direct.aovs["variance"]
    lit = var > 0
    z = diff[lit] / np.sqrt(var[lit])
    assert np.abs(z).mean() < 1.0  # |z| of a standard normal averages 0.8
    assert (np.abs(z) > 5).mean() < 0.005
    total_sigma = math.sqrt(var.sum())
    assert abs(diff.sum()) < 5 * total_sigma


def test_more_bounces_bring_more_light_and_converge():
    scene = _cornell(24, 18)
    # Clipped at 1 so that the light's own pixels (whose edge coverage is pure noise) do not dominate.
    means = [float(np.minimum(lvox.render(scene, "mc", spp=128, max_depth=d, seed=5).image, 1).mean())
             for d in (1, 2, 3, -1)]
    assert means[0] < means[1] < means[2] < means[3]
    # The second bounce adds less than the first (walls reflect about half the light).
    assert means[2] - means[1] < means[1] - means[0]


# ----------------------------------------------------------------------------- progressive

def test_variance_falls_as_one_over_samples_and_threads_do_not_matter():
    scene = _cornell(20, 15)
    a = lvox.render(scene, "mc", spp=16, pass_spp=4, max_depth=2, seed=9, threads=1)
    b = lvox.render(scene, "mc", spp=16, pass_spp=4, max_depth=2, seed=9, threads=2)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.aovs["variance"], b.aovs["variance"])
    c = lvox.render(scene, "mc", spp=64, pass_spp=16, max_depth=2, seed=9)
    ratio = c.aovs["variance"].sum() / a.aovs["variance"].sum()
    assert 0.15 < ratio < 0.35  # about 1/4
    assert a.stats["passes"] == 4 and a.stats["spp"] == 16 and c.stats["passes"] == 4


def test_time_budget_stops_after_a_pass():
    from lvox.demo import demo_scene

    r = lvox.render(demo_scene(), "mc", width=64, height=48, spp=100000, pass_spp=1, time_budget=0.3)
    assert 1 <= r.stats["passes"] < 100000
    assert r.stats["spp"] == r.stats["passes"]
    assert np.isfinite(r.image).all()


@pytest.mark.parametrize("case", ["camera-inside-volume", "light-inside-volume", "dense-volume"])
def test_outputs_stay_finite_where_methods_fail(case):
    from lvox.demo import demo_scene

    s = demo_scene()
    s.film.width, s.film.height = 24, 18
    if case == "camera-inside-volume":
        s.camera = lvox.Camera(position=(0.0, 160.0, 0.0), look_at=(0.0, 160.0, -100.0))
    elif case == "light-inside-volume":
        s.lights = [lvox.scene.PointLight(position=(0.0, 160.0, -40.0), intensity=1e5)]
    else:
        tf = lvox.preset("bone").model_copy(update={"density_scale": 50.0})
        s.volumes[0].transfer_function = tf
    r = lvox.render(s, "mc", spp=8, max_depth=-1)
    for name, array in [("image", r.image), *r.aovs.items()]:
        assert np.isfinite(array).all(), name
    assert r.image.min() >= 0


def test_spectral_extinction_mc_at_depth_one_equals_direct():
    # A medium whose extinction differs per channel (extinction_color): the null-collision tracking
    # of `mc` and the per-channel march of `direct` must agree channel by channel.
    data = {
        "lvox_scene": 1, "film": {"width": 6, "height": 6},
        "camera": {"position": [-2000, 0, 0], "look_at": [0, 0, 0], "fov_y": 0.05},
        "lights": [{"type": "directional", "direction": [0, -1, 0], "intensity": 5.0}],
        "volumes": [{
            "source": {"kind": "generator", "name": "homogeneous_box", "params": {"size": [16, 16, 16], "spacing": [2, 2, 2]}},
            "transfer_function": {"opacity": [[-1000, 1], [1000, 1]], "color": [[0, 0.7, 0.7, 0.7]], "density_scale": 0.08,
                                  "extinction_color": [1.0, 0.4, 0.1]}}],
    }
    scene = lvox.Scene.from_dict(data)
    mc = lvox.render(scene, "mc", spp=4096, max_depth=1, seed=1)
    direct = lvox.render(scene, "direct", spp=256, seed=2)
    sigma = np.sqrt(mc.aovs["variance"].sum(axis=(0, 1))) / 36
    diff = mc.image.mean(axis=(0, 1)) - direct.image.mean(axis=(0, 1))
    assert (np.abs(diff) < 5 * sigma + 2e-3 * direct.image.mean(axis=(0, 1))).all(), (diff, sigma)
    # And the channels really differ: blue is attenuated least, so it scatters least but reaches deepest.
    means = direct.image.mean(axis=(0, 1))
    assert len({round(float(m), 4) for m in means}) == 3
