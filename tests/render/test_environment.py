"""The environment light: its map layout (Mitsuba 3's ``envmap``), importance sampling against
uniform sampling, analytic renders under a constant sky and the built-in one, the furnace, and
the scene file's checks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import lvox
from lvox import _core
from lvox.errors import LoadError, SceneError
from lvox.io.image import write_image
from lvox.sky import HORIZONTAL_IRRADIANCE, horizontal_irradiance, map_directions, sky_texels

from conftest import homogeneous_medium_scene


def _rotation(axis, degrees):
    a = math.radians(degrees)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * k @ k


def _uniform_sphere(n, rng):
    z = rng.uniform(-1, 1, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _random_map(rng, h=8, w=16):
    texels = rng.uniform(0.0, 1.0, (h, w, 3)).astype(np.float32) ** 4  # uneven, as real maps are
    texels[2, 5] = (40.0, 30.0, 20.0)  # a bright spot for the sampler to find
    texels[h - 1, :] = 0.0  # and a black pole it must never sample
    return texels


# ----------------------------------------------------------------------------- the light itself

def test_texel_centres_read_back_their_texels_in_mitsubas_layout():
    rng = np.random.default_rng(3)
    texels = _random_map(rng)
    h, w = texels.shape[:2]
    rot = _rotation((0.3, 1.0, -0.2), 70)
    env = _core.EnvironmentLight(texels, rot, [2.0, 1.0, 0.5])
    local = map_directions(w, h)[1:-1].reshape(-1, 3)  # the poles are one point: leave them out
    got = env.eval(local @ rot.T)
    np.testing.assert_allclose(got, texels[1:-1].reshape(-1, 3) * [2.0, 1.0, 0.5], rtol=2e-4, atol=1e-6)
    # Between the last and the first column, phi wraps: u = 0 is their mean (row 1, whose theta is exact).
    theta = math.pi / (h - 1)
    between = np.array([[0.0, math.cos(theta), -math.sin(theta)]])  # u = 0 looks along -Z
    np.testing.assert_allclose(env.eval(between @ rot.T)[0], 0.5 * (texels[1, 0] + texels[1, -1]) * [2, 1, 0.5],
                               rtol=2e-4, atol=1e-6)


@pytest.mark.parametrize("which", ["random", "sky", "constant"])
def test_pdf_is_that_of_the_samples_and_integrates_to_one(which):
    rng = np.random.default_rng(5)
    texels = {"random": _random_map(rng), "sky": np.array(sky_texels()), "constant": np.full((1, 1, 3), 0.7, np.float32)}[which]
    env = _core.EnvironmentLight(texels, _rotation((1, 0, 0), 30), [1.0, 1.0, 1.0])
    dirs, L, pdf = env.sample(rng.uniform(0, 1, (20000, 2)))
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-5)
    assert (pdf > 0).all()
    np.testing.assert_allclose(env.pdf(dirs), pdf, rtol=1e-3)
    np.testing.assert_allclose(env.eval(dirs), L, rtol=1e-4, atol=1e-7)
    # Integral of the pdf over the sphere by uniform sampling: 1.
    u = _uniform_sphere(400000, rng)
    assert (4 * math.pi * env.pdf(u)).mean() == pytest.approx(1.0, abs=0.02)
    if which == "constant":
        np.testing.assert_allclose(pdf, 1 / (4 * math.pi), rtol=1e-5)
    if which == "random":  # the black pole row is never sampled
        assert np.arccos(np.clip((dirs @ _rotation((1, 0, 0), 30))[:, 1], -1, 1)).max() < math.pi


@pytest.mark.parametrize("which", ["random", "sky"])
def test_importance_sampling_is_unbiased_against_uniform_sampling(which):
    # Radiance over the sphere and the irradiance of a tilted surface, estimated with the light's own
    # samples (L / pdf) and with uniform directions (4 pi L): the two agree within their noise.
    rng = np.random.default_rng(11)
    texels = _random_map(rng) if which == "random" else np.array(sky_texels())
    env = _core.EnvironmentLight(texels, _rotation((0.2, 0.5, 1.0), 40), [1.0, 0.8, 0.6])
    n = np.array([0.3, 0.9, 0.2]) / np.linalg.norm([0.3, 0.9, 0.2])
    count = 1 << 17
    dirs, L, pdf = env.sample(rng.uniform(0, 1, (count, 2)))
    u = _uniform_sphere(count, rng)
    Lu = env.eval(u)
    for weight_is, weight_u in ((np.ones(count), np.ones(count)), (np.maximum(dirs @ n, 0), np.maximum(u @ n, 0))):
        a = L * (weight_is / pdf)[:, None]
        b = Lu * (4 * math.pi * weight_u)[:, None]
        z = (a.mean(0) - b.mean(0)) / np.sqrt(a.var(0) / count + b.var(0) / count)
        assert (np.abs(z) < 4).all(), z
    # And importance sampling is what it is for: far less noise on a peaked map.
    assert (L / pdf[:, None]).var(0).sum() < (Lu * 4 * math.pi).var(0).sum()


@pytest.mark.parametrize("bad, message", [
    (np.zeros((0, 4, 3), np.float32), "width"),
    (np.zeros((4, 8, 2), np.float32), "3"),
    (np.full((4, 8, 3), -1.0, np.float32), "negative"),
    (np.full((4, 8, 3), np.nan, np.float32), "finite"),
])
def test_bad_maps_are_refused(bad, message):
    with pytest.raises(ValueError, match=message):
        _core.EnvironmentLight(bad, np.eye(3), [1.0, 1.0, 1.0])


def test_a_non_rotation_is_refused():
    with pytest.raises(ValueError, match="rotation"):
        _core.EnvironmentLight(np.ones((2, 4, 3), np.float32), np.diag([1.0, 1.0, -1.0]), [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="rotation"):
        _core.EnvironmentLight(np.ones((2, 4, 3), np.float32), np.eye(3) * 2, [1.0, 1.0, 1.0])


def test_the_builtin_sky_is_a_clear_day():
    t = sky_texels()
    assert horizontal_irradiance(t) == pytest.approx(HORIZONTAL_IRRADIANCE, rel=1e-6)
    lum = t @ [0.2126, 0.7152, 0.0722]
    h = t.shape[0]
    assert lum[: h // 2 - 2].min() > lum[h // 2 + 2:].max()  # the open sky is brighter than the ground
    assert t[1, :, 2].mean() > t[1, :, 0].mean()  # blue at the zenith
    assert lum.max() > 100 * np.median(lum)  # and a sun


# ----------------------------------------------------------------------------- renders

def _scene(**fields):
    data = {"lvox_scene": 1, "film": {"width": 9, "height": 9}}
    data.update(fields)
    return lvox.Scene.from_dict(data)


FLOOR = {"name": "floor", "source": {"kind": "generator", "name": "quad", "params": {"size": [40000, 40000]}},
         "albedo": [0.5, 0.5, 0.5]}
LOOK_DOWN = {"position": [0, 1000, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "fov_y": 0.5}
ALL_INTEGRATORS = [("direct", {"spp": 64, "light_samples": 16}), ("mc", {"spp": 256, "max_depth": 1}),
                   ("mc", {"spp": 256, "max_depth": 2}), ("pcb", {"spp": 32, "light_samples": 16}),
                   ("pcbex", {"spp": 32, "light_samples": 16})]


def _mean_within_noise(result, expected, sigmas=5.0, floor=2e-3):
    image, var = result.image, result.aovs["variance"]
    sigma = np.sqrt(var.sum(axis=(0, 1))) / (image.shape[0] * image.shape[1])
    err = image.mean(axis=(0, 1)) - np.asarray(expected)
    assert (np.abs(err) < sigmas * sigma + floor * np.abs(expected)).all(), (image.mean(axis=(0, 1)), expected, sigma)


@pytest.mark.parametrize("integrator, settings", ALL_INTEGRATORS)
def test_floor_under_a_constant_sky_reflects_albedo_times_radiance(integrator, settings):
    # The floor sees the sky over its whole upper hemisphere: E = pi L, so L_o = albedo L.
    env = {"type": "environment", "color": [1.0, 0.8, 0.5], "intensity": 2.0}
    r = lvox.render(_scene(camera=LOOK_DOWN, meshes=[FLOOR], lights=[env]), integrator, seed=4, **settings)
    _mean_within_noise(r, 0.5 * 2.0 * np.array([1.0, 0.8, 0.5]))


@pytest.mark.parametrize("integrator, settings", ALL_INTEGRATORS)
def test_floor_under_the_builtin_sky_gets_its_irradiance(integrator, settings):
    # The sky gives a surface facing its zenith the irradiance E (luminance) that it is scaled to.
    env = {"type": "environment", "map": "builtin:sky", "intensity": 1.5}
    r = lvox.render(_scene(camera=LOOK_DOWN, meshes=[FLOOR], lights=[env]), integrator, seed=5, **settings)
    lum = r.image @ np.array([0.2126, 0.7152, 0.0722])
    sigma = math.sqrt((r.aovs["variance"] @ np.array([0.2126, 0.7152, 0.0722]) ** 2).sum()) / lum.size
    expected = 0.5 / math.pi * HORIZONTAL_IRRADIANCE * 1.5
    assert abs(lum.mean() - expected) < 5 * sigma + 2e-3 * expected, (lum.mean(), expected, sigma)


@pytest.mark.parametrize("integrator", ["direct", "mc", "pcb", "pcbex"])
def test_the_camera_sees_the_environment(integrator):
    const = lvox.render(_scene(camera=LOOK_DOWN, lights=[{"type": "environment", "color": [0.2, 0.4, 0.8]}]),
                        integrator, spp=2)
    np.testing.assert_allclose(const.image, np.broadcast_to([0.2, 0.4, 0.8], const.image.shape), rtol=1e-6)
    np.testing.assert_allclose(const.aovs["emission"], const.image, rtol=1e-6)
    # The sky rotated so that the camera (looking down -Y) sees its zenith: the zenith row's radiance.
    env = {"type": "environment", "map": "builtin:sky", "rotate": [180, 0, 0]}
    sky = lvox.render(_scene(camera=LOOK_DOWN, lights=[env]), integrator, spp=2)
    np.testing.assert_allclose(sky.image.mean(axis=(0, 1)), sky_texels()[0].mean(axis=0), rtol=2e-3)


def test_furnace_with_a_constant_environment():
    # An albedo-1 medium under a uniform sky neither adds nor removes light: every pixel sees L.
    scene, _ = homogeneous_medium_scene(sigma_t=0.2, albedo=(1.0, 1.0, 1.0), size=(12, 12, 12), spacing=(4, 4, 4))
    scene.set_environment(_core.EnvironmentLight(np.ones((1, 1, 3), np.float32), np.eye(3), [0.7, 0.7, 0.7]))
    scene.set_camera([0, 0, 120], [0, 0, 0], [0, 1, 0], 30)
    scene.build()
    out = _core.render(scene, "mc", {"spp": 64, "max_depth": -1}, 12, 12, seed=1, threads=2)
    image, var = out["image"], out["variance"]
    sigma = math.sqrt(var.sum()) / var.size
    assert abs(image.mean() - 0.7) < 5 * sigma + 1e-3, (image.mean(), sigma)
    assert (np.abs(image - 0.7) < 6 * np.sqrt(var) + 2e-3).all()
    # The same medium of albedo 1/2 is darker: the furnace is not passed by a renderer that ignores the medium.
    scene2, _ = homogeneous_medium_scene(sigma_t=0.2, albedo=(0.5, 0.5, 0.5), size=(12, 12, 12), spacing=(4, 4, 4))
    scene2.set_environment(_core.EnvironmentLight(np.ones((1, 1, 3), np.float32), np.eye(3), [0.7, 0.7, 0.7]))
    scene2.set_camera([0, 0, 120], [0, 0, 0], [0, 1, 0], 30)
    scene2.build()
    darker = _core.render(scene2, "mc", {"spp": 16, "max_depth": -1}, 12, 12, seed=1, threads=2)["image"]
    assert darker[4:8, 4:8].mean() < 0.6


def _box_on_floor_under_sky(integrator, **settings):
    box = {"name": "box", "source": {"kind": "generator", "name": "box",
                                     "params": {"size": [300, 300, 300], "center": [0, 150, 0]}},
           "albedo": [0.7, 0.3, 0.2]}
    cam = {"position": [500, 600, 900], "look_at": [0, 100, 0], "fov_y": 40}
    env = {"type": "environment", "map": "builtin:sky", "rotate": [0, 30, 0]}
    s = _scene(film={"width": 24, "height": 18}, camera=cam, meshes=[FLOOR, box], lights=[env])
    return lvox.render(s, integrator, **settings)


def test_mc_with_mis_equals_direct_at_depth_one_under_the_sky():
    a = _box_on_floor_under_sky("mc", spp=128, max_depth=1, seed=2)
    b = _box_on_floor_under_sky("direct", spp=64, light_samples=4, seed=3)
    diff = a.image - b.image
    sigma = np.sqrt(a.aovs["variance"] + b.aovs["variance"]) + 1e-6
    z = diff / sigma
    assert abs(diff.mean()) < 5 * math.sqrt((a.aovs["variance"] + b.aovs["variance"]).sum()) / diff.size + 1e-4
    assert np.abs(z).mean() < 1.2 and (np.abs(z) > 5).mean() < 0.01


@pytest.mark.parametrize("integrator", ["pcb", "pcbex"])
def test_point_based_color_bleeding_matches_mc_depth_two_under_the_sky(integrator):
    ref = _box_on_floor_under_sky("mc", spp=512, max_depth=2, seed=6)
    got = _box_on_floor_under_sky(integrator, spp=16, seed=7)
    assert got.image.mean() == pytest.approx(ref.image.mean(), rel=0.02)
    # Pixel by pixel (the box's shadow, its red bleeding onto the floor) within the two estimates' noise.
    z = (got.image - ref.image) / np.sqrt(got.aovs["variance"] + ref.aovs["variance"] + 1e-12)
    assert np.abs(z).mean() < 1.0 and (np.abs(z) > 5).mean() < 0.01, np.abs(z).mean()


def test_rotating_the_sky_changes_the_image():
    a = _box_on_floor_under_sky("direct", spp=4, seed=1).image
    env = {"type": "environment", "map": "builtin:sky", "rotate": [0, 210, 0]}
    box = {"name": "box", "source": {"kind": "generator", "name": "box",
                                     "params": {"size": [300, 300, 300], "center": [0, 150, 0]}}}
    s = _scene(film={"width": 24, "height": 18}, camera={"position": [500, 600, 900], "look_at": [0, 100, 0]},
               meshes=[FLOOR, box], lights=[env])
    b = lvox.render(s, "direct", spp=4, seed=1).image
    assert np.abs(a - b).mean() > 0.05 * a.mean()


# ----------------------------------------------------------------------------- the scene file

CAMERA = {"position": [0, 0, 5], "look_at": [0, 0, 0]}


def test_a_scene_takes_one_environment_and_no_background_beside_it():
    env = {"type": "environment"}
    with pytest.raises(SceneError, match="at most one"):
        _scene(camera=CAMERA, lights=[env, env])
    with pytest.raises(SceneError, match="background"):
        _scene(camera=CAMERA, lights=[env], background=[0.1, 0.1, 0.1])
    with pytest.raises(SceneError, match="builtin:sky"):
        _scene(camera=CAMERA, lights=[{"type": "environment", "map": "builtin:moon"}])


def test_map_files_are_read_and_their_problems_named(tmp_path):
    good = write_image(tmp_path / "env.exr", np.full((4, 8, 3), 0.25, np.float32))
    r = lvox.render(_scene(camera=LOOK_DOWN, lights=[{"type": "environment", "map": str(good)}]), "direct", spp=1)
    np.testing.assert_allclose(r.image, 0.25, rtol=1e-6)
    png = write_image(tmp_path / "env.png", np.full((4, 8, 3), 0.25, np.float32))
    negative = write_image(tmp_path / "neg.exr", np.full((4, 8, 3), -1.0, np.float32))
    for path, message in ((png, "linear HDR"), (negative, "negative"), (tmp_path / "missing.exr", "no such file")):
        with pytest.raises(LoadError, match=message) as info:
            lvox.render(_scene(camera=LOOK_DOWN, lights=[{"type": "environment", "map": str(path)}]), "direct", spp=1)
        assert path.name in str(info.value)


def test_a_map_path_is_relative_to_the_scene_file_and_survives_a_save(tmp_path):
    (tmp_path / "maps").mkdir()
    write_image(tmp_path / "maps" / "env.exr", np.full((2, 4, 3), 0.5, np.float32))
    data = {"lvox_scene": 1, "camera": LOOK_DOWN, "film": {"width": 4, "height": 4},
            "lights": [{"type": "environment", "map": "maps/env.exr"}]}
    (tmp_path / "scene.json").write_text(json.dumps(data))
    scene = lvox.Scene.load(tmp_path / "scene.json")
    assert scene.input_paths() == [tmp_path / "maps" / "env.exr"]
    (tmp_path / "elsewhere").mkdir()
    saved = lvox.Scene.load(scene.save(tmp_path / "elsewhere" / "copy.json"))
    assert saved == scene
    assert json.loads((tmp_path / "elsewhere" / "copy.json").read_text())["lights"][0]["map"] == "../maps/env.exr"
    np.testing.assert_allclose(lvox.render(saved, "direct", spp=1).image, 0.5, rtol=1e-6)


@pytest.mark.parametrize("integrator", ["direct", "mc", "pcbex"])
def test_a_hidden_environment_still_lights_but_the_camera_sees_the_background(integrator):
    cam = {"position": [0, 300, 1000], "look_at": [0, 0, 0], "fov_y": 40}  # the floor below, the sky above
    env = {"type": "environment", "map": "builtin:sky", "intensity": 1.0}
    seen = lvox.render(_scene(camera=cam, meshes=[FLOOR], lights=[env]), integrator, spp=8, seed=2)
    hidden = lvox.render(_scene(camera=cam, meshes=[FLOOR], lights=[dict(env, visible=False)],
                                background=[0.1, 0.0, 0.2]), integrator, spp=8, seed=2)
    sky_rows = hidden.aovs["alpha"].mean(axis=1) == 0  # rows where no camera ray meets the floor
    assert sky_rows.any() and not sky_rows.all()
    np.testing.assert_allclose(hidden.image[sky_rows], np.broadcast_to([0.1, 0.0, 0.2], hidden.image[sky_rows].shape))
    assert seen.image[sky_rows].mean() > 0.3  # the sky itself where it is visible
    # The floor is lit the same either way (same seed, same samples).
    np.testing.assert_allclose(hidden.image[~sky_rows], seen.image[~sky_rows], rtol=1e-5, atol=1e-6)


def test_a_visible_environment_and_a_background_are_refused_together_but_a_hidden_one_is_not():
    env = {"type": "environment"}
    with pytest.raises(SceneError, match="visible"):
        _scene(camera=CAMERA, lights=[env], background=[0.1, 0.1, 0.1])
    assert _scene(camera=CAMERA, lights=[dict(env, visible=False)], background=[0.1, 0.1, 0.1]).background[0] == 0.1


def test_a_map_whose_radiance_overflows_with_its_intensity_is_refused(tmp_path):
    with pytest.raises(ValueError, match="overflows"):
        _core.EnvironmentLight(np.full((2, 4, 3), 1e30, np.float32), np.eye(3), [1e10, 1e10, 1e10])
    hot = write_image(tmp_path / "hot.exr", np.full((2, 4, 3), 1e30, np.float32))
    with pytest.raises(SceneError, match="overflows"):
        lvox.render(_scene(camera=CAMERA, lights=[{"type": "environment", "map": str(hot), "intensity": 1e10}],
                           film={"width": 4, "height": 4}), "direct", spp=1)
