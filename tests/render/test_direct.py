"""The `direct` integrator against closed-form answers on tiny scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lvox


def _scene(**fields):
    data = {"lvox_scene": 1, "film": {"width": 9, "height": 9}}
    data.update(fields)
    return lvox.Scene.from_dict(data)


FLOOR = {"name": "floor", "source": {"kind": "generator", "name": "quad", "params": {"size": [4000, 4000]}},
         "albedo": [0.5, 0.5, 0.5]}
LOOK_DOWN = {"position": [0, 1000, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "fov_y": 0.5}


def test_point_light_on_lambertian_floor():
    # L = albedo/pi * I * cos(theta) / d^2 at the point below the camera.
    light = {"type": "point", "position": [300, 400, 0], "intensity": 1.0e5}
    r = lvox.render(_scene(camera=LOOK_DOWN, meshes=[FLOOR], lights=[light]), spp=4)
    d2 = 300**2 + 400**2
    expected = 0.5 / math.pi * 1.0e5 * (400 / math.sqrt(d2)) / d2
    np.testing.assert_allclose(r.image[4, 4], expected, rtol=3e-3)
    assert r.aovs["depth"][4, 4] == pytest.approx(1000, rel=1e-4)
    np.testing.assert_allclose(r.aovs["normal"][4, 4], [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(r.aovs["albedo"][4, 4], [0.5, 0.5, 0.5], atol=1e-6)
    assert (r.aovs["alpha"] == 1).all()


def test_spot_light_inside_and_outside_its_cone():
    spot = {"type": "spot", "position": [0, 500, 0], "direction": [0, -1, 0], "cone_angle": 10, "intensity": 2.0e5}
    inside = lvox.render(_scene(camera=LOOK_DOWN, meshes=[FLOOR], lights=[spot]), spp=1).image[4, 4, 0]
    assert inside == pytest.approx(0.5 / math.pi * 2.0e5 / 500**2, rel=3e-3)
    off_axis = dict(spot, direction=[1, -1, 0])  # floor point 45 degrees off the axis: outside the cone
    assert lvox.render(_scene(camera=LOOK_DOWN, meshes=[FLOOR], lights=[off_axis]), spp=1).image.max() == 0.0


def _rect_irradiance(radiance, half_a, half_b, h):
    """Irradiance below the centre of a Lambertian rectangle, from the corner form factor."""
    def corner(a, b):
        x, y = a / h, b / h
        return (x / math.sqrt(1 + x * x) * math.atan(y / math.sqrt(1 + x * x))
                + y / math.sqrt(1 + y * y) * math.atan(x / math.sqrt(1 + y * y))) / (2 * math.pi)
    return math.pi * radiance * 4 * corner(half_a, half_b)


def test_quad_light_irradiance_matches_form_factor():
    quad = {"type": "quad", "corner": [-100, 300, -50], "edge_u": [200, 0, 0], "edge_v": [0, 0, 100],
            "intensity": 10.0}
    camera = {"position": [0, 250, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "fov_y": 0.5}
    r = lvox.render(_scene(camera=camera, meshes=[FLOOR], lights=[quad]), spp=256, light_samples=4)
    expected = 0.5 / math.pi * _rect_irradiance(10.0, 100, 50, 300)
    assert r.image[..., 0].mean() == pytest.approx(expected, rel=0.01)


def test_quad_light_is_one_sided_and_visible_to_the_camera():
    # The same quad flipped (edge_u and edge_v swapped) emits upward: the floor gets nothing.
    quad = {"type": "quad", "corner": [-100, 300, -50], "edge_u": [0, 0, 100], "edge_v": [200, 0, 0],
            "intensity": 10.0}
    camera = {"position": [0, 250, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "fov_y": 0.5}
    assert lvox.render(_scene(camera=camera, meshes=[FLOOR], lights=[quad]), spp=4).image.max() == 0.0
    # Seen from above, the upward-facing emitter shows its radiance.
    camera_above = {"position": [0, 800, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "fov_y": 0.5}
    image = lvox.render(_scene(camera=camera_above, meshes=[FLOOR], lights=[quad]), spp=4).image
    np.testing.assert_allclose(image[4, 4], 10.0, rtol=1e-6)


SLAB_SIGMA_T = 0.02
SLAB = {  # a homogeneous box 32 mm on a side, HU 0 everywhere
    "name": "slab",
    "source": {"kind": "generator", "name": "homogeneous_box", "params": {"size": [16, 16, 16], "spacing": [2, 2, 2]}},
    "transfer_function": {"opacity": [[-1000, 1], [1000, 1]], "color": [[0, 0.6, 0.6, 0.6]],
                          "density_scale": SLAB_SIGMA_T},
}


def test_shadow_ray_transmittance_through_a_homogeneous_box():
    # Directional light straight down through the box onto the floor; the camera sits between the
    # box and the floor, so only shadow rays cross the medium: L = albedo/pi * E * exp(-sigma_t * 32).
    slab = dict(SLAB, transform={"translate": [0, 200, 0]})
    camera = {"position": [0, 150, 0], "look_at": [0, 0, 0], "up": [0, 0, -1], "fov_y": 1.0}
    sun = {"type": "directional", "direction": [0, -1, 0], "intensity": 3.0}
    r = lvox.render(_scene(camera=camera, meshes=[FLOOR], volumes=[slab], lights=[sun]), spp=4)
    expected = 0.5 / math.pi * 3.0 * math.exp(-SLAB_SIGMA_T * 32)
    np.testing.assert_allclose(r.image, expected, rtol=1e-3)


def test_single_scattering_in_a_homogeneous_box():
    # Camera ray along +x through the box at its centre height; light from straight above.
    # L = albedo/(4 pi) * E * exp(-sigma_t * 16) * (1 - exp(-sigma_t * 32)), no surfaces.
    camera = {"position": [-2000, 0, 0], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov_y": 0.05}
    sun = {"type": "directional", "direction": [0, -1, 0], "intensity": 5.0}
    r = lvox.render(_scene(camera=camera, volumes=[SLAB], lights=[sun]), spp=64)
    s = SLAB_SIGMA_T
    expected = 0.6 / (4 * math.pi) * 5.0 * math.exp(-s * 16) * (1 - math.exp(-s * 32))
    # Faint steps are lit by Russian roulette: the estimate is unbiased with about 0.2% noise here.
    assert r.image.mean() == pytest.approx(expected, rel=1e-2)
    # Alpha is the opacity of the box seen edge-on, albedo AOV the expected albedo.
    assert r.aovs["alpha"].mean() == pytest.approx(1 - math.exp(-s * 32), rel=1e-3)
    assert r.aovs["albedo"][..., 0].mean() == pytest.approx(0.6 * (1 - math.exp(-s * 32)), rel=1e-3)


def test_henyey_greenstein_forward_scattering_brightens_backlit_medium():
    # Light travels toward the camera through the box: forward scattering (g > 0) sends more of it on.
    camera = {"position": [-2000, 0, 0], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov_y": 0.05}
    backlight = {"type": "directional", "direction": [-1, -0.2, 0], "intensity": 5.0}
    iso = lvox.render(_scene(camera=camera, volumes=[SLAB], lights=[backlight]), spp=4).image.mean()
    fwd = lvox.render(_scene(camera=camera, volumes=[dict(SLAB, phase_g=0.7)], lights=[backlight]), spp=4).image.mean()
    back = lvox.render(_scene(camera=camera, volumes=[dict(SLAB, phase_g=-0.7)], lights=[backlight]), spp=4).image.mean()
    assert fwd > 3 * iso > 3 * back > 0


def test_opaque_surface_behind_medium_is_attenuated():
    # The floor seen through the box from above: T = exp(-sigma_t * 32) times the floor's radiance,
    # plus the medium's own in-scattering (bounded above by its albedo-weighted opacity).
    slab = dict(SLAB, transform={"translate": [0, 200, 0]})
    light = {"type": "directional", "direction": [0, -1, 0], "intensity": 3.0}
    without = lvox.render(_scene(camera=LOOK_DOWN, meshes=[FLOOR], lights=[light]), spp=4).image.mean()
    floor_through = without * math.exp(-SLAB_SIGMA_T * 32) ** 2  # lit through the box, seen through it
    with_box = lvox.render(_scene(camera=LOOK_DOWN, meshes=[FLOOR], volumes=[slab], lights=[light]), spp=16)
    assert with_box.image.mean() > floor_through
    assert with_box.image.mean() < floor_through + 0.6 * 3.0 / (4 * math.pi) * (1 - math.exp(-SLAB_SIGMA_T * 32))


def test_all_outputs_finite_on_the_demo_scene_at_low_resolution():
    from lvox.demo import demo_scene

    r = lvox.render(demo_scene(), "direct", width=40, height=30, spp=2)
    for name, array in [("image", r.image), *r.aovs.items()]:
        assert np.isfinite(array).all(), name
    assert r.image.min() >= 0
    assert r.stats["triangles"] > 10 and r.stats["voxels"] == 112**3
    assert set(r.stats["phase_seconds"]) == {"load", "build", "render"}


def test_the_camera_march_sees_a_thin_dense_layer_as_delta_tracking_does():
    # One voxel layer of dense, purely absorbing medium in a coarse grid (4 mm voxels; trilinear, a tent
    # of optical depth 3 in all) before a white background, no light: the image is the camera's
    # transmittance, exp(-3). Steps of 2 voxels by length alone attenuate each step by one sample of a
    # sigma_t that varies within it (Jensen: too bright); steps no thicker than the optical step agree
    # with the analytic value and with mc's delta tracking.
    from lvox import _core

    hu = np.full((9, 4, 4), -1000, np.int16)
    hu[4] = 1000
    tf = _core.TransferFunction(np.array([[-1000, 0.0], [1000, 1.0]], np.float32),
                                np.array([[0, 0.0, 0.0, 0.0]], np.float32), 0.75)
    scene = _core.Scene()
    scene.add_medium(hu, tf, np.diag([4.0, 4.0, 4.0, 1.0]))
    scene.set_camera([6, 6, 200], [6, 6, 16], [0, 1, 0], 1.0)
    scene.set_background([1, 1, 1])
    scene.build()
    exact = math.exp(-3.0)
    mc = _core.render(scene, "mc", {"spp": 256}, 9, 9, seed=1, threads=2)["image"][..., :3].mean()
    by_depth = _core.render(scene, "direct", {"spp": 64, "step_size": 2.0}, 9, 9, seed=1, threads=2)
    by_length = _core.render(scene, "direct", {"spp": 64, "step_size": 2.0, "optical_step": 0.0}, 9, 9, seed=1,
                             threads=2)
    assert mc == pytest.approx(exact, rel=0.05)
    assert by_depth["image"][..., :3].mean() == pytest.approx(exact, rel=0.04)
    assert by_length["image"][..., :3].mean() > 1.3 * exact
