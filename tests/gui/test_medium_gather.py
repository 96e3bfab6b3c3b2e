"""The gather overlay of a pixel that sees a medium (issue 18): a CT scan has no triangle and no
surfel, so a click on it shows its camera ray's march, the lvoxels it passes and the in-scatter
gather rays of one step (the march itself, without Qt: tests/render/test_medium_march_overlay.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

# First: it skips this module, saying what to install, where Qt cannot open a window.
from qt_fixtures import _own_config, phantom_scene, save_screenshot, window  # noqa: F401, I001

from lvox.viz import overlays  # noqa: E402

FILM = (32, 24)


@pytest.fixture
def head_only_scene(tmp_path):
    """A volume-only scene (no floor, no mesh at all): a 32^3 Shepp-Logan head, 2 mm voxels."""
    path = tmp_path / "head.json"
    path.write_text(json.dumps({
        "lvox_scene": 1, "film": {"width": FILM[0], "height": FILM[1]},
        "camera": {"position": [0.0, -150.0, 20.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0], "fov_y": 40},
        "lights": [{"type": "directional", "direction": [0.3, 0.8, -0.5], "intensity": 3.0}],
        "volumes": [{"name": "head", "source": {"kind": "generator", "name": "shepp_logan_head",
                                                "params": {"size": [32, 32, 32]}},
                     "transfer_function": "skin_and_bone"}],
        "integrator": {"name": "pcbex"}}))
    return path


def _inside(points, lo, hi, margin=0.0):
    """(points, boxes) mask: point i lies in box j shrunk by ``margin`` on every side."""
    p = points[:, None, :]
    return np.all((p >= lo[None] + margin) & (p <= hi[None] - margin), axis=2)


def test_a_ct_pixel_shows_its_march_passed_lvoxels_and_gather(window, qtbot, head_only_scene):
    assert window.open_path(head_only_scene), window.last_error
    preview = window.preview
    preview.build_cloud()
    assert preview.wait_for_cloud(120)
    assert preview.cloud.stats["surfels"] == 0 and preview.cloud.stats["lvoxels"] > 0
    cx, cy = FILM[0] // 2, FILM[1] // 2
    g = preview.show_gather(cx, cy)
    assert g and g["what"] == "medium" and "gather" in preview.preview.overlay_actors
    march = g["march"]

    # The steps lie in the volume's box, in order along the ray.
    lo, hi = preview.assembled.volumes[0].world_bounds()
    steps = march["positions"]
    assert len(steps) >= 16
    assert np.all(steps >= lo - 1e-3) and np.all(steps <= hi + 1e-3)
    assert np.all(np.diff(march["t"]) > 0)
    # Transmittance from the camera: in (0, 1], never rising, and the skull really stops the light.
    T = march["transmittance"]
    assert np.all(T > 0) and np.all(T <= 1.0)
    assert np.all(np.diff(T, axis=0) <= 1e-7)
    assert T[-1].mean() < 0.5 < T[0].mean()

    # Passed lvoxels: every box listed meets the ray, and every box the ray goes well inside is listed
    # (checked by dense points along the ray, not by the slab test the code uses).
    lv = preview.cloud.lvoxels()
    passed = g["passed"]
    assert len(passed) > 0
    t0, t1 = march["segments"][0][0], march["segments"][-1][1]
    ts = np.linspace(t0, t1, 20000)
    pts = march["origin"] + march["direction"] * ts[:, None]
    half = lv["half_size"][:, None].astype(float)
    box_lo, box_hi = lv["center"] - half, lv["center"] + half
    touched = _inside(pts, box_lo[passed] - 1e-3, box_hi[passed] + 1e-3).any(axis=0)
    assert touched.all(), f"lvoxels {np.asarray(passed)[~touched]} do not meet the ray"
    deep = np.flatnonzero(_inside(pts, box_lo, box_hi, margin=0.01 * half.min()).any(axis=0))
    assert set(deep.tolist()) <= set(np.asarray(passed).tolist())

    # The steps are the renderer's: those the core's camera march lights with the scene's settings.
    core = preview.assembled.core
    settings = overlays.march_settings(preview.cloud_scene)
    c = core.camera_march(march["origin"].tolist(), march["direction"].tolist(), march["t_surface"],
                          settings["step_size"], settings["optical_step"])
    assert np.allclose(march["t"], c["t"]) and march["steps_taken"] == c["steps_taken"]
    # The gather is of the step that can scatter the most light (max weight x albedo, by the core).
    assert g["step"] == int(np.argmax(c["wmax"]))
    # pcbex with its isotropic cache reads the lvoxel holding the step, where that one is optically
    # thin (the rays then start at its centre); in a thick one it gathers at the step.
    s = preview.cloud_scene.integrator.settings
    n = int(s.get("volume_gather_samples", 1))
    holding = np.flatnonzero(np.all(np.abs(steps[g["step"]] - lv["center"]) <= lv["half_size"][:, None] + 1e-6, axis=1))
    assert len(holding) >= 1
    i = int(holding[np.argmin(lv["half_size"][holding])])
    thick = float(lv["sigma_t"][i].max()) * 2 * float(lv["half_size"][i]) > float(s.get("lvoxel_max_optical_size", 2.0))
    if thick:
        assert g["mode"] == "gather" and np.allclose(g["hit"], steps[g["step"]])
        assert g["note"].startswith(f"lvoxel {i} here is optically thicker")
    else:
        assert g["mode"] == "cache" and g["lvoxel"] == i and np.allclose(g["hit"], lv["center"][i])
        assert g["note"].startswith(f"the renderer reads lvoxel {i}'s cached light here")
    assert np.isclose(g["cut"], float(s.get("cluster_cut", 0.5)) * 4 * np.pi / (8 * n))
    assert len(g["kinds"]) == 64 and len(g["lengths"]) == 64 and np.all(g["lengths"] > 0)
    assert set(g["kinds"]) <= set(overlays.RAY_COLORS)
    assert np.allclose(np.linalg.norm(g["directions"], axis=1), 1.0)
    text = preview.cloud_info.text()
    assert f"pixel ({cx}, {cy}): medium from t=" in text
    assert (f"{len(steps)} lit steps of {march['steps_taken']}, {len(passed)} lvoxels passed, "
            f"gather at step {g['step']}") in text
    assert g["note"] and g["note"] in text  # the cache or per-step gather, as the renderer does it there

    # A chosen step.
    g3 = preview.show_gather(cx, cy, step=3)
    assert g3["step"] == 3
    if g3["mode"] == "cache":
        assert np.all(np.abs(g3["march"]["positions"][3] - g3["hit"]) <= lv["half_size"][g3["lvoxel"]] + 1e-4)
    else:
        assert np.allclose(g3["hit"], g3["march"]["positions"][3])
    assert "gather at step 3 " in preview.cloud_info.text()
    g = preview.show_gather(cx, cy)

    # A look from the side, so the ray is not seen end-on from its own camera; the window as the
    # user sees it, then the 3D view without the volume, which hides what lies inside the skin.
    view = preview.view
    mid = steps[len(steps) // 2]
    view.camera_position = [tuple(mid + np.array([160.0, -40.0, 60.0])), tuple(mid), (0.0, 0.0, 1.0)]
    view.render()
    qtbot.wait(200)
    save_screenshot(window, "medium-gather")
    preview.preview.volume_actor.SetVisibility(False)
    view.render()
    qtbot.wait(200)
    save_screenshot(view, "medium-gather-3d")
    preview.preview.volume_actor.SetVisibility(True)

    # A corner pixel misses the head: it says so and draws nothing.
    assert preview.show_gather(0, 0) == {}
    assert preview.cloud_info.text() == "pixel (0, 0) sees neither a surface nor a medium"
    assert "gather" not in preview.preview.overlay_actors


def test_the_bone_behind_which_a_floor_lies_shows_the_medium(window, qtbot, phantom_scene):
    # The case: a CT head over a floor; its bone pixel hit the floor's triangle and, with no
    # surfel there, said it saw no surface. The floor itself keeps its surface gather.
    window.open_path(phantom_scene)
    preview = window.preview
    preview.build_cloud()
    assert preview.wait_for_cloud(120)
    scene = preview.cloud_scene
    g = preview.show_gather(scene.film.width // 2, scene.film.height // 2)
    march = g["march"]
    assert g["what"] == "medium" and np.isfinite(march["t_surface"])
    # The head takes every channel of the light under 1/2 before the floor (checked by the shadow-ray
    # march, not the overlay's), and the overlay's depth lies in front of the floor.
    floor_point = march["origin"] + march["direction"] * (march["t_surface"] - 1e-3)
    T_floor = preview.assembled.core.transmittance(march["origin"][None].astype(np.float32),
                                                   floor_point[None].astype(np.float32), 0.1)
    assert float(T_floor.max()) < 0.5
    assert march["depth"] is not None and march["depth"] < march["t_surface"]
    assert "medium from t=" in preview.cloud_info.text()
    floor = preview.show_gather(scene.film.width // 2, scene.film.height - 3)
    assert floor["what"] == "surface" and len(floor["kinds"]) == 64


def test_the_volume_can_be_hidden_to_see_the_overlay_inside(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    qtbot.waitUntil(lambda: window.preview.preview.volume_actor is not None, timeout=20_000)
    actor = window.preview.preview.volume_actor
    window.preview.show_volume.setChecked(False)
    assert not actor.GetVisibility()
    window.open_path(phantom_scene)  # a new scan keeps the choice
    qtbot.waitUntil(lambda: window.preview.preview.volume_actor is not None and
                    window.preview.preview.volume_actor is not actor, timeout=20_000)
    assert not window.preview.preview.volume_actor.GetVisibility()
    window.preview.show_volume.setChecked(True)
    assert window.preview.preview.volume_actor.GetVisibility()
