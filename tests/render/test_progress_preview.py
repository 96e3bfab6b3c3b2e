"""`lvox.render(preview=...)`: the image after each progressive pass is exactly the image a render
with that many samples gives (the per-pass random streams do not depend on when it is looked at)."""

from __future__ import annotations

import numpy as np

import lvox
from lvox.scene import Scene


def _scene(width=96, height=72):
    return Scene.from_dict({
        "lvox_scene": 1, "film": {"width": width, "height": height},
        "camera": {"position": [0.0, 200.0, 700.0], "look_at": [0.0, 200.0, 0.0], "fov_y": 50.0},
        "lights": [{"type": "point", "position": [0.0, 380.0, 100.0], "intensity": 2e5}],
        "meshes": [{"name": "room", "source": {"kind": "generator", "name": "cornell_room"}}]})


def test_each_preview_equals_a_render_of_that_many_samples():
    scene = _scene()
    seen = []
    final = lvox.render(scene, "mc", seed=3, threads=1, spp=64, pass_spp=4, max_depth=2,
                        preview=lambda image, passes: seen.append((passes, image.copy())))
    assert seen, "no preview arrived (each pass should take longer than one poll)"
    passes = [p for p, _ in seen]
    assert passes == sorted(set(passes)) and passes[-1] < 16  # the last pass is the result, not a preview
    for p, image in seen[:3]:
        same = lvox.render(scene, "mc", seed=3, threads=1, spp=4 * p, pass_spp=4, max_depth=2)
        assert image.shape == (72, 96, 3)
        np.testing.assert_array_equal(image, same.image)
    assert not np.array_equal(seen[0][1], final.image)


def test_no_preview_callback_costs_nothing_and_direct_has_none():
    calls = []
    lvox.render(_scene(16, 12), "direct", spp=4, preview=lambda *a: calls.append(a))
    assert calls == []  # one pass: the result itself
