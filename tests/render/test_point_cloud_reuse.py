"""A point cloud made once, used often: a camera-only change reuses the surfels, lvoxels, octree and their
cached light, and renders the very image a fresh cloud gives; anything that changes the cloud's content
(the scene, its transfer function, the settings that shape it, the seed) makes a new one, except a
colour-only transfer-function edit, which re-derives only the lvoxels' sigma_s and gives the fresh cloud's image
too. Scans are read once per process while their files are unchanged."""

from __future__ import annotations

import os

import numpy as np
import pytest

import lvox
from lvox import _core
from lvox.scene import Scene


def _scene(dx: float = 0.0, density: float = 0.02, width: int = 48, height: int = 36,
           color: tuple = (0.9, 0.8, 0.7)) -> Scene:
    return Scene.from_dict({
        "lvox_scene": 1, "film": {"width": width, "height": height},
        "camera": {"position": [dx, 150.0, 420.0], "look_at": [0.0, 90.0, 0.0], "fov_y": 45.0},
        "lights": [{"type": "point", "position": [0.0, 300.0, 100.0], "intensity": 3e5}],
        "meshes": [{"name": "room", "source": {"kind": "generator", "name": "cornell_room"}}],
        "volumes": [{"name": "fog", "source": {"kind": "generator", "name": "shepp_logan_head",
                                               "params": {"size": [24, 24, 20], "spacing": [4, 4, 4]}},
                     "transform": {"translate": [0.0, 90.0, 0.0]},
                     "transfer_function": {"name": "t", "opacity": [[-1000, 0.0], [0, 0.0], [100, 1.0], [3000, 1.0]],
                                           "color": [[0, *color]], "density_scale": density}}]})


def _forget_everything():
    """What a fresh process has: no point cloud, no scan read, no medium classified."""
    from lvox.volume_cache import VOLUMES

    _core.clear_point_cloud_cache()
    VOLUMES.clear()


@pytest.fixture(autouse=True)
def _empty_cache():
    _forget_everything()
    yield
    _forget_everything()


@pytest.mark.parametrize("integrator", ["pcbex", "pcb"])
def test_a_camera_only_change_reuses_the_cloud_and_gives_a_fresh_clouds_image(integrator):
    settings = {"gather_samples": 16, "spp": 2}
    first = lvox.render(_scene(), integrator, seed=3, **settings)
    assert first.stats["point_cloud"]["point_cloud_reused"] == 0 and _core.point_cloud_cache_bytes() > 0
    moved = _scene(dx=40.0)
    reused = lvox.render(moved, integrator, seed=3, **settings)
    assert reused.stats["point_cloud"]["point_cloud_reused"] == 1
    assert "lvoxel_sampling" not in reused.stats["phase_seconds"]
    assert reused.stats["media_reused"] == 1  # the scan's medium and majorant grid too
    _forget_everything()
    fresh = lvox.render(moved, integrator, seed=3, **settings)
    assert fresh.stats["point_cloud"]["point_cloud_reused"] == 0 and fresh.stats["media_reused"] == 0
    assert np.array_equal(reused.image, fresh.image)
    assert reused.stats["point_cloud"]["surfels"] == fresh.stats["point_cloud"]["surfels"]
    # The camera-sample settings do not shape the cloud either.
    more = lvox.render(moved, integrator, seed=3, gather_samples=16, spp=4)
    assert more.stats["point_cloud"]["point_cloud_reused"] == 1


@pytest.mark.parametrize("change", ["transfer function", "cloud setting", "seed", "geometry"])
def test_a_change_of_what_the_cloud_holds_makes_a_new_one(change):
    lvox.render(_scene(), "pcbex", seed=3, gather_samples=16, spp=1)
    scene, kwargs = _scene(), {"seed": 3, "gather_samples": 16, "spp": 1}
    if change == "transfer function":
        scene = _scene(density=0.03)
    elif change == "cloud setting":
        kwargs["lvoxel_size"] = 2.0
    elif change == "seed":
        kwargs["seed"] = 4
    else:
        d = scene.to_dict()
        d["meshes"].append({"name": "box", "source": {"kind": "generator", "name": "box",
                                                      "params": {"size": [20, 20, 20], "center": [60, 10, 0]}}})
        scene = Scene.from_dict(d)
    r = lvox.render(scene, "pcbex", **kwargs)
    assert r.stats["point_cloud"]["point_cloud_reused"] == 0


