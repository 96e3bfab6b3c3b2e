"""Mitsuba 3 as an external Monte Carlo peer: translates an lvox scene into Mitsuba's dict API.

What is translated: the pinhole camera (box pixel filter, like lvox's jittered pixels), Lambertian
meshes (two-sided, flat normals), quad lights (one-sided ``rectangle`` area emitters), environment
lights (``constant``, or ``envmap``, whose layout lvox's follows), and media as
``heterogeneous`` volumes whose ``sigma_t`` and ``albedo`` grids are the transfer function applied
to each voxel. Mitsuba interpolates those classified grids while lvox classifies interpolated HU;
the two agree exactly when the transfer function is linear over the data's HU range (the shared
scenes use such functions; :func:`classification_commutes` checks it). Pre-classified volumes
(:class:`~lvox.volume.Volume` with ``classified``) pass their sigma_t and albedo grids through
unchanged; colour volumes get sigma_t from their transfer function on luminance and their colour
grid as albedo. Depth: lvox's ``max_depth``
counts scattering events, Mitsuba's counts path vertices, so Mitsuba gets ``max_depth + 1``.
Point, spot and directional lights are not translated (the shared scenes use area light).

Examples
--------
>>> mitsuba_max_depth(2)
3
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from lvox.bench.mitsuba_variant import best_cpu_variant  # noqa: F401 (re-exported)
from lvox.errors import SettingsError


def mitsuba_max_depth(lvox_max_depth: int) -> int:
    """Mitsuba's ``max_depth`` for lvox's (``-1`` stays unlimited).

    Examples
    --------
    >>> mitsuba_max_depth(-1), mitsuba_max_depth(1)
    (-1, 2)
    """
    return -1 if lvox_max_depth < 0 else lvox_max_depth + 1


def classification_commutes(tf, hu: np.ndarray, tolerance: float = 1e-6) -> bool:
    """True when the transfer function is linear over the HU range of ``hu`` (so interpolating
    classified voxels equals classifying interpolated HU).

    Examples
    --------
    >>> from lvox.transfer import TransferFunction
    >>> tf = TransferFunction(opacity=[(-1000, 0), (2000, 1)], color=[(0, 0.8, 0.8, 0.8)], density_scale=1)
    >>> classification_commutes(tf, np.array([-1000.0, 500.0, 1500.0]))
    True
    """
    lo, hi = float(np.min(hu)), float(np.max(hu))
    xs = np.linspace(lo, hi, 257)
    s, a = tf.evaluate(xs)
    line_s = s[0] + (s[-1] - s[0]) * (xs - lo) / max(hi - lo, 1e-12)
    line_a = a[0] + (a[-1] - a[0]) * ((xs - lo) / max(hi - lo, 1e-12))[:, None]
    scale = max(float(s.max()), 1e-12)
    return bool(np.abs(s - line_s).max() <= tolerance * scale and np.abs(a - line_a).max() <= tolerance)


def _transform(m) -> "object":
    import mitsuba as mi

    return mi.ScalarTransform4f(np.asarray(m, dtype=np.float64).tolist())


def _look_at(origin, target, up):
    import mitsuba as mi

    t = mi.ScalarTransform4f()
    return t.look_at(origin=list(origin), target=list(target), up=list(up))


def _environment_emitter(scene, light) -> dict:
    """Mitsuba's ``constant`` or ``envmap`` for an environment light: the same layout (lvox follows
    ``envmap``'s), the colour folded into the texels (``envmap`` scales by one number only), the
    rotation as ``to_world``."""
    import mitsuba as mi

    from lvox.environment import environment_texels

    if not light.visible:  # Mitsuba's hide_emitters would hide the quad lights from the camera too
        raise SettingsError("the Mitsuba translation cannot hide an environment light from the camera only; "
                            "set its visible to true")
    rgb = np.asarray(light.power_rgb, np.float32)
    if light.constant:
        return {"type": "constant", "radiance": {"type": "rgb", "value": rgb.tolist()}}
    texels = environment_texels(scene, light) * rgb
    # lvox reads a one-row map as the same in every row and a one-column one as the same in every
    # column; Mitsuba pads small maps its own way, so give it two identical rows or columns.
    if texels.shape[0] == 1:
        texels = np.repeat(texels, 2, axis=0)
    if texels.shape[1] == 1:
        texels = np.repeat(texels, 2, axis=1)
    m = np.eye(4)
    m[:3, :3] = light.world_from_local()
    return {"type": "envmap", "bitmap": mi.Bitmap(np.ascontiguousarray(texels, np.float32)), "to_world": _transform(m)}


def to_mitsuba_dict(scene, *, spp: int, max_depth: int, workdir: str | Path | None = None) -> dict:
    """The Mitsuba scene dict for an lvox Scene (call ``mitsuba.load_dict`` on it).

    Meshes are written as OBJ files into ``workdir`` (a temporary folder by default, which must
    live as long as the dict is loaded).

    Examples
    --------
    >>> import mitsuba as mi; mi.set_variant("scalar_rgb")  # doctest: +SKIP
    >>> from lvox.demo import demo_scene
    >>> d = to_mitsuba_dict(demo_scene(), spp=16, max_depth=2)  # doctest: +SKIP
    >>> d["integrator"]["max_depth"]  # Mitsuba counts vertices: one more than lvox's scatterings  # doctest: +SKIP
    3
    """
    import mitsuba as mi

    from lvox._assemble import volume_transfer_function, load_meshes, load_volume
    from lvox.transfer import TransferFunction
    from lvox.io.mesh import save_obj

    workdir = Path(workdir or tempfile.mkdtemp(prefix="lvox-mitsuba-"))
    cam = scene.camera
    out: dict = {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": mitsuba_max_depth(max_depth), "rr_depth": 1 << 20},
        "sensor": {
            "type": "perspective",
            "fov": float(cam.fov_y),
            "fov_axis": "y",
            "to_world": _look_at(cam.position, cam.look_at, cam.up),
            "film": {"type": "hdrfilm", "width": scene.film.width, "height": scene.film.height,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": int(spp)},
        },
    }
    for i, entry in enumerate(scene.meshes):
        for k, mesh in enumerate(load_meshes(scene, entry, i)):
            path = save_obj(workdir / f"mesh_{i}_{k}.obj", mesh)
            shape = {
                "type": "obj",
                "filename": str(path),
                "face_normals": True,
                "bsdf": {"type": "twosided",
                         "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(mesh.albedo)}}},
            }
            if max(mesh.emission) > 0:
                shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": list(mesh.emission)}}
            out[f"mesh_{i}_{k}"] = shape
    for i, entry in enumerate(scene.volumes):
        if entry.clip is not None:  # Mitsuba's grid volumes cannot be cut: refuse rather than render another scene
            raise SettingsError(f"volumes[{i}].clip: the Mitsuba translation cannot clip volumes")
    for j, light in enumerate(scene.lights):
        if light.type == "environment":
            out[f"light_{j}"] = _environment_emitter(scene, light)
            continue
        if light.type != "quad":
            raise SettingsError(f"lights[{j}]: the Mitsuba translation handles quad and environment lights only, "
                                f"got {light.type!r}")
        u, v = np.asarray(light.edge_u, float), np.asarray(light.edge_v, float)
        n = np.cross(u, v)
        n /= np.linalg.norm(n)
        centre = np.asarray(light.corner, float) + 0.5 * (u + v)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = 0.5 * u, 0.5 * v, n, centre  # [-1,1]^2 rectangle, normal +z
        out[f"light_{j}"] = {
            "type": "rectangle",
            "to_world": _transform(m),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}},
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": list(light.power_rgb)}},
        }
    for i, entry in enumerate(scene.volumes):
        vol = load_volume(scene, entry, i)
        tf = volume_transfer_function(scene, entry, vol, i)  # the assembler's choice (identity when classified)
        if vol.classified and tf == TransferFunction.identity(float(vol.hu.max())):
            # Pre-classified: the sigma_t grid goes through unchanged.
            sigma_gray, albedo = vol.hu.astype(np.float64), None
        else:
            sigma_gray, albedo = tf.evaluate(vol.hu.astype(np.float64))
        if vol.albedo is not None:  # pre-classified or colour volume: the per-voxel albedo, unchanged
            albedo = vol.albedo
        sigma = (sigma_gray[..., None] * np.asarray(tf.extinction_color)).astype(np.float32)
        g = scene.phase_g(entry, tf)
        nx, ny, nz = vol.dims
        # Unit cube of the grid -> the scan's box [-0.5, n - 0.5] in voxel coordinates -> world.
        world_from_unit = vol.world_from_voxel @ np.array(
            [[nx, 0, 0, -0.5], [0, ny, 0, -0.5], [0, 0, nz, -0.5], [0, 0, 0, 1]], dtype=np.float64)
        cube_to_unit = np.array([[0.5, 0, 0, 0.5], [0, 0.5, 0, 0.5], [0, 0, 0.5, 0.5], [0, 0, 0, 1]], dtype=np.float64)
        grid_to_world = _transform(world_from_unit)
        medium = {
            "type": "heterogeneous",
            "sigma_t": {"type": "gridvolume", "grid": mi.VolumeGrid(np.ascontiguousarray(sigma if np.ptp(
                tf.extinction_color) > 0 else sigma[..., :1])), "to_world": grid_to_world},
            "albedo": {"type": "gridvolume", "grid": mi.VolumeGrid(np.ascontiguousarray(albedo.astype(np.float32))),
                       "to_world": grid_to_world},
            "scale": 1.0,
            "phase": {"type": "hg", "g": float(g)} if g else {"type": "isotropic"},
        }
        out[f"volume_{i}"] = {"type": "cube", "to_world": _transform(world_from_unit @ cube_to_unit),
                              "bsdf": {"type": "null"}, "interior": medium}
    return out


def render_mitsuba(scene, *, spp: int, max_depth: int, seed: int = 0, variant: str | None = None) -> np.ndarray:
    """Renders an lvox Scene with Mitsuba 3; returns H x W x 3 float32 linear RGB.

    Examples
    --------
    >>> from lvox.demo import demo_scene
    >>> image = render_mitsuba(demo_scene(), spp=16, max_depth=2)  # doctest: +SKIP
    >>> image.shape, image.dtype.name  # doctest: +SKIP
    ((240, 320, 3), 'float32')
    """
    import mitsuba as mi

    if variant is None:
        best_cpu_variant()  # proven by a test render in a child process, never by set_variant alone
    else:
        mi.set_variant(variant)
    with tempfile.TemporaryDirectory(prefix="lvox-mitsuba-") as workdir:
        loaded = mi.load_dict(to_mitsuba_dict(scene, spp=spp, max_depth=max_depth, workdir=workdir))
        image = mi.render(loaded, seed=seed, spp=spp)
    return np.array(image, dtype=np.float32)[..., :3]
