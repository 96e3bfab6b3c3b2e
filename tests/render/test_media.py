"""Media: ray/volume stepping, empty-space skipping and transmittance against exp(-sigma_t d)."""

from __future__ import annotations

import numpy as np
import pytest

from lvox import _core

from conftest import homogeneous_medium_scene


def _chord(lo, hi, p0, p1):
    """Length of the segment p0-p1 inside the box [lo, hi] (slab method, numpy)."""
    d = p1 - p0
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - p0) / d
        t1 = (hi - p0) / d
    tn = np.nanmax(np.where(np.isnan(np.minimum(t0, t1)), -np.inf, np.minimum(t0, t1)), axis=1)
    tf = np.nanmin(np.where(np.isnan(np.maximum(t0, t1)), np.inf, np.maximum(t0, t1)), axis=1)
    tn, tf = np.clip(tn, 0, 1), np.clip(tf, 0, 1)
    return np.maximum(tf - tn, 0) * np.linalg.norm(d, axis=1)


@pytest.mark.parametrize("jitter", [0.0, 0.37, 0.999])
def test_homogeneous_box_transmittance_is_exp_minus_sigma_t_d(rng, jitter):
    sigma_t = 0.05
    scene, m = homogeneous_medium_scene(sigma_t=sigma_t, size=(16, 12, 10), spacing=(2.0, 3.0, 1.5))
    scene.build()
    lo = m[:3, :3] @ [-0.5, -0.5, -0.5] + m[:3, 3]
    hi = m[:3, :3] @ [15.5, 11.5, 9.5] + m[:3, 3]
    p0 = rng.uniform(-40, 40, size=(3000, 3)).astype(np.float32)
    p1 = rng.uniform(-40, 40, size=(3000, 3)).astype(np.float32)
    tr = scene.transmittance(p0, p1, step=1.0, jitter=jitter)
    d = _chord(lo, hi, p0.astype(float), p1.astype(float))
    assert (d > 0).sum() > 500 and (d == 0).sum() > 100
    assert tr.shape == (3000, 3)
    np.testing.assert_allclose(tr, np.exp(-sigma_t * d)[:, None].repeat(3, axis=1), rtol=2e-4, atol=2e-6)


def test_extinction_color_gives_per_channel_transmittance(rng):
    sigma_t, tint = 0.05, (1.0, 0.5, 0.1)
    scene, m = homogeneous_medium_scene(sigma_t=sigma_t, size=(16, 16, 16), spacing=(2.0, 2.0, 2.0),
                                        extinction_color=tint)
    scene.build()
    p0 = np.array([[-40.0, 0.0, 0.0]], np.float32)
    p1 = np.array([[40.0, 0.0, 0.0]], np.float32)
    tr = scene.transmittance(p0, p1)
    np.testing.assert_allclose(tr[0], np.exp(-sigma_t * np.array(tint) * 32.0), rtol=2e-4)
    assert scene.medium_majorant(0).max() == pytest.approx(sigma_t)  # the bound covers the densest channel


def test_transmittance_in_a_rotated_anisotropic_volume(rng):
    # The same box placed by a rotation and anisotropic spacing: the chord is measured in world units.
    sigma_t = 0.02
    a = np.deg2rad(30)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = rot @ np.diag([0.5, 0.5, 5.0])
    m[:3, 3] = [10, -4, 2]
    scene, _ = homogeneous_medium_scene(sigma_t=sigma_t, size=(40, 40, 4), world_from_voxel=m)
    scene.build()
    voxel_from_world = np.linalg.inv(m)
    p0 = rng.uniform(-40, 40, size=(2000, 3))
    p1 = rng.uniform(-40, 40, size=(2000, 3))
    tr = scene.transmittance(p0.astype(np.float32), p1.astype(np.float32), step=1.0)[:, 0]
    # Chord in voxel space, scaled back to world length (the map is linear along a segment).
    v0 = p0 @ voxel_from_world[:3, :3].T + voxel_from_world[:3, 3]
    v1 = p1 @ voxel_from_world[:3, :3].T + voxel_from_world[:3, 3]
    frac = _chord(np.array([-0.5] * 3), np.array([39.5, 39.5, 3.5]), v0, v1) / np.linalg.norm(v1 - v0, axis=1)
    d = frac * np.linalg.norm(p1 - p0, axis=1)
    assert (d > 0).sum() > 300
    np.testing.assert_allclose(tr, np.exp(-sigma_t * d), rtol=5e-4, atol=2e-6)