def test_a_colour_only_edit_recolours_the_cloud_and_gives_a_fresh_clouds_image():
    settings = {"gather_samples": 16, "spp": 2, "seed": 3}
    first = lvox.render(_scene(), "pcbex", **settings)
    red = _scene(color=(0.95, 0.3, 0.2))
    recoloured = lvox.render(red, "pcbex", **settings)
    pc = recoloured.stats["point_cloud"]
    assert pc["point_cloud_recoloured"] == 1 and pc["point_cloud_reused"] == 0
    assert "lvoxel_recolour" in recoloured.stats["phase_seconds"]
    assert "lvoxel_sampling" not in recoloured.stats["phase_seconds"]
    assert recoloured.stats["media_reclassified"] == 1
    _forget_everything()
    fresh = lvox.render(red, "pcbex", **settings)
    assert fresh.stats["point_cloud"]["point_cloud_recoloured"] == 0 and fresh.stats["media_reclassified"] == 0
    assert np.array_equal(recoloured.image, fresh.image)
    # The colour shows: where the medium's light changed, it lost blue (albedo 0.7 -> 0.2) and kept red.
    changed = np.abs(recoloured.image[..., :3] - first.image[..., :3]).max(axis=-1) > 0.01
    assert changed.sum() > 20
    assert recoloured.image[..., 2][changed].sum() < 0.8 * first.image[..., 2][changed].sum()
    assert recoloured.image[..., 0][changed].sum() > 0.98 * first.image[..., 0][changed].sum()
    # An opacity edit is not a recolour: the lvoxels are sampled again.
    thicker = lvox.render(_scene(density=0.03, color=(0.95, 0.3, 0.2)), "pcbex", **settings)
    assert thicker.stats["point_cloud"]["point_cloud_recoloured"] == 0
    assert "lvoxel_sampling" in thicker.stats["phase_seconds"]


@pytest.mark.parametrize("integrator", ["mc", "pcbex"])
def test_a_medium_reclassified_after_an_opacity_edit_renders_as_a_fresh_one(integrator):
    settings = {"seed": 3, "spp": 2, **({"gather_samples": 16} if integrator == "pcbex" else {})}
    lvox.render(_scene(), integrator, **settings)
    thicker = _scene(density=0.05)
    edited = lvox.render(thicker, integrator, **settings)
    assert edited.stats["media_reclassified"] == 1 and edited.stats["media_reused"] == 0
    _forget_everything()
    fresh = lvox.render(thicker, integrator, **settings)
    assert fresh.stats["media_reclassified"] == 0
    assert np.array_equal(edited.image, fresh.image)
    # A camera-only change of the edited scene finds the edited medium.
    moved = Scene.from_dict({**thicker.to_dict(), "camera": {"position": [30.0, 150.0, 420.0],
                                                             "look_at": [0.0, 90.0, 0.0], "fov_y": 45.0}})
    assert lvox.render(moved, integrator, **settings).stats["media_reused"] == 1


def test_a_kept_medium_leaves_with_its_scan():
    from lvox.volume import Volume
    from lvox.volume_cache import VolumeCache

    cache = VolumeCache(capacity=1)
    a = cache.get("a", lambda: Volume.from_spacing(np.zeros((2, 2, 2), np.int16)))
    kept = cache.derived(a, "tf", lambda others: object())
    assert cache.derived(a, "tf", lambda others: 1 / 0) is kept
    assert cache.derived(a, "tf 2", lambda others: others) == [kept]  # an edit sees what is kept
    cache.get("b", lambda: Volume.from_spacing(np.ones((2, 2, 2), np.int16)))  # evicts "a"
    assert cache.derived(a, "tf", lambda others: others) == []  # made afresh, nothing kept before
    assert cache._derived == {}  # and not kept for a scan the cache no longer holds
    outside = Volume.from_spacing(np.zeros((2, 2, 2), np.int16))  # never read through the cache
    assert cache.derived(outside, "tf", lambda others: [others]) == [[]]


def _placed_twice(dy: float = 0.0, camera_x: float = 0.0) -> Scene:
    d = _scene(dx=camera_x).to_dict()
    second = {**d["volumes"][0], "name": "fog 2", "transform": {"translate": [60.0, 90.0 + dy, 0.0]}}
    d["volumes"].append(second)
    return Scene.from_dict(d)


