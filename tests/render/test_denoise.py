"""``denoise="oidn"``: Intel Open Image Denoise on every integrator's image and previews, guided by albedo and
normal AOVs that volumes have too; ``none`` changes nothing; a missing package is a clear lvox error."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import lvox
from lvox.errors import MissingPackageError, SettingsError

pyoidn = pytest.importorskip("pyoidn", reason="denoising needs Intel Open Image Denoise (pip install pyoidn)")


def _demo(w=64, h=48):
    from lvox.bench.scenes import demo

    return demo(w, h)


def _tiny_volume_scene(w=24, h=18):
    from lvox.scene import Scene

    return Scene.from_dict({
        "lvox_scene": 1, "film": {"width": w, "height": h},
        "camera": {"position": [0.0, 0.0, 300.0], "look_at": [0.0, 0.0, 0.0], "fov_y": 30.0},
        "lights": [{"type": "point", "position": [100.0, 200.0, 250.0], "intensity": 3e5}],
        "volumes": [{"name": "block", "source": {"kind": "generator", "name": "homogeneous_box",
                                                 "params": {"size": [12, 12, 12], "spacing": [5, 5, 5]}},
                     "transfer_function": {"name": "dense", "opacity": [[-2000, 1.0], [4000, 1.0]],
                                           "color": [[0, 0.8, 0.6, 0.5]], "density_scale": 0.5}}]})


def test_oidn_brings_mc_at_4_spp_closer_to_the_converged_image():
    from lvox.bench.metrics import flip, relative_mse

    scene = _demo(96, 72)
    reference = lvox.render(scene, "mc", spp=512, pass_spp=64, max_depth=2, seed=99).image
    noisy = lvox.render(scene, "mc", spp=4, max_depth=2, seed=3)
    clean = lvox.render(scene, "mc", spp=4, max_depth=2, seed=3, denoise="oidn")
    assert np.array_equal(clean.aovs["color_noisy"], noisy.image)  # the noisy image is kept, unchanged
    assert flip(clean.image, reference)[0] < flip(noisy.image, reference)[0]
    assert relative_mse(clean.image, reference) < 0.5 * relative_mse(noisy.image, reference)
    assert clean.stats["phase_seconds"]["denoise"] > 0 and clean.stats["denoise"]["denoiser"] == "oidn"
    assert "denoised: oidn" in clean.summary()


@pytest.mark.parametrize("integrator,settings", [("mc", {"spp": 2, "max_depth": 2}), ("direct", {"spp": 2}),
                                                 ("pcb", {"gather_samples": 8}), ("pcbex", {"gather_samples": 8})])
def test_denoise_none_is_bit_identical_to_no_setting(integrator, settings):
    scene = _demo(24, 18)
    plain = lvox.render(scene, integrator, seed=5, **settings)
    none = lvox.render(scene, integrator, seed=5, denoise="none", **settings)
    assert np.array_equal(plain.image, none.image) and "color_noisy" not in none.aovs
    assert "denoise" not in none.stats["phase_seconds"]


@pytest.mark.parametrize("integrator", ["mc", "direct", "pcb", "pcbex"])
def test_every_integrator_denoises_to_a_finite_image(integrator):
    r = lvox.render(_demo(24, 18), integrator, seed=5, spp=1, denoise="oidn")
    assert r.image.shape == (18, 24, 3) and np.isfinite(r.image).all() and r.image.min() >= 0
    assert not np.array_equal(r.image, r.aovs["color_noisy"])


def test_nan_and_inf_never_come_out():
    from lvox.denoise import denoise_image

    rng = np.random.default_rng(4)
    color = rng.random((16, 20, 3), dtype=np.float32)
    color[3, 4] = np.nan
    color[5, 6, 1] = np.inf
    color[7, 8] = -np.inf
    albedo = np.full_like(color, 0.5)
    albedo[1, 1] = np.nan
    normal = np.zeros_like(color)
    normal[2, 2] = np.inf
    for prefilter in (False, True):
        out, seconds = denoise_image(color, albedo, normal, prefilter=prefilter, threads=1)
        assert np.isfinite(out).all() and out.min() >= 0 and seconds >= 0
    with pytest.raises(SettingsError, match="H x W x 3"):
        denoise_image(np.zeros((4, 4), np.float32))


def test_a_missing_pyoidn_is_an_lvox_error_naming_the_package(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyoidn", None)  # import pyoidn now raises ImportError
    with pytest.raises(MissingPackageError, match="pip install pyoidn"):
        lvox.render(_demo(8, 6), "direct", spp=1, denoise="oidn")
    assert lvox.denoise.available() is False
    assert lvox.render(_demo(8, 6), "direct", spp=1, denoise="none").image.shape == (6, 8, 3)  # none needs nothing


def test_the_cli_and_scene_files_take_denoise(tmp_path, capsys, monkeypatch):
    from lvox.cli import main
    from lvox.io.image import read_image

    scene = _demo(16, 12)
    path = tmp_path / "demo.json"
    scene.save(path)
    out = tmp_path / "out.exr"
    assert main(["render", str(path), "-o", str(out), "--integrator", "mc", "--spp", "2", "--set", "denoise=oidn",
                 "--quiet"]) == 0
    image, aovs = read_image(out)
    assert {"color_noisy", "albedo", "normal"} <= set(aovs)
    assert not np.array_equal(image, aovs["color_noisy"])
    # In a scene file, and refused with the allowed values listed.
    d = scene.to_dict()
    d["integrator"] = {"name": "mc", "settings": {"spp": 2, "denoise": "oidn"}}
    assert lvox.Scene.from_dict(d).integrator.settings["denoise"] == "oidn"
    d["integrator"]["settings"]["denoise"] = "fast"
    with pytest.raises(lvox.errors.SceneError, match="choices: none, oidn"):
        lvox.Scene.from_dict(d)
    monkeypatch.setitem(sys.modules, "pyoidn", None)
    assert main(["render", str(path), "-o", str(tmp_path / "x.exr"), "--set", "denoise=oidn", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "pip install pyoidn" in err and "Traceback" not in err
    assert not (tmp_path / "x.exr").exists()


def test_every_preview_pass_is_denoised():
    from lvox.denoise import denoise_image

    seen = []
    r = lvox.render(_demo(96, 72), "mc", spp=64, pass_spp=4, max_depth=2, seed=2, threads=1, denoise="oidn",
                    preview=lambda image, passes, info: seen.append((passes, image, info)))
    assert seen, "no preview arrived (each pass should take longer than one poll)"
    passes = [p for p, _, _ in seen]
    assert passes == sorted(set(passes)) and passes[-1] < 16
    for _, image, info in seen:
        assert info["denoise_seconds"] > 0 and np.isfinite(image).all()
        assert not np.array_equal(image, info["noisy"])
    assert r.stats["denoise"]["previews"] == len(seen)
    # A two-argument callback still works, and gets the denoised image, not the noisy one.
    two = []
    lvox.render(_demo(96, 72), "mc", spp=64, pass_spp=4, max_depth=2, seed=2, threads=1, denoise="oidn",
                preview=lambda image, passes: two.append((passes, image)))
    assert two
    noisy = lvox.render(_demo(96, 72), "mc", spp=4 * two[0][0], pass_spp=4, max_depth=2, seed=2, threads=1)
    expected, _ = denoise_image(noisy.image, noisy.aovs["albedo"], noisy.aovs["normal"],
                                emission=noisy.aovs["emission"], threads=1)
    np.testing.assert_allclose(two[0][1], expected, atol=1e-5)


def test_volumes_have_normal_and_albedo_guides():
    scene = _tiny_volume_scene()
    for integrator, settings in (("mc", {"spp": 8, "max_depth": 1}), ("direct", {"spp": 4}),
                                 ("pcbex", {"spp": 2, "gather_samples": 8})):
        r = lvox.render(scene, integrator, seed=1, **settings)
        n, a, alpha = r.aovs["normal"], r.aovs["albedo"], r.aovs["alpha"]
        centre = n[9, 12]
        # Seen face on through the camera at +z, the dense block's front face: its gradient normal faces the camera.
        assert centre[2] > 0.9, (integrator, centre)
        lengths = np.linalg.norm(n, axis=-1)
        assert np.allclose(lengths[alpha > 0.99], 1.0, atol=1e-3) and np.all(lengths[alpha == 0] == 0)
        assert a[9, 12] == pytest.approx([0.8, 0.6, 0.5], abs=0.05)


def test_denoise_threads_and_guides_are_settings():
    settings = lvox.integrator_settings("pcbex")
    assert settings["denoise"]["default"] == "none" and settings["denoise_guides"]["default"] == "raw"
    a = lvox.render(_demo(24, 18), "mc", spp=2, seed=1, threads=1, denoise="oidn", denoise_guides="prefilter")
    b = lvox.render(_demo(24, 18), "mc", spp=2, seed=1, threads=2, denoise="oidn", denoise_guides="prefilter")
    assert np.array_equal(a.aovs["color_noisy"], b.aovs["color_noisy"])  # the render does not depend on threads
    assert np.allclose(a.image, b.image, atol=1e-3) and a.stats["denoise"]["prefiltered_guides"]
    with pytest.raises(SettingsError, match="choices: raw, prefilter"):
        lvox.render(_demo(8, 6), "mc", spp=1, denoise="oidn", denoise_guides="clean")


def test_what_the_camera_sees_emit_is_kept_out_of_the_denoiser():
    from lvox.bench.metrics import relative_mse

    scene = _demo(48, 36)  # the room's light is in view
    r = lvox.render(scene, "mc", spp=4, max_depth=2, seed=3, denoise="oidn")
    emission = r.aovs["emission"]
    lit = emission.max(-1) > 1.0
    assert lit.any() and (emission <= r.aovs["color_noisy"] + 1e-4).all()
    assert (r.image[lit] >= emission[lit] - 1e-4).all()  # the light is added back whole
    # Its neighbours get no light smeared into them: against a converged image, leaving the emission out
    # beats denoising the whole image (where the filter blurs the light's noisy edge into the ceiling).
    from lvox.denoise import denoise_image

    reference = lvox.render(scene, "mc", spp=256, pass_spp=64, max_depth=2, seed=9).image
    split, whole, noisy = [], [], []
    for seed in (3, 4, 5):  # a mean over three renders: one 4 spp image of 48 x 36 pixels is a noisy judge
        r = lvox.render(scene, "mc", spp=4, max_depth=2, seed=seed, denoise="oidn")
        split.append(relative_mse(r.image, reference))
        whole.append(relative_mse(denoise_image(r.aovs["color_noisy"], r.aovs["albedo"], r.aovs["normal"])[0],
                                  reference))
        noisy.append(relative_mse(r.aovs["color_noisy"], reference))
    assert np.mean(split) < 0.5 * np.mean(whole) and np.mean(split) < np.mean(noisy), (split, whole, noisy)
    for integrator in ("direct", "pcbex"):
        e = lvox.render(scene, integrator, seed=3, spp=1, gather_samples=8).aovs["emission"] \
            if integrator == "pcbex" else lvox.render(scene, integrator, seed=3, spp=1).aovs["emission"]
        assert (e.max(-1) > 1.0).any()
