"""The SAH BVH gives exactly the brute-force closest hit on random rays."""

from __future__ import annotations

import numpy as np
import pytest

from lvox import _core


def _random_rays(rng, n, lo, hi):
    origins = rng.uniform(lo, hi, size=(n, 3)).astype(np.float32)
    d = rng.normal(size=(n, 3))
    return origins, (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)


def _check_against_brute_force(vertices, faces, origins, directions, min_hits):
    bvh = _core.TriangleBVH(vertices, faces)
    t, prim = bvh.intersect(origins, directions)
    t_ref, prim_ref = bvh.intersect_brute_force(origins, directions)
    np.testing.assert_array_equal(np.isinf(t), np.isinf(t_ref))
    hit = np.isfinite(t_ref)
    assert hit.sum() >= min_hits
    np.testing.assert_array_equal(t[hit], t_ref[hit])
    # Same triangle unless two triangles are hit at exactly the same distance.
    differ = prim[hit] != prim_ref[hit]
    assert differ.sum() <= max(1, hit.sum() // 1000)
    return bvh


def test_random_triangle_soup(rng):
    centres = rng.uniform(0, 100, size=(5000, 1, 3))
    vertices = (centres + rng.normal(scale=3.0, size=(5000, 3, 3))).reshape(-1, 3).astype(np.float32)
    faces = np.arange(len(vertices), dtype=np.int32).reshape(-1, 3)
    origins, directions = _random_rays(rng, 4000, -20, 120)
    bvh = _check_against_brute_force(vertices, faces, origins, directions, min_hits=1000)
    assert bvh.node_count > 5000 // 4


def test_atrium_mesh_with_long_thin_triangles(rng):
    from datasets_synthetic import atrium

    parts = atrium(target_triangles=20000)
    vs, fs, base = [], [], 0
    for p in parts.values():
        vs.append(p["vertices"])
        fs.append(p["faces"] + base)
        base += len(p["vertices"])
    vertices, faces = np.concatenate(vs), np.concatenate(fs).astype(np.int32)
    origins, directions = _random_rays(rng, 3000, -300, 300)
    origins[:, 1] = np.abs(origins[:, 1]) + 10  # above the floor, inside the atrium
    _check_against_brute_force(vertices, faces, origins, directions, min_hits=2000)


def test_axis_parallel_rays_and_tmax():
    # Two unit squares at z = 0 and z = 5; rays straight down the z axis.
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    vertices = np.concatenate([quad, quad + [0, 0, 5]]).astype(np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], np.int32)
    bvh = _core.TriangleBVH(vertices, faces)
    origins = np.array([[0.5, 0.5, 10], [0.5, 0.5, 10], [2, 2, 10]], np.float32)
    directions = np.array([[0, 0, -1]] * 3, np.float32)
    t, prim = bvh.intersect(origins, directions)
    assert t[0] == pytest.approx(5.0) and prim[0] in (2, 3)
    assert np.isinf(t[2]) and prim[2] == -1
    t, prim = bvh.intersect(origins, directions, tmin=5.5)
    assert t[0] == pytest.approx(10.0) and prim[0] in (0, 1)
    t, _ = bvh.intersect(origins, directions, tmax=4.0)
    assert np.isinf(t[0])


def test_bad_mesh_input_is_rejected():
    with pytest.raises(ValueError, match="face index out of range"):
        _core.TriangleBVH(np.zeros((3, 3), np.float32), np.array([[0, 1, 3]], np.int32))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        _core.TriangleBVH(np.zeros((3, 2), np.float32), np.array([[0, 1, 2]], np.int32))