def test_one_scan_placed_twice_keeps_both_media():
    lvox.render(_placed_twice(), "mc", seed=3, spp=1)
    moved = lvox.render(_placed_twice(camera_x=30.0), "mc", seed=3, spp=1)
    assert moved.stats["media_reused"] == 2


@pytest.mark.parametrize("change", ["transform", "clip"])
def test_a_moved_or_clipped_volume_gets_a_new_medium_and_a_fresh_image(change):
    lvox.render(_placed_twice(), "mc", seed=3, spp=2)
    d = _placed_twice().to_dict()
    if change == "transform":
        d["volumes"][1]["transform"] = {"translate": [60.0, 70.0, 0.0]}
    else:
        d["volumes"][1]["clip"] = {"planes": [{"point": [60.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}]}
    edited_scene = Scene.from_dict(d)
    edited = lvox.render(edited_scene, "mc", seed=3, spp=2)
    assert edited.stats["media_reused"] == 1 and edited.stats["media_reclassified"] == 0  # the other entry's
    _forget_everything()
    fresh = lvox.render(edited_scene, "mc", seed=3, spp=2)
    assert np.array_equal(edited.image, fresh.image)


def test_pcbs_cloud_of_surfels_survives_a_colour_only_edit():
    lvox.render(_scene(), "pcb", gather_samples=16, spp=1, seed=3)
    r = lvox.render(_scene(color=(0.2, 0.9, 0.3)), "pcb", gather_samples=16, spp=1, seed=3)
    assert r.stats["point_cloud"]["point_cloud_reused"] == 1


def test_the_extinction_hash_ignores_the_albedo_and_sees_the_opacity():
    hu = np.zeros((8, 8, 8), np.int16)

    def built(color, opacity=1.0):
        tf = _core.TransferFunction(np.array([[-1000, opacity], [1000, opacity]], np.float32),
                                    np.array([[0, *color]], np.float32), 0.1)
        s = _core.Scene()
        s.add_medium(hu, tf, np.eye(4))
        s.set_camera([0.0, 0.0, 50.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 40.0)
        s.build()
        return s

    grey, red, faint = built((0.8, 0.8, 0.8)), built((0.9, 0.2, 0.2)), built((0.8, 0.8, 0.8), 0.5)
    assert grey.extinction_hash() == red.extinction_hash() and grey.content_hash() != red.content_hash()
    assert grey.extinction_hash() != faint.extinction_hash()


def test_the_content_hash_sees_the_voxels_and_ignores_the_camera():
    hu = np.zeros((8, 8, 8), np.int16)
    tf = _core.TransferFunction(np.array([[-1000, 1.0], [1000, 1.0]], np.float32), np.array([[0, 0.8, 0.8, 0.8]], np.float32), 0.1)

    def built(volume, camera_x):
        s = _core.Scene()
        s.add_medium(volume, tf, np.eye(4))
        s.set_camera([camera_x, 0.0, 50.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 40.0)
        s.build()
        return s

    a, b = built(hu, 0.0), built(hu, 30.0)
    assert a.content_hash() == b.content_hash()
    changed = hu.copy()
    changed[4, 4, 4] = 1
    assert built(changed, 0.0).content_hash() != a.content_hash()


def test_a_scan_is_read_once_while_its_file_is_unchanged(tmp_path):
    from lvox.io.raw import save_sidecar
    from lvox.volume_cache import VOLUMES

    VOLUMES.clear()
    path = tmp_path / "scan.raw"
    (np.arange(4 * 5 * 6, dtype=np.int16) * 3).tofile(path)
    save_sidecar(path, dims=(6, 5, 4), dtype="int16", endian="little")
    d = _scene().to_dict()
    d["volumes"][0]["source"] = {"kind": "raw", "path": str(path)}
    scene = Scene.from_dict(d)
    from lvox._assemble import load_volume

    a = load_volume(scene, scene.volumes[0], 0)
    b = load_volume(scene, scene.volumes[0], 0)
    assert a.hu is b.hu and not a.hu.flags.writeable  # one read, shared and protected
    assert a.world_from_voxel is not b.world_from_voxel
    # A changed file is read again.
    (np.arange(4 * 5 * 6, dtype=np.int16) * 5).tofile(path)
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    c = load_volume(scene, scene.volumes[0], 0)
    assert c.hu is not a.hu and int(c.hu.max()) == 5 * (4 * 5 * 6 - 1)
    VOLUMES.clear()
