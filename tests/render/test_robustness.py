"""Regressions for defects found in review: hangs, crashes and biases the core must never show again."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import lvox
from lvox import _core

from conftest import homogeneous_medium_scene


def _lit_box_scene():
    scene, _ = homogeneous_medium_scene(sigma_t=0.05)
    scene.add_point_light([0.0, 200.0, 0.0], [1e5] * 3)
    scene.set_camera([0, 0, 300], [0, 0, 0], [0, 1, 0], 30)
    scene.build()
    return scene


@pytest.mark.timeout(60)
def test_cancelling_a_many_pass_render_never_hangs():
    scene = _lit_box_scene()
    for attempt in range(20):
        calls = []

        def progress(fraction):
            calls.append(fraction)
            return len(calls) < 2

        out = _core.render(scene, "mc", {"spp": 10**6, "pass_spp": 1}, 3, 3, threads=4, tile_size=1,
                           progress=progress, poll_seconds=0.001)
        assert out["stats"]["cancelled"]


def test_thread_counts_are_bounded():
    scene = _lit_box_scene()
    with pytest.raises(ValueError, match="threads"):
        _core.render(scene, "direct", {}, 4, 4, threads=50000)


def test_none_is_refused_not_dereferenced():
    with pytest.raises(TypeError):
        _core.render(None, "direct", {}, 4, 4)
    with pytest.raises(TypeError):
        _core.Scene().add_medium(np.zeros((2, 2, 2), np.int16), None, np.eye(4))


def test_scene_cannot_change_while_rendering():
    scene = _lit_box_scene()
    errors = []

    def mutate():
        time.sleep(0.1)
        try:
            scene.add_material([0.5, 0.5, 0.5])
        except RuntimeError as e:
            errors.append(str(e))

    t = threading.Thread(target=mutate)
    t.start()
    _core.render(scene, "mc", {"spp": 4000}, 32, 32, threads=1)
    t.join()
    assert errors and "while a render is running" in errors[0]
    scene.add_material([0.5, 0.5, 0.5])  # allowed again once the render is over


def test_bvh_leaf_size_is_validated():
    v = np.eye(3, dtype=np.float32)
    f = np.array([[0, 1, 2]], np.int32)
    for bad in (0, -1, 256, 70000):
        with pytest.raises(ValueError, match="max_leaf_size"):
            _core.TriangleBVH(v, f, max_leaf_size=bad)


def test_deeply_nested_geometry_builds_a_bounded_tree(rng):
    # Triangles at geometrically shrinking scales around the origin, plus a dense cluster there:
    # the SAH would keep peeling one level per scale.
    tris = []
    for k in range(60):
        s = 2.6 ** -k
        tris.append([[s, 0, 0], [0, s, 0], [0, 0, s]])
    cluster = rng.normal(scale=1e-30, size=(3000, 3, 3)) + np.array([[1e-29, 0, 0], [0, 1e-29, 0], [0, 0, 1e-29]])
    vertices = np.concatenate([np.array(tris, float), cluster]).reshape(-1, 3).astype(np.float32)
    faces = np.arange(len(vertices), dtype=np.int32).reshape(-1, 3)
    bvh = _core.TriangleBVH(vertices, faces)
    assert bvh.depth < 120
    origins = np.tile(np.array([[0.2, 0.2, -1.0]], np.float32), (50, 1)) * rng.uniform(0.5, 1.0, (50, 1)).astype(np.float32)
    directions = np.tile(np.array([[0, 0, 1]], np.float32), (50, 1))
    t, _ = bvh.intersect(origins, directions)
    t_ref, _ = bvh.intersect_brute_force(origins, directions)
    np.testing.assert_array_equal(t, t_ref)


def test_direct_uses_the_phase_of_the_medium_that_scatters():
    # An HG slab alone, then with an empty second volume further along the same ray: same image.
    def scene_with(extra_volume):
        data = {
            "lvox_scene": 1, "film": {"width": 5, "height": 5},
            "camera": {"position": [-2000, 0, 0], "look_at": [0, 0, 0], "fov_y": 0.05},
            "lights": [{"type": "directional", "direction": [-1, -0.2, 0], "intensity": 5.0}],
            "volumes": [{
                "source": {"kind": "generator", "name": "homogeneous_box", "params": {"size": [16, 16, 16], "spacing": [2, 2, 2]}},
                "transfer_function": {"opacity": [[-1000, 1], [1000, 1]], "color": [[0, 0.6, 0.6, 0.6]], "density_scale": 0.02},
                "phase_g": 0.7}],
        }
        if extra_volume:
            data["volumes"].append({
                "source": {"kind": "generator", "name": "homogeneous_box", "params": {"size": [4, 4, 4], "hu": -1000}},
                "transform": {"translate": [500, 0, 0]}, "transfer_function": "bone"})
        return lvox.Scene.from_dict(data)

    alone = lvox.render(scene_with(False), spp=64, seed=1).image.mean()
    both = lvox.render(scene_with(True), spp=64, seed=1).image.mean()
    assert both == pytest.approx(alone, rel=0.03)


def test_coarse_march_steps_stay_unbiased_in_a_homogeneous_medium():
    # sigma_t * step = 1 (one mean free path per step): the lit point is drawn within each step, so
    # even coarse steps are exact for constant sigma_t.
    import math

    data = {
        "lvox_scene": 1, "film": {"width": 5, "height": 5},
        "camera": {"position": [-2000, 0, 0], "look_at": [0, 0, 0], "fov_y": 0.05},
        "lights": [{"type": "directional", "direction": [0, -1, 0], "intensity": 5.0}],
        "volumes": [{
            "source": {"kind": "generator", "name": "homogeneous_box", "params": {"size": [16, 16, 16], "spacing": [2, 2, 2]}},
            "transfer_function": {"opacity": [[-1000, 1], [1000, 1]], "color": [[0, 0.6, 0.6, 0.6]], "density_scale": 0.25}}],
    }
    s = 0.25
    expected = 0.6 / (4 * math.pi) * 5.0 * math.exp(-s * 16) * (1 - math.exp(-s * 32))
    # Shadow rays play Russian roulette once nearly dark (unbiased, noisier): enough samples for 2%.
    r = lvox.render(lvox.Scene.from_dict(data), spp=2048, step_size=2.0, shadow_step_size=0.1)
    assert r.image.mean() == pytest.approx(expected, rel=0.02)


def test_a_render_thread_alive_at_interpreter_exit_does_not_abort_the_process():
    code = textwrap.dedent("""
        import threading, time
        import lvox
        from lvox.demo import demo_scene
        scene = demo_scene()
        t = threading.Thread(target=lambda: lvox.render(scene, "mc", spp=100000, width=64, height=48), daemon=True)
        t.start()
        time.sleep(1.0)
        print("exiting")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "exiting" in out.stdout and "terminate" not in out.stderr


def test_daemon_threads_calling_the_core_in_a_loop_do_not_abort_interpreter_exit():
    # Renders and scene builds started and finished over and over: at exit one of them is usually inside
    # a call that let the interpreter lock go, or about to start one (pybind11's own guard made that abort).
    code = textwrap.dedent("""
        import threading, time
        import numpy as np
        import lvox
        from lvox import _core
        from lvox.demo import demo_scene
        scene = demo_scene()
        def renders():
            while True:
                try:
                    lvox.render(scene, "direct", spp=1, width=16, height=12)
                except lvox.errors.LvoxError:
                    pass
        def builds():
            while True:
                s = _core.Scene()
                s.add_medium(np.zeros((48, 48, 48), np.int16),
                             _core.TransferFunction(np.array([[-1000, 1.0], [1000, 1.0]], np.float32),
                                                    np.array([[0, 0.5, 0.5, 0.5]], np.float32), 0.1), np.eye(4))
                s.build()
        for target in (renders, renders, builds):
            threading.Thread(target=target, daemon=True).start()
        time.sleep(0.7)
        print("exiting")
    """)
    for _ in range(3):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        assert "exiting" in out.stdout and "terminate" not in out.stderr
