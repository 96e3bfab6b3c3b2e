"""Clipping a volume (a crop box, clip planes): every integrator and the point cloud see nothing outside."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lvox
from lvox.errors import SceneError

SIGMA_T = 0.02
FLOOR = {"name": "floor", "source": {"kind": "generator", "name": "quad", "params": {"size": [4000, 4000]}},
         "albedo": [0.5, 0.5, 0.5]}
# A purely absorbing box 32 mm on a side, y in [184, 216]: no light scatters, so every integrator
# gives the floor exactly the sun's light through what is left of it.
ABSORBER = {"name": "slab", "transform": {"translate": [0, 200, 0]},
            "source": {"kind": "generator", "name": "homogeneous_box", "params": {"size": [16, 16, 16], "spacing": [2, 2, 2]}},
            "transfer_function": {"opacity": [[-1000, 1], [1000, 1]], "color": [[0, 0.0, 0.0, 0.0]],
                                  "density_scale": SIGMA_T}}
CAMERA = {"position": [0, 150, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "fov_y": 1.0}
SUN = {"type": "directional", "direction": [0, -1, 0], "intensity": 3.0}


def _scene(clip=None):
    volume = dict(ABSORBER, **({"clip": clip} if clip is not None else {}))
    return lvox.Scene.from_dict({"lvox_scene": 1, "film": {"width": 9, "height": 9}, "camera": CAMERA,
                                 "meshes": [FLOOR], "volumes": [volume], "lights": [SUN]})


def _floor(thickness):
    return 0.5 / math.pi * 3.0 * math.exp(-SIGMA_T * thickness)


CLIPS = [
    ({"planes": [{"point": [0, 206, 0], "normal": [0, -1, 0]}]}, 22.0),  # keeps y <= 206: 184..206
    ({"box": {"min": [-100, 190, -100], "max": [100, 199, 100]}}, 9.0),   # keeps 190..199
    ({"box": {"min": [-100, 150, -100], "max": [100, 300, 100]},          # both: 195..216
      "planes": [{"point": [0, 195, 0], "normal": [0, 1, 0]}]}, 21.0),
    ({"planes": [{"point": [0, 0, 0], "normal": [0, -1, 0]}]}, 0.0),      # keeps y <= 0: nothing of it
]


@pytest.mark.parametrize("integrator, settings, rel", [
    ("direct", {"spp": 4}, 2e-3), ("pcb", {"gather_samples": 8}, 2e-3), ("pcbex", {"gather_samples": 8}, 2e-3),
    ("mc", {"spp": 64, "max_depth": 2}, 0.03),
])
@pytest.mark.parametrize("clip, left", CLIPS)
def test_light_through_a_clipped_slab_is_that_of_what_is_left(integrator, settings, rel, clip, left):
    r = lvox.render(_scene(clip), integrator, seed=1, **settings)
    assert r.image[..., 0].mean() == pytest.approx(_floor(left), rel=rel)


def test_the_unclipped_slab_is_the_reference():
    assert lvox.render(_scene(), "direct", spp=4).image[..., 0].mean() == pytest.approx(_floor(32.0), rel=2e-3)


def test_the_point_cloud_has_no_lvoxel_outside_the_clip():
    from lvox.viz.overlays import build_cloud

    scene = _scene({"planes": [{"point": [0, 206, 0], "normal": [0, -1, 0]}]})
    scene.volumes[0].transfer_function.color[0] = (0.0, 0.6, 0.6, 0.6)  # scattering, so lvoxels carry light
    cloud, _ = build_cloud(scene, "pcbex")
    lv = cloud.lvoxels()
    assert len(lv["center"]) > 0
    lowest = lv["center"][:, 1] - lv["half_size"]
    assert lowest.max() <= 206.0 + 1e-3  # every lvoxel reaches into the kept part
    full, _ = build_cloud(_scene(), "pcbex")
    assert full.lvoxels()["sigma_t"][:, 0].sum() > lv["sigma_t"][:, 0].sum()


@pytest.mark.parametrize("clip, needle", [
    ({"planes": [{"point": [0, 0, 0], "normal": [0, 0, 0]}]}, "normal must not be zero"),
    ({"box": {"min": [0, 0, 0], "max": [10, -1, 10]}}, "min must be below its max"),
    ({"planes": [{"point": [0, 0, 0], "normal": [0, 1, 0]}] * 7}, "at most 6"),
    ({"planes": [{"point": [0, float("nan"), 0], "normal": [0, 1, 0]}]}, "finite"),
])
def test_bad_clips_are_scene_errors_naming_the_field(clip, needle):
    with pytest.raises(SceneError, match="volumes.0..clip") as e:
        _scene(clip)
    assert needle in str(e.value)


def test_a_clip_changes_the_point_cloud_cache_key():
    """A cached cloud of the unclipped volume is not reused for the clipped one (the clip is content)."""
    a = lvox.render(_scene(), "pcbex", gather_samples=8, seed=2)
    b = lvox.render(_scene({"box": {"min": [-100, 190, -100], "max": [100, 199, 100]}}), "pcbex", gather_samples=8, seed=2)
    assert not b.stats["point_cloud"].get("point_cloud_reused")
    assert not np.allclose(a.image, b.image)
