"""`pcb` and `pcbex`: the point cloud (surfels, lvoxels, one octree), its gather, and agreement with `mc`."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lvox
from lvox import _core

from conftest import homogeneous_medium_scene

#: The lvoxel sampler's own rule: these tests' films are a few pixels wide, where the default footprint
#: (no lvoxel finer than 2 pixels) would leave a handful of lvoxels; they check the sampler, not the film.
NO_FOOTPRINT = {"lvoxel_footprint": 0.0}


def _quad(scene, corner, u, v, albedo=(0.8, 0.8, 0.8), emission=(0, 0, 0)):
    c = np.array(corner, np.float32)
    u = np.array(u, np.float32)
    v = np.array(v, np.float32)
    pts = np.array([c, c + u, c + u + v, c + v], np.float32)
    mat = scene.add_material(list(albedo), list(emission))
    scene.add_mesh(pts, np.array([[0, 1, 2], [0, 2, 3]], np.int32), mat, np.eye(4))


def _rel_mse(a, ref):
    # Clipped at 1: the light's own pixels (edge coverage is pure noise there) must not dominate.
    a, ref = np.minimum(a, 1.0), np.minimum(ref, 1.0)
    return float((((a - ref) ** 2) / (ref**2 + 1e-2)).mean())


# ----------------------------------------------------------------------------- lvoxels

def test_a_slab_of_lvoxels_transmits_exp_minus_sigma_t_d(rng):
    sigma_t = 0.05
    scene, _ = homogeneous_medium_scene(sigma_t=sigma_t, size=(16, 16, 16), spacing=(2.0, 2.0, 2.0))
    scene.set_camera([0, 0, 200], [0, 0, 0], [0, 1, 0], 30)
    scene.build()
    cloud = _core.PointCloud(scene, "pcbex", NO_FOOTPRINT, 8, 8, seed=1)
    assert cloud.stats["lvoxels"] > 0 and cloud.stats["surfels"] == 0
    # The medium fills [-16, 16]^3; rays from outside cross it along oblique chords of known length.
    n = 200
    y, z = rng.uniform(-8, 8, n), rng.uniform(-8, 8, n)
    d = np.stack([np.ones(n), rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n)], 1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.stack([np.full(n, -40.0), y, z], 1)
    out = cloud.cast(o, d)
    # Exact chord through the box along each ray.
    inv = 1.0 / d
    t0 = np.max(np.minimum((-16 - o) * inv, (16 - o) * inv), axis=1)
    t1 = np.min(np.maximum((-16 - o) * inv, (16 - o) * inv), axis=1)
    chord = np.clip(t1 - t0, 0, None)
    expected = np.exp(-sigma_t * chord)
    assert chord.min() > 20
    np.testing.assert_allclose(out["transmittance"][:, 0], expected, rtol=1e-4, atol=1e-5)
    assert np.isinf(out["t_surface"]).all()


def test_a_homogeneous_sphere_transmits_by_the_analytic_chord():
    # A ball of radius R (voxels of 1 mm) with constant sigma_t inside: T(b) = exp(-2 sigma sqrt(R^2 - b^2)).
    n, R, sigma = 48, 18.0, 0.08
    g = np.arange(n) - (n - 1) / 2
    zz, yy, xx = np.meshgrid(g, g, g, indexing="ij")
    hu = np.where(np.sqrt(xx**2 + yy**2 + zz**2) <= R, 1000, -1000).astype(np.int16)
    tf = _core.TransferFunction(np.array([[-1000, 0.0], [-1, 0.0], [0, 1.0], [1000, 1.0]], np.float32),
                                np.array([[0, 0.8, 0.8, 0.8]], np.float32), sigma)
    w = np.eye(4)
    w[:3, 3] = -(n - 1) / 2
    scene = _core.Scene()
    scene.add_medium(hu, tf, w)
    scene.set_camera([0, 0, 200], [0, 0, 0], [0, 1, 0], 30)
    scene.build()
    cloud = _core.PointCloud(scene, "pcbex", {**NO_FOOTPRINT, "lvoxel_split": 0.05}, 8, 8, seed=2)
    b = np.linspace(0, 16, 17) + 0.37  # off the lvoxel faces (a ray along a face sees one side's mean)
    o = np.stack([np.full_like(b, -60.0), b, np.zeros_like(b)], 1)
    d = np.tile([1.0, 0.0, 0.0], (len(b), 1))
    out = cloud.cast(o, d)
    expected = np.exp(-2 * sigma * np.sqrt(R**2 - b**2))
    # The voxelised ball's boundary is blurred over about a voxel by trilinear lookup: compare the
    # optical depth to within one voxel of chord, and against the medium's own ray-marched transmittance.
    tau = -np.log(out["transmittance"][:, 0])
    np.testing.assert_allclose(tau, -np.log(expected), atol=sigma * 2.5)
    marched = scene.transmittance(o.astype(np.float32), (o + d * 120).astype(np.float32), step=0.05)[:, 0]
    np.testing.assert_allclose(out["transmittance"][:, 0], marched, atol=0.02)


def test_an_opaque_surfel_ends_the_ray_and_nothing_behind_it_counts():
    scene = _core.Scene()
    _quad(scene, [-50, -50, 0], [100, 0, 0], [0, 100, 0], albedo=(0.5, 0.5, 0.5))  # the wall, facing +z
    _quad(scene, [-50, -50, -40], [100, 0, 0], [0, 100, 0], albedo=(0.9, 0.1, 0.1))  # a red wall behind
    scene.add_point_light([0, 0, 100], [1e5] * 3)
    scene.set_camera([0, 0, 200], [0, 0, 0], [0, 1, 0], 30)
    scene.build()
    cloud = _core.PointCloud(scene, "pcb", {"surfel_radius": 2.0}, 16, 16, seed=3)
    s = cloud.surfels()
    front = s["radiance_front"][np.abs(s["position"][:, 2]) < 1e-3]
    o = np.array([[x, y, 50.0] for x in (-20, 0, 20) for y in (-20, 0, 20)], np.float32)
    d = np.tile([0.0, 0.0, -1.0], (len(o), 1))
    out = cloud.cast(o, d)
    np.testing.assert_allclose(out["t_surface"], 50.0, atol=1e-3)
    assert (out["transmittance"] == 0).all()
    # What the ray returns is the wall's own surfel radiance: grey (no red from behind).
    L = out["radiance"]
    assert np.allclose(L[:, 0], L[:, 1]) and np.allclose(L[:, 1], L[:, 2])
    assert front[:, 0].min() <= L[:, 0].min() and L[:, 0].max() <= front[:, 0].max()


def test_an_empty_transfer_function_gives_the_image_without_the_volume():
    from lvox.demo import demo_scene

    base = demo_scene()
    base.film.width, base.film.height = 24, 18
    settings = {"gather_samples": 16, "surfel_radius": 12.0}
    with_volume = base.model_copy(deep=True)
    tf = with_volume.volumes[0].transfer_function
    if isinstance(tf, str):
        tf = lvox.transfer.preset(tf)
    with_volume.volumes[0].transfer_function = lvox.TransferFunction(
        opacity=[(-2000.0, 0.0), (4000.0, 0.0)], color=tf.color, density_scale=tf.density_scale)
    without = base.model_copy(deep=True)
    without.volumes = []
    a = lvox.render(with_volume, "pcbex", seed=5, **settings)
    b = lvox.render(without, "pcbex", seed=5, **settings)
    assert a.stats["point_cloud"]["lvoxels"] == 0
    np.testing.assert_array_equal(a.image, b.image)


def test_lvoxels_adapt_to_the_medium_and_skip_empty_space():
    # A faint homogeneous block beside a thin dense shell, in a box that is mostly empty.
    n = 64
    hu = np.full((n, n, n), -1000, np.int16)
    hu[8:40, 8:40, 8:40] = 100           # faint, homogeneous: few large lvoxels
    hu[44:46, 8:56, 8:56] = 1500          # a 2-voxel dense plate: the finest lvoxels
    tf = _core.TransferFunction(np.array([[-1000, 0.0], [0, 0.0], [100, 0.02], [1500, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), 2.0)
    scene = _core.Scene()
    scene.add_medium(hu, tf, np.eye(4))
    scene.set_camera([32, 32, 300], [32, 32, 32], [0, 1, 0], 30)
    scene.build()
    cloud = _core.PointCloud(scene, "pcbex", {**NO_FOOTPRINT, "lvoxel_size": 8, "lvoxel_min_size": 1}, 8, 8, seed=4)
    lv = cloud.lvoxels()
    size = 2 * lv["half_size"]
    c = lv["center"]
    in_block = (c[:, 2] < 40) & (c[:, 0] < 40) & (c[:, 1] < 40)
    in_plate = (c[:, 2] > 43) & (c[:, 2] < 47)
    assert in_block.any() and in_plate.any()
    assert size[in_block].max() >= 8.0       # large inside the homogeneous block
    assert in_block.sum() < 32**3 / 10         # few of them: only its boundary is refined
    assert size[in_plate].min() <= 1.01       # finest at the dense plate
    # The plate stops light like the voxels do: no leak through its lvoxels.
    o = np.array([[x, y, 70.0] for x in (20.0, 30.0) for y in (20.0, 30.0)], np.float32)
    out = cloud.cast(o, np.tile([0.0, 0.0, -1.0], (4, 1)))
    marched = scene.transmittance(o, o - np.array([0, 0, 90.0], np.float32), step=0.01)  # plate and block
    tau_cloud, tau_marched = -np.log(out["transmittance"]), -np.log(marched)
    assert tau_marched.min() > 3.0
    np.testing.assert_allclose(tau_cloud, tau_marched, rtol=0.1)
    # Nothing where the transfer function is empty; far fewer lvoxels than occupied voxels.
    occupied = cloud.stats["occupied_voxels"]
    assert not ((c[:, 0] > 58) & (c[:, 1] > 58) & (c[:, 2] > 58)).any()
    assert len(size) < occupied / 2  # the thin plate needs its voxels; the block needs few


def _block_scene(sigma: float, spacing=(1.0, 1.0, 1.0), n=16, noisy=False):
    """A block of n^3 voxels of the given spacing filling its grid: homogeneous at extinction ``sigma``,
    or (``noisy``) with extinction drawn per voxel from (0.5, 1] x sigma."""
    hu = np.full((n, n, n), 1000, np.int16)
    if noisy:
        hu = np.random.default_rng(5).integers(501, 1001, (n, n, n)).astype(np.int16)
    tf = _core.TransferFunction(np.array([[-1000, 0.0], [0, 0.0], [1000, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), sigma)
    scene = _core.Scene()
    scene.add_medium(hu, tf, np.diag([*spacing, 1.0]))
    scene.set_camera([8, 8, 300], [8, 8, 8], [0, 1, 0], 30)
    scene.add_point_light([8, 80, 8], [1e4] * 3)
    scene.build()
    return scene


def test_a_thick_lvoxel_caches_the_mean_light_of_its_volume_not_its_centres():
    # One lvoxel over a homogeneous block 4 optical depths thick, lit from above by a directional light:
    # its light falls off e-fold every 4 voxels, so the centre's light (e^-2) is far under the box's mean
    # ((1 - e^-4) / 4); the cached light is the extinction-weighted mean of its octants' centres' light.
    n, sigma, irradiance = 16, 0.25, 2.0
    hu = np.full((n, n, n), 1000, np.int16)
    tf = _core.TransferFunction(np.array([[-1000, 0.0], [0, 0.0], [1000, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), sigma)
    scene = _core.Scene()
    scene.add_medium(hu, tf, np.eye(4))
    scene.add_directional_light([0.0, -1.0, 0.0], [irradiance] * 3)
    scene.set_camera([8, 8, 300], [8, 8, 8], [0, 1, 0], 30)
    scene.build()
    settings = {**NO_FOOTPRINT, "lvoxel_size": 16.0, "lvoxel_min_size": 16.0, "lvoxel_adaptive": False}
    lv = _core.PointCloud(scene, "pcbex", settings, 8, 8, seed=1).lvoxels()
    k = int(np.argmax(lv["half_size"].reshape(-1)))
    centre, half = lv["center"][k], float(lv["half_size"].reshape(-1)[k])
    assert 2 * half * lv["sigma_t"][k, 0] > 3.0  # optically thick
    # The light at points of the box: the irradiance through the medium above them, times the
    # isotropic phase function.
    u = (np.arange(8) + 0.5) / 8 * 2 - 1
    grid = np.stack(np.meshgrid(u, u, u, indexing="ij"), -1).reshape(-1, 3) * half + centre
    inside = np.all((grid > -0.5) & (grid < n - 0.5), axis=1)
    pts = grid[inside].astype(np.float32)
    tr = scene.transmittance(pts, pts + np.float32([0, 60, 0]), step=0.05)[:, 0]
    light = irradiance / (4 * np.pi) * tr
    c = centre.astype(np.float32)[None]
    at_centre = irradiance / (4 * np.pi) * scene.transmittance(c, c + np.float32([0, 60, 0]), step=0.05)[0, 0]
    mean = light.mean()
    cached = float(lv["light"][k, 0])
    assert at_centre < 0.7 * mean  # the test is one the centre would fail
    assert abs(cached - mean) < 0.4 * abs(at_centre - mean), (cached, mean, at_centre)


def test_lvoxel_sizes_count_voxels_by_volume_on_anisotropic_scans():
    # Voxels of 1 x 1 x 4: an lvoxel of size 1 holds one voxel's volume (a cube of edge 4^(1/3)), not a
    # cube of the shortest edge (which made four lvoxels per voxel).
    fixed = {**NO_FOOTPRINT, "lvoxel_size": 1.0, "lvoxel_min_size": 1.0, "lvoxel_adaptive": False}
    iso = _core.PointCloud(_block_scene(0.01), "pcbex", fixed, 8, 8, seed=1).stats["lvoxels"]
    aniso = _core.PointCloud(_block_scene(0.01, (1.0, 1.0, 4.0)), "pcbex", fixed, 8, 8, seed=1).stats["lvoxels"]
    voxels = 16**3
    assert iso == pytest.approx(voxels, rel=0.15)
    assert voxels <= aniso < 1.3 * voxels, aniso


def test_optically_thin_cells_share_one_indirect_gather_and_thick_ones_do_not():
    # Noisy blocks and a tiny split threshold: every top cell (4 voxels) splits to single voxels. Where a
    # whole top cell is optically thin its lvoxels share one gather; in the dense block each has its own
    # (dense, not buried: at sigma_t 0.6 to 1.2 per voxel no margin of 4 voxels reaches optical depth 4).
    fine = {**NO_FOOTPRINT, "lvoxel_size": 4.0, "lvoxel_min_size": 1.0, "lvoxel_split": 1e-6}
    one = _core.PointCloud(_block_scene(0.02, noisy=True), "pcbex", {**fine, "lvoxel_size": 1.0}, 8, 8, seed=1).stats
    assert one["lvoxel_indirect_gathers"] == one["lvoxels"]  # top cells of one voxel: nothing to share
    shared = _core.PointCloud(_block_scene(0.02, noisy=True), "pcbex", fine, 8, 8, seed=1).stats
    dense = _core.PointCloud(_block_scene(1.2, noisy=True), "pcbex", fine, 8, 8, seed=1).stats
    assert dense["lvoxels_buried"] == 0
    assert shared["lvoxels"] == dense["lvoxels"] == 16**3
    assert shared["lvoxel_indirect_gathers"] == 16**3 / 64
    assert dense["lvoxel_indirect_gathers"] == dense["lvoxels"]


def test_a_dense_block_keeps_its_buried_core_whole_and_looks_the_same():
    # A dense block (sigma_t 2.5 per voxel) in faint medium (0.25), splits forced: the adaptive sampler
    # would make every voxel an lvoxel, but the block's core, behind 2 voxels (optical depth 5) of it on
    # every side, stays in whole top cells; its skin, lit and seen, stays in 1-voxel lvoxels (burying by
    # an optical depth as low as 0.5 fails here: the faint medium then buries the skin too). What the
    # camera sees with the lvoxels' cached light equals the fixed grid of 1-voxel lvoxels (nothing buried).
    n = 32
    hu = np.full((n, n, n), 100, np.int16)
    hu[4:28, 4:28, 4:28] = 1000
    tf = _core.TransferFunction(np.array([[0, 0.0], [1000, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), 2.5)
    scene = _core.Scene()
    scene.add_medium(hu, tf, np.eye(4))
    scene.set_camera([16, 60, 70], [16, 16, 16], [0, 1, 0], 40)
    scene.add_point_light([16, 100, 10], [2e4] * 3)
    scene.build()
    forced = {**NO_FOOTPRINT, "lvoxel_size": 4.0, "lvoxel_min_size": 1.0, "lvoxel_split": 1e-6, "volume_direct": "cache"}
    cloud = _core.PointCloud(scene, "pcbex", forced, 8, 8, seed=1).stats
    # The 4 x 4 x 4 inner top cells of the block stay whole, one lvoxel for 64.
    assert cloud["lvoxels_buried"] == 4**3
    assert cloud["lvoxels"] == n**3 - 63 * cloud["lvoxels_buried"]
    lv = _core.PointCloud(scene, "pcbex", forced, 8, 8, seed=1).lvoxels()
    centre, half = np.asarray(lv["center"]), np.asarray(lv["half_size"]).ravel()
    # Voxel i spans [i - 0.5, i + 0.5]: the block is [3.5, 27.5]^3; its skin the first 2 voxels inside.
    depth = np.min(np.minimum(centre - 3.5, 27.5 - centre), axis=1)
    skin = (depth > 0) & (depth - half < 2.0)
    assert skin.sum() > 1000 and np.all(half[skin] == 0.5)
    fixed = {**NO_FOOTPRINT, "lvoxel_size": 1.0, "lvoxel_min_size": 1.0, "lvoxel_adaptive": False, "volume_direct": "cache"}
    every = _core.PointCloud(scene, "pcbex", fixed, 8, 8, seed=1).stats
    assert every["lvoxels"] == n**3 and every["lvoxels_buried"] == 0
    a = _core.render(scene, "pcbex", {**forced, "spp": 16}, 48, 48, seed=3, threads=2)["image"][..., :3]
    b = _core.render(scene, "pcbex", {**fixed, "spp": 16}, 48, 48, seed=3, threads=2)["image"][..., :3]
    lit = b.mean(-1) > 0.05 * b.mean(-1).max()
    assert lit.sum() > 200
    assert a[lit].mean() == pytest.approx(b[lit].mean(), rel=0.03)
    assert np.abs(a - b)[lit].mean() < 0.05 * b[lit].mean()


# ----------------------------------------------------------------------------- leaks

@pytest.mark.parametrize("angle", [90.0, 15.0])
def test_a_crease_lit_from_outside_stays_dark_inside(angle):
    # Two planes hinged along the z axis, the light below the first (outside the wedge). The first
    # runs a little past the hinge, so that no shadow ray slips through the seam itself.
    scene = _core.Scene()
    L = 200.0
    _quad(scene, [-5, 0, -L / 2], [0, 0, L], [L + 5, 0, 0])  # y = 0, x in [-5, L]
    a = math.radians(angle)
    _quad(scene, [0, 0, -L / 2], [L * math.cos(a), L * math.sin(a), 0], [0, 0, L])
    scene.add_point_light([L / 2, -150, 0], [5e6] * 3)
    # Look into the wedge along its bisector, from inside it.
    b = a / 2
    eye = [0.9 * L * math.cos(b), 0.9 * L * math.sin(b), 0]
    scene.set_camera(eye, [0, 0, 0], [0, 0, 1], 20)
    scene.build()
    mc = _core.render(scene, "mc", {"spp": 256, "max_depth": 2, "pass_spp": 64}, 24, 16, seed=1, threads=2)
    # Inside the wedge no light path of two bounces exists, except through the seam itself, where a
    # shadow ray's origin offset crosses the other plane (shared by every integrator): a few samples.
    assert mc["image"].mean() < 0.01
    for name in ("pcb", "pcbex"):
        out = _core.render(scene, name, {"spp": 16, "gather_samples": 32, "surfel_radius": 3.0}, 24, 16, seed=1,
                           threads=2)
        img = out["image"]
        assert np.isfinite(img).all()
        # Any leak of the lit outer faces through the cloud would add light all along the crease.
        sigma = math.sqrt(mc["variance"].sum() + out["variance"].sum()) / img.size
        assert img.mean() <= mc["image"].mean() + 5 * sigma + 1e-4, (name, img.mean(), mc["image"].mean(), sigma)
        assert np.median(img) == 0.0


@pytest.mark.parametrize("angle", [90.0, 45.0])
def test_a_wall_through_a_floor_lit_from_below_leaks_nothing_above(angle):
    # The wall crosses the floor: its discs just below the floor are lit and reach above it. Seen from
    # above, nothing may be lit (the gather must not take their light for the wall's upper part).
    scene = _core.Scene()
    L = 200.0
    _quad(scene, [-L, 0, -L / 2], [0, 0, L], [2 * L, 0, 0])  # the floor y = 0
    a = math.radians(angle)
    _quad(scene, [-L * math.cos(a), -L * math.sin(a), -L / 2], [2 * L * math.cos(a), 2 * L * math.sin(a), 0],
          [0, 0, L])  # the wall, through the floor along z
    scene.add_point_light([L / 2, -150, 0], [5e6] * 3)
    b = a / 2
    eye = [0.9 * L * math.cos(b), 0.9 * L * math.sin(b), 0]
    scene.set_camera(eye, [0, 0, 0], [0, 0, 1], 30)
    scene.build()
    mc = _core.render(scene, "mc", {"spp": 128, "max_depth": 2, "pass_spp": 64}, 24, 16, seed=1, threads=2)
    assert mc["image"].mean() < 0.01
    for name in ("pcb", "pcbex"):
        out = _core.render(scene, name, {"spp": 4, "gather_samples": 64}, 24, 16, seed=1, threads=2)
        sigma = math.sqrt(mc["variance"].sum() + out["variance"].sum()) / out["image"].size
        assert out["image"].mean() <= mc["image"].mean() + 5 * sigma + 1e-4, (name, out["image"].mean(), sigma)


def test_a_closed_box_lit_from_outside_stays_dark_inside():
    scene = _core.Scene()
    h = 50.0
    faces = [([-h, -h, -h], [2 * h, 0, 0], [0, 2 * h, 0]), ([-h, -h, h], [2 * h, 0, 0], [0, 2 * h, 0]),
             ([-h, -h, -h], [0, 2 * h, 0], [0, 0, 2 * h]), ([h, -h, -h], [0, 2 * h, 0], [0, 0, 2 * h]),
             ([-h, -h, -h], [2 * h, 0, 0], [0, 0, 2 * h]), ([-h, h, -h], [2 * h, 0, 0], [0, 0, 2 * h])]
    for c, u, v in faces:
        _quad(scene, c, u, v)
    scene.add_point_light([0, 200, 0], [1e7] * 3)
    scene.add_point_light([150, -120, 90], [1e7] * 3)
    scene.set_camera([0, 0, 0], [1, 0.3, -1], [0, 1, 0], 100)
    scene.build()
    for name in ("pcb", "pcbex"):
        for sampler in ("uniform", "view"):
            out = _core.render(scene, name, {"gather_samples": 32, "surfel_sampler": sampler}, 16, 12, seed=2,
                               threads=2)
            assert np.isfinite(out["image"]).all()
            assert out["image"].max() == 0.0, (name, sampler, out["image"].max())


# ----------------------------------------------------------------------------- agreement with mc

def _box_room(scene, half=100.0, light="quad"):
    """An open-fronted room of white walls, a red left wall, a quad light in the ceiling (or a point
    light under it, whose direct light has no noise)."""
    h = half
    _quad(scene, [-h, -h, -h], [0, 0, 2 * h], [2 * h, 0, 0])                    # floor, facing up
    _quad(scene, [-h, h, -h], [2 * h, 0, 0], [0, 0, 2 * h])                     # ceiling, facing down
    _quad(scene, [-h, -h, -h], [2 * h, 0, 0], [0, 2 * h, 0])                    # back wall
    _quad(scene, [-h, -h, -h], [0, 2 * h, 0], [0, 0, 2 * h], albedo=(0.8, 0.1, 0.1))  # left, red
    _quad(scene, [h, -h, -h], [0, 0, 2 * h], [0, 2 * h, 0])                     # right
    if light == "quad":
        scene.add_quad_light([-25, h - 0.5, -25], [50, 0, 0], [0, 0, 50], [30, 30, 30])
    else:
        scene.add_point_light([0, 0.7 * h, 0], [6e4, 6e4, 6e4])
    scene.set_camera([0, 0, 3.2 * h], [0, 0, 0], [0, 1, 0], 40)


def test_pcb_error_against_mc_falls_as_the_cloud_and_the_gather_get_denser():
    scene = _core.Scene()
    _box_room(scene, light="point")
    scene.build()
    w, h = 24, 18
    ref = _core.render(scene, "mc", {"spp": 2048, "max_depth": 2, "pass_spp": 256}, w, h, seed=9, threads=2)["image"]
    errors = []
    for radius, gather in [(24.0, 8), (8.0, 32), (2.5, 256)]:
        img = _core.render(scene, "pcb", {"spp": 8, "light_samples": 8, "surfel_radius": radius,
                                          "gather_samples": gather, "gather_spacing": 1}, w, h, seed=3,
                           threads=2)["image"]
        errors.append(_rel_mse(img, ref))
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < 0.6 * errors[0], errors


def test_pcbex_beats_pcb_where_a_volume_casts_coloured_light_on_a_wall():
    # A dense, strongly scattering green cloud in a white room: it bleeds green onto the walls.
    scene = _core.Scene()
    _box_room(scene, light="point")
    n = 24
    hu = np.zeros((n, n, n), np.int16)
    tf = _core.TransferFunction(np.array([[-1000, 1.0], [1000, 1.0]], np.float32),
                                np.array([[0, 0.1, 0.95, 0.1]], np.float32), 0.08)
    w = np.diag([2.5, 2.5, 2.5, 1.0])
    w[:3, 3] = [-55, -97, -30]
    scene.add_medium(hu, tf, w)
    scene.build()
    wd, ht = 24, 18
    ref = _core.render(scene, "mc", {"spp": 1024, "max_depth": 2, "pass_spp": 128}, wd, ht, seed=7,
                       threads=2)["image"]
    common = {"spp": 8, "light_samples": 4, "gather_samples": 64, "surfel_radius": 5.0, "gather_spacing": 1}
    pcb = _core.render(scene, "pcb", common, wd, ht, seed=3, threads=2)["image"]
    pcbex = _core.render(scene, "pcbex", common, wd, ht, seed=3, threads=2)["image"]
    e_pcb, e_pcbex = _rel_mse(pcb, ref), _rel_mse(pcbex, ref)
    assert e_pcbex < 0.5 * e_pcb, (e_pcbex, e_pcb)
    # The green the cloud throws is there in pcbex, missing in pcb.
    green = lambda im: float((im[..., 1] - im[..., 0]).mean())  # noqa: E731
    assert abs(green(pcbex) - green(ref)) < abs(green(pcb) - green(ref))


_SHARING = {"spp": 4, "gather_samples": 64, "surfel_radius": 3.0}


def _every_and_shared(scene, w, h):
    """pcb with a gather at every pixel and shared at a 4-pixel spacing, their cloud rays (the shared
    ones counting the cache's) and their relMSE against mc."""
    ref = _core.render(scene, "mc", {"spp": 1024, "max_depth": 2, "pass_spp": 128}, w, h, seed=9, threads=2)["image"]
    every = _core.render(scene, "pcb", {**_SHARING, "gather_spacing": 1}, w, h, seed=3, threads=2)
    shared = _core.render(scene, "pcb", {**_SHARING, "gather_spacing": 4}, w, h, seed=3, threads=2)
    rays = (every["stats"]["cloud_rays"],
            shared["stats"]["cloud_rays"] + shared["stats"]["integrator"]["gather_cache_rays"])
    return every, shared, rays, (_rel_mse(every["image"], ref), _rel_mse(shared["image"], ref))


def test_shared_gathers_cost_far_fewer_rays_for_about_the_same_error():
    scene = _core.Scene()
    _box_room(scene, light="point")
    scene.build()
    w, h = 64, 48
    _, shared, (rays_every, rays_shared), (e_every, e_shared) = _every_and_shared(scene, w, h)
    assert rays_shared < rays_every / 6, (rays_shared, rays_every)
    assert e_shared < 2.0 * e_every, (e_shared, e_every)  # measured 1.5x at 1/14 of the rays
    assert shared["stats"]["integrator"]["gather_records"] == (w // 4 + 2) * (h // 4 + 2)


def test_pixels_that_no_corner_fits_share_edge_gathers_on_any_thread_count():
    # A panel floating before the back wall: along its silhouette no corner record lies on the surface
    # a pixel sees, so those pixels are gathered while the cache is built, neighbours sharing one.
    scene = _core.Scene()
    _box_room(scene, light="point")
    _quad(scene, [-30, -40, 10], [60, 0, 0], [0, 50, 0], albedo=(0.2, 0.7, 0.2))
    scene.build()
    w, h = 64, 48
    _, shared, (rays_every, rays_shared), (e_every, e_shared) = _every_and_shared(scene, w, h)
    alone = _core.render(scene, "pcb", {**_SHARING, "gather_spacing": 4}, w, h, seed=3, threads=1)
    np.testing.assert_array_equal(shared["image"], alone["image"])
    edge = shared["stats"]["integrator"]["gather_records_edge"]
    assert edge > 0
    # Left for the camera samples: those whose jittered hit fits no corner, no edge gather, no earlier sample.
    assert shared["stats"]["gather_fallbacks"] < 0.01 * shared["stats"]["samples"]
    assert rays_shared < rays_every / 6, (rays_shared, rays_every)
    assert e_shared < 2.0 * e_every, (e_shared, e_every)


def test_the_lvoxel_indirect_cache_agrees_with_gathering_at_every_step():
    scene = _core.Scene()
    _box_room(scene, light="point")
    hu = np.zeros((16, 16, 16), np.int16)
    tf = _core.TransferFunction(np.array([[-1000, 1.0], [1000, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), 0.05)
    w = np.diag([4.0, 4.0, 4.0, 1.0])
    w[:3, 3] = [-30, -60, -30]
    scene.add_medium(hu, tf, w)
    scene.build()
    common = {"spp": 4, "gather_samples": 32, "surfel_radius": 5.0, "gather_spacing": 1}
    a = _core.render(scene, "pcbex", {**common, "volume_indirect": "gather"}, 24, 18, seed=2, threads=2)["image"]
    b = _core.render(scene, "pcbex", {**common, "volume_indirect": "cache"}, 24, 18, seed=2, threads=2)["image"]
    c = _core.render(scene, "pcbex", {**common, "volume_indirect": "cache"}, 24, 18, seed=2, threads=1)["image"]
    np.testing.assert_array_equal(b, c)  # lazily filled, yet the same on any thread count
    assert _rel_mse(a, b) < 0.01 and abs(a.mean() - b.mean()) < 0.02 * a.mean()


def test_shared_lvoxel_gathers_agree_with_gathering_at_every_step():
    # A fog whose extinction varies per voxel, split to single voxels: the cached indirect light is shared
    # by the 64 lvoxels of each optically thin top cell, and the image still matches per-step gathers.
    scene = _core.Scene()
    _box_room(scene, light="point")
    hu = np.random.default_rng(3).integers(-1000, 1000, (16, 16, 16)).astype(np.int16)
    tf = _core.TransferFunction(np.array([[-1000, 0.5], [1000, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), 0.05)
    w = np.diag([4.0, 4.0, 4.0, 1.0])
    w[:3, 3] = [-30, -60, -30]
    scene.add_medium(hu, tf, w)
    scene.build()
    common = {**NO_FOOTPRINT, "spp": 4, "gather_samples": 32, "surfel_radius": 5.0, "gather_spacing": 1, "lvoxel_split": 0.05}
    stats = _core.PointCloud(scene, "pcbex", common, 24, 18, seed=2).stats
    assert stats["lvoxel_indirect_gathers"] * 32 < stats["lvoxels"]
    a = _core.render(scene, "pcbex", {**common, "volume_indirect": "gather"}, 24, 18, seed=2, threads=2)["image"]
    b = _core.render(scene, "pcbex", {**common, "volume_indirect": "cache"}, 24, 18, seed=2, threads=2)["image"]
    assert _rel_mse(a, b) < 0.01 and abs(a.mean() - b.mean()) < 0.02 * a.mean()


def test_thesis_estimator_is_available_and_differs_from_the_consistent_one():
    scene = _core.Scene()
    _box_room(scene)
    scene.build()
    base = {"gather_samples": 16, "surfel_radius": 10.0}
    a = _core.render(scene, "pcb", base, 12, 9, seed=1, threads=2)["image"]
    b = _core.render(scene, "pcb", {**base, "thesis_eq41": True, "thesis_attenuation": 1e-4}, 12, 9, seed=1,
                     threads=2)["image"]
    assert np.isfinite(b).all() and not np.allclose(a, b)


# ----------------------------------------------------------------------------- threads, stats, settings

def test_pcbex_is_deterministic_for_a_seed_on_any_thread_count():
    from lvox.demo import demo_scene

    s = demo_scene()
    s.film.width, s.film.height = 20, 15
    settings = {"gather_samples": 8, "surfel_radius": 12.0, "lvoxel_size": 8}
    one = lvox.render(s, "pcbex", threads=1, seed=4, **settings)
    lvox._core.clear_point_cloud_cache()  # the second builds its own cloud, on two threads
    two = lvox.render(s, "pcbex", threads=2, seed=4, **settings)
    np.testing.assert_array_equal(one.image, two.image)
    assert one.stats["point_cloud"] == two.stats["point_cloud"]


def test_render_stats_report_the_point_cloud_and_its_phases():
    from lvox.demo import demo_scene

    s = demo_scene()
    s.film.width, s.film.height = 16, 12
    r = lvox.render(s, "pcbex", gather_samples=8, surfel_radius=12.0)
    pc = r.stats["point_cloud"]
    assert pc["surfels"] > 0 and pc["lvoxels"] > 0 and pc["octree_nodes"] > 0
    assert pc["bytes_point_cloud"] == pc["bytes_surfels"] + pc["bytes_lvoxels"] + pc["bytes_octree"]
    assert r.stats["bytes"]["lvoxels"] == pc["bytes_lvoxels"]
    for phase in ("surfel_sampling", "lvoxel_sampling", "octree_build", "render"):
        assert r.stats["phase_seconds"][phase] >= 0
    assert r.stats["cloud_rays"] > 0
    assert 0.0 <= r.stats["cluster_share"] <= 1.0
    assert "point cloud: surfels" in r.summary()
    # Traditional PCB leaves the volume out of the cloud.
    assert lvox.render(s, "pcb", gather_samples=8, surfel_radius=12.0).stats["point_cloud"]["lvoxels"] == 0


@pytest.mark.parametrize("settings, message", [
    ({"surfel_sampler": "random"}, "surfel_sampler must be one of: uniform, view"),
    ({"volume_direct": "both"}, "volume_direct must be one of: shadow, cache"),
    ({"gather_samples": 0}, "gather_samples must be in"),
    ({"lvoxel_min_size": 8.0, "lvoxel_size": 4.0}, "lvoxel_min_size"),
    ({"lvoxel_adaptive": 1}, "lvoxel_adaptive must be true or false, got 1"),
    ({"surfel_radius": 1e300}, r"surfel_radius must be in \[0, inf\), got 1e\+300"),
])
def test_bad_pcb_settings_are_refused_naming_them(settings, message):
    from lvox.integrators import validate_settings

    with pytest.raises(lvox.errors.SettingsError, match=message):
        validate_settings("pcbex", settings)


def test_the_view_sampler_and_the_lvoxel_cache_render_the_demo():
    from lvox.demo import demo_scene

    s = demo_scene()
    s.film.width, s.film.height = 16, 12
    r = lvox.render(s, "pcbex", gather_samples=8, surfel_sampler="view", volume_direct="cache")
    assert np.isfinite(r.image).all() and r.image.mean() > 0
    assert r.stats["point_cloud"]["surfels"] > 0


def test_an_optically_thick_block_gets_its_indirect_light(tmp_path):
    # sigma_t x voxel = 50: every lvoxel is thicker than the split can make it, and the indirect light
    # it would cache at its centre is self-shadowed (the block's face came out black). Thick lvoxels
    # are gathered where the camera ray scatters instead; the face then agrees with mc.
    from lvox.bench.presets import stability

    scenes = {bs.name: bs for bs in stability(48, 36, folder=str(tmp_path)).scenes}
    dense, room = scenes["dense-medium"].build(), scenes["room"].build()
    mc = lvox.render(dense, "mc", spp=256, max_depth=2)
    front = np.squeeze(lvox.render(dense, "direct", spp=16).aovs["depth"])
    behind = np.squeeze(lvox.render(room, "direct", spp=16).aovs["depth"])
    hidden = behind - front > 50.0  # where the block hides the room; its inside, away from mixed edge pixels
    face = hidden.copy()
    face[1:-1, 1:-1] &= hidden[:-2, 1:-1] & hidden[2:, 1:-1] & hidden[1:-1, :-2] & hidden[1:-1, 2:]
    assert face.sum() > 30
    pcbex = lvox.render(dense, "pcbex")
    ratio = pcbex.image[face].mean() / mc.image[face].mean()
    assert 0.7 < ratio < 1.4, ratio


# ----------------------------------------------------------------------------- camera rays in media

def _fog_room(extinction_color=(1.0, 1.0, 1.0)):
    scene = _core.Scene()
    _box_room(scene, light="point")
    hu = np.random.default_rng(5).integers(-1000, 1000, (16, 16, 16)).astype(np.int16)
    tf = _core.TransferFunction(np.array([[-1000, 0.2], [1000, 1.0]], np.float32),
                                np.array([[-1000, 0.9, 0.7, 0.5], [1000, 0.6, 0.8, 0.9]], np.float32), 0.04,
                                extinction_color=list(extinction_color))
    w = np.diag([4.0, 4.0, 4.0, 1.0])
    w[:3, 3] = [-30, -60, -30]
    scene.add_medium(hu, tf, w)
    scene.build()
    return scene


@pytest.mark.parametrize("extinction_color", [(1.0, 1.0, 1.0), (1.0, 0.6, 0.3)])
def test_tracked_camera_rays_agree_with_the_march_and_with_mc(extinction_color):
    # One delta-tracked collision per camera sample, lit there, estimates what the march integrates:
    # in the mean over the medium's pixels the two and mc agree within their noise, per channel.
    scene = _fog_room(extinction_color)
    common = {"gather_samples": 32, "surfel_radius": 5.0, "gather_spacing": 1}
    march = _core.render(scene, "pcbex", {**common, "spp": 16}, 24, 18, seed=2, threads=2)["image"][..., :3]
    track = _core.render(scene, "pcbex", {**common, "spp": 256, "volume_estimator": "track"}, 24, 18, seed=2,
                         threads=2)["image"][..., :3]
    mc = _core.render(scene, "mc", {"spp": 1024, "max_depth": 2}, 24, 18, seed=2, threads=2)["image"][..., :3]
    direct = _core.render(scene, "direct", {"spp": 16}, 24, 18, seed=2, threads=2)
    # Every pixel sees a wall: the fog's pixels are where the fog changes what a room alone shows.
    room = _core.Scene()
    _box_room(room, light="point")
    room.build()
    bare = _core.render(room, "direct", {"spp": 16}, 24, 18, seed=2, threads=2)["image"][..., :3]
    fog = np.abs(direct["image"][..., :3] - bare).max(axis=-1) > 0.02
    assert fog.sum() > 30
    for c in range(3):
        m, t, r = march[..., c][fog].mean(), track[..., c][fog].mean(), mc[..., c][fog].mean()
        assert abs(t - m) < 0.03 * m and abs(t - r) < 0.04 * r, (c, m, t, r)


def test_a_bad_volume_estimator_is_refused_naming_the_choices():
    scene = _fog_room()
    with pytest.raises(ValueError, match="volume_estimator.*march.*track"):
        _core.render(scene, "pcbex", {"volume_estimator": "walk"}, 8, 6, seed=1)


# ----------------------------------------------------------------------------- lvoxels and the film

def _fine_block_far_away(air_slices: int = 0):
    """A 12 mm block of 0.25 mm voxels 200 mm in front of the camera; ``air_slices`` more slices of air in its
    grid on the camera's side (axis 0 is z)."""
    hu = np.full((48 + air_slices, 48, 48), -1000, np.int16)
    hu[:48] = 400
    tf = _core.TransferFunction(np.array([[-1000, 0.0], [0, 0.0], [400, 0.5], [3000, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), 2.0)
    hu[:48, :, 24:] = np.random.default_rng(1).integers(0, 3000, (48, 48, 24))  # varies: split to the finest
    scene = _core.Scene()
    w = np.diag([0.25, 0.25, 0.25, 1.0])  # 0.25 mm voxels: a 12 mm block
    w[:3, 3] = [-6, -6, -6]
    scene.add_medium(hu, tf, w)
    scene.add_point_light([0, 100, 100], [1e4, 1e4, 1e4])
    scene.set_camera([0, 0, 206], [0, 0, 0], [0, 1, 0], 30)  # 200 mm from its nearest face
    scene.build()
    return scene


def test_no_lvoxel_is_finer_than_the_films_footprint():
    scene = _fine_block_far_away()
    width, height = 64, 48
    fine = _core.PointCloud(scene, "pcbex", {"lvoxel_size": 8, "lvoxel_footprint": 0.0}, width, height, seed=1)
    coarse = _core.PointCloud(scene, "pcbex", {"lvoxel_size": 8, "lvoxel_footprint": 1.0}, width, height, seed=1)
    # One pixel as near as the orbiting camera comes to the block: its 206 mm from the look-at point (the block's
    # centre), rounded down to an eighth of an octave, less the block's corner, 2 * (197.4 - 10.4) * tan(15 deg) / 48
    # = 2.09 mm, rounded down to a half-octave: 2 mm.
    radius = 2.0 ** (math.floor(8 * math.log2(206.0)) / 8)
    pixel = 2 * (radius - 6 * math.sqrt(3)) * math.tan(math.radians(15)) / height
    edge = 2.0 ** (math.floor(2 * math.log2(pixel)) / 2)
    assert edge == pytest.approx(2.0)
    fine_edges, coarse_edges = 2 * fine.lvoxels()["half_size"], 2 * coarse.lvoxels()["half_size"]
    assert fine_edges.min() <= 0.5  # the split goes to a voxel or two without the footprint
    assert coarse_edges.min() >= edge / 1.5 - 1e-6 and coarse_edges.min() < 1.5 * edge
    assert len(coarse_edges) * 5 < len(fine_edges)
    # Both model the same medium: the same extinction in the mean.
    for cloud in (fine, coarse):
        lv = cloud.lvoxels()
        volume = (2 * lv["half_size"]) ** 3
        assert (lv["sigma_t"][:, 0] * volume).sum() / volume.sum() == pytest.approx(
            (fine.lvoxels()["sigma_t"][:, 0] * (2 * fine.lvoxels()["half_size"]) ** 3).sum() / 12**3, rel=0.05)


def test_the_footprint_is_measured_to_the_nearest_medium_not_to_the_scans_box_of_air():
    # The same block with 150 mm of air in front of it inside its grid (a CT's box around a head): the
    # box's face is 50 mm from the camera, the medium still 200 mm; the footprint (2 mm) is the medium's.
    base, padded = _fine_block_far_away(), _fine_block_far_away(air_slices=600)
    settings = {"lvoxel_size": 8, "lvoxel_footprint": 1.0}
    a = _core.PointCloud(base, "pcbex", settings, 64, 48, seed=1).lvoxels()
    b = _core.PointCloud(padded, "pcbex", settings, 64, 48, seed=1).lvoxels()
    # At the box's face one pixel would be 0.56 mm (rounded: 0.5), and the split would go to it.
    assert (2 * b["half_size"]).min() >= 2.0 / 1.5
    assert len(b["half_size"]) == len(a["half_size"])


def _block_with_a_stalk_toward(camera):
    """A 12 mm block of 0.5 mm voxels about the look-at point (the origin) and a 2 mm stalk from it 96 mm along
    +z, the camera 206 mm from the origin at ``camera``; the content random (it varies: the sampler splits all
    it may)."""
    rng = np.random.default_rng(3)
    hu = np.full((204, 24, 24), -1000, np.int16)  # z from -6 to 96 mm
    hu[:24] = rng.integers(400, 3000, (24, 24, 24))
    hu[24:, 10:14, 10:14] = rng.integers(400, 3000, (180, 4, 4))
    tf = _core.TransferFunction(np.array([[-1000, 0.0], [0, 0.0], [400, 0.5], [3000, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), 2.0)
    scene = _core.Scene()
    w = np.diag([0.5, 0.5, 0.5, 1.0])
    w[:3, 3] = [-5.75, -5.75, -5.75]
    scene.add_medium(hu, tf, w)
    scene.add_point_light([0, 100, 100], [1e4, 1e4, 1e4])
    scene.set_camera(camera, [0, 0, 0], [0, 1, 0] if camera[1] == 0 else [1, 0, 0], 30)
    scene.build()
    return scene


def test_each_box_has_its_own_footprint_so_a_scan_reaching_toward_the_camera_keeps_its_core_coarse():
    # One pixel at 206 mm (rounded down to an eighth of an octave: 197.4) less the block's farthest corner
    # (10.4 mm): 2 * 187 * tan(15 deg) / 48 = 2.09 mm, so the block's lvoxels are 2 mm. The stalk's tip
    # comes within 197.4 - 96 = 101 mm of the orbiting camera: there 1.1 mm, and lvoxels of 1 mm.
    settings = {"lvoxel_size": 2, "lvoxel_footprint": 1.0}
    cloud = _core.PointCloud(_block_with_a_stalk_toward([0.0, 0.0, 206.0]), "pcbex", settings, 64, 48, seed=1)
    lv = cloud.lvoxels()
    edge, z = 2 * lv["half_size"], lv["center"][:, 2]
    core, tip = edge[np.abs(z) < 4], edge[z > 88]
    assert len(core) > 100 and len(tip) > 20
    assert core.min() == pytest.approx(2.0) and core.max() == pytest.approx(2.0)
    assert tip.min() == pytest.approx(1.0) and tip.max() == pytest.approx(1.0)
    # A single footprint for the whole film, the nearest the medium comes, would make the core's lvoxels
    # 1 mm too; and the rule is the same from any side of the orbit: the camera above sees the same cloud.
    side = _core.PointCloud(_block_with_a_stalk_toward([0.0, 206.0, 0.0]), "pcbex", settings, 64, 48, seed=1)
    for field in ("center", "half_size", "sigma_t", "light"):
        assert np.array_equal(side.lvoxels()[field], lv[field]), field


def test_a_small_orbit_keeps_the_footprints_cloud_and_a_zoom_makes_a_new_one():
    settings = {"lvoxel_size": 8, "lvoxel_footprint": 1.0, "spp": 1, "gather_samples": 8}
    _core.clear_point_cloud_cache()
    first = _core.render(_fine_block_far_away(), "pcbex", settings, 32, 24, seed=1, threads=2)
    assert first["stats"]["integrator"]["point_cloud_reused"] == 0
    # A small orbit, a quarter turn about the look-at point (a turntable's frame), and a zoom.
    # A pan moves the look-at point, which the lvoxels' footprint is measured from: a new cloud.
    for position, look_at, reused in [([10.0, 0.0, 205.8], [0, 0, 0], 1), ([206.0, 0.0, 0.0], [0, 0, 0], 1),
                                      ([0.0, 0.0, 60.0], [0, 0, 0], 0), ([5.0, 0.0, 60.0], [5.0, 0.0, 0.0], 0)]:
        scene = _fine_block_far_away()
        scene.set_camera(position, look_at, [0, 1, 0], 30)
        scene.build()
        r = _core.render(scene, "pcbex", settings, 32, 24, seed=1, threads=2)
        assert r["stats"]["integrator"]["point_cloud_reused"] == reused, position
    _core.clear_point_cloud_cache()


def test_the_occupied_voxel_count_is_exact_on_odd_sizes_with_sparse_content():
    # Empty majorant blocks are skipped, not read: the count must still be every voxel that the
    # transfer function makes non-empty, up to the grid's last (partial) blocks and its corners.
    rng = np.random.default_rng(11)
    hu = np.full((23, 29, 37), -1000, np.int16)
    hu[rng.random(hu.shape) < 0.004] = 500
    hu[0, 0, 0] = hu[-1, -1, -1] = hu[-1, 0, -1] = 500
    tf = _core.TransferFunction(np.array([[-1000, 0.0], [99, 0.0], [100, 1.0], [3000, 1.0]], np.float32),
                                np.array([[0, 0.9, 0.9, 0.9]], np.float32), 0.5)
    scene = _core.Scene()
    scene.add_medium(hu, tf, np.eye(4))
    scene.set_camera([18, 14, 200], [18, 14, 11], [0, 1, 0], 30)
    scene.build()
    cloud = _core.PointCloud(scene, "pcbex", NO_FOOTPRINT, 16, 12, seed=1)
    assert cloud.stats["occupied_voxels"] == int((hu == 500).sum())
    # Every occupied voxel lies in some lvoxel: isolated voxels in empty blocks are not culled.
    lv = cloud.lvoxels()
    lo, hi = lv["center"] - lv["half_size"][:, None], lv["center"] + lv["half_size"][:, None]
    for k, j, i in [(0, 0, 0), (22, 28, 36), (22, 0, 36)]:
        p = np.array([i, j, k], np.float32)
        assert ((lo <= p + 1e-4) & (p - 1e-4 <= hi)).all(axis=1).any(), (i, j, k)