def _numpy_trilinear(hu, p):
    nz, ny, nx = hu.shape
    x, y, z = (np.clip(p[:, i], 0, n - 1) for i, n in enumerate((nx, ny, nz)))
    i0, j0, k0 = (np.minimum(np.floor(c).astype(int), n - 1) for c, n in ((x, nx), (y, ny), (z, nz)))
    i1, j1, k1 = np.minimum(i0 + 1, nx - 1), np.minimum(j0 + 1, ny - 1), np.minimum(k0 + 1, nz - 1)
    fx, fy, fz = x - i0, y - j0, z - k0
    c = lambda k, j, i: hu[k, j, i].astype(float)  # noqa: E731
    c00 = c(k0, j0, i0) * (1 - fx) + c(k0, j0, i1) * fx
    c10 = c(k0, j1, i0) * (1 - fx) + c(k0, j1, i1) * fx
    c01 = c(k1, j0, i0) * (1 - fx) + c(k1, j0, i1) * fx
    c11 = c(k1, j1, i0) * (1 - fx) + c(k1, j1, i1) * fx
    return (c00 * (1 - fy) + c10 * fy) * (1 - fz) + (c01 * (1 - fy) + c11 * fy) * fz


def test_heterogeneous_transmittance_matches_numpy_quadrature(rng):
    # A sparse volume: empty (opacity 0) except two dense blocks, so empty-space skipping matters.
    hu = np.full((32, 32, 32), -1000, np.int16)
    hu[4:12, 6:14, 8:20] = 600
    hu[20:28, 18:30, 10:14] = 1500
    opacity = np.array([[-1000, 0], [0, 0], [2000, 1.0]], np.float32)
    tf = _core.TransferFunction(opacity, np.array([[0, 1, 1, 1]], np.float32), 0.2)
    scene = _core.Scene()
    scene.add_medium(hu, tf, np.eye(4))
    scene.build()
    p0 = rng.uniform(-5, 36, size=(300, 3))
    p1 = rng.uniform(-5, 36, size=(300, 3))
    tr = scene.transmittance(p0.astype(np.float32), p1.astype(np.float32), step=0.05, jitter=0.5)[:, 1]
    # Reference: fine midpoint quadrature of sigma_t(trilinear HU) along each segment, in numpy.
    n = 4000
    ts = (np.arange(n) + 0.5) / n
    sigma_ref = np.interp(np.arange(-1000, 2001), opacity[:, 0], opacity[:, 1]) * 0.2
    expected = []
    for a, b in zip(p0, p1):
        pts = a + (b - a) * ts[:, None]
        inside = np.all((pts >= -0.5) & (pts <= 31.5), axis=1)
        h = _numpy_trilinear(hu, pts)
        s = np.interp(h, np.arange(-1000, 2001), sigma_ref) * inside
        expected.append(np.exp(-s.sum() * np.linalg.norm(b - a) / n))
    expected = np.array(expected)
    assert (expected < 0.9).sum() > 30
    np.testing.assert_allclose(tr, expected, atol=3e-3)


def test_active_segments_skip_empty_space():
    hu = np.full((32, 32, 32), -1000, np.int16)
    hu[12:20, 12:20, 12:20] = 1000
    tf = _core.TransferFunction(np.array([[-1000, 0], [0, 0], [1000, 1]], np.float32),
                                np.array([[0, 1, 1, 1]], np.float32), 1.0)
    scene = _core.Scene()
    scene.add_medium(hu, tf, np.eye(4))
    scene.build()
    segs = scene.active_segments([-10.0, 15.5, 15.5], [1.0, 0.0, 0.0])
    assert len(segs) == 1
    t0, t1 = segs[0]
    # Dense voxels 12..19 span x in [11.5, 19.5]; blocks of 8 voxels with one voxel of border
    # widen that to whole blocks [7.5, 23.5]: never less than the dense part, never the whole box.
    assert t0 <= 10 + 11.5 and t1 >= 10 + 19.5
    assert t0 >= 10 + 7.5 - 1e-3 and t1 <= 10 + 23.5 + 1e-3
    assert scene.active_segments([-10.0, 2.0, 2.0], [1.0, 0.0, 0.0]) == []
    majorant = scene.medium_majorant(0)
    assert majorant.shape == (4, 4, 4)
    assert (majorant == 0).sum() >= 64 - 27  # only blocks touching the dense cube are non-empty
    stats = scene.stats
    assert stats["majorant_empty_blocks"] == (majorant == 0).sum()


def test_bad_medium_input_is_rejected():
    tf = _core.TransferFunction(np.array([[0, 1]], np.float32), np.array([[0, 1, 1, 1]], np.float32), 1.0)
    scene = _core.Scene()
    with pytest.raises(ValueError, match="singular"):
        scene.add_medium(np.zeros((2, 2, 2), np.int16), tf, np.diag([1.0, 0.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="int16 or float32"):
        scene.add_medium(np.zeros((2, 2, 2), np.float64), tf, np.eye(4))
    with pytest.raises(ValueError, match="3D"):
        scene.add_medium(np.zeros((2, 2), np.int16), tf, np.eye(4))
    with pytest.raises(ValueError, match="affine"):
        bad = np.eye(4)
        bad[3, 0] = 1
        scene.add_medium(np.zeros((2, 2, 2), np.int16), tf, bad)
