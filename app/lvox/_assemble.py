"""Builds the C++ scene (``lvox._core.Scene``) from a validated :class:`lvox.scene.Scene`:
generates or loads meshes and volumes, classifies volumes by their transfer functions, and places
everything in the world."""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass, field

import numpy as np

from lvox import _core
from lvox.environment import environment_texels
from lvox.errors import SceneError, TransferFunctionError
from lvox.generators import generate
from lvox.io.load import load
from lvox.io.mesh import load_mesh
from lvox.io.raw import load_raw
from lvox.mesh import Mesh
from lvox.scene import IDENTITY_TF, FileSource, GeneratorSource, MeshEntry, RawSource, Scene, VolumeEntry
from lvox.transfer import TransferFunction
from lvox.volume import Volume, world_from_voxel_problem


@dataclass
class Assembled:
    """The core scene and what went into it."""

    core: "_core.Scene"
    volumes: list[Volume] = field(default_factory=list)
    meshes: list[Mesh] = field(default_factory=list)
    load_seconds: float = 0.0
    build_seconds: float = 0.0
    media_reused: int = 0        # media found beside their cached scans, unchanged
    media_reclassified: int = 0  # media re-classified from a kept one (a transfer-function edit)


@contextlib.contextmanager
def _naming_the_entry(scene: Scene, where: str):
    """Prefixes scene errors with the entry (``meshes[0] ('room')``) and names the scene file
    when the error has no file of its own (generators)."""
    try:
        yield
    except SceneError as e:
        message = e.message if e.message.startswith(where) else f"{where}: {e.message}"
        raise SceneError(message, path=e.path or scene.source_path) from None


def load_meshes(scene: Scene, entry: MeshEntry, index: int) -> list[Mesh]:
    """The meshes of one entry, in world space, with the entry's material overrides applied."""
    where = f"meshes[{index}] ({entry.name!r})"
    src = entry.source
    with _naming_the_entry(scene, where):
        if isinstance(src, GeneratorSource):
            parts = generate(src.name, src.params)
            if not isinstance(parts, list):
                raise SceneError(f"generator {src.name!r} makes a volume, not a mesh")
        else:
            if src.load_options():
                raise SceneError(f"source: {', '.join(src.load_options())} apply to volumes, not to meshes")
            parts = [load_mesh(scene.resolve(src.path))]
    world_from_object = entry.transform.to_matrix()
    out = []
    for part in parts:
        m = part.transformed(world_from_object)
        m.albedo = entry.albedo if entry.albedo is not None else m.albedo
        m.emission = entry.emission if entry.emission is not None else m.emission
        m.name = f"{entry.name}/{part.name}" if len(parts) > 1 else entry.name
        out.append(m)
    return out


def load_volume(scene: Scene, entry: VolumeEntry, index: int) -> Volume:
    """The volume of one entry with its final world_from_voxel."""
    from lvox.volume_cache import VOLUMES, files_signature

    where = f"volumes[{index}] ({entry.name!r})"
    src = entry.source
    with _naming_the_entry(scene, where):
        if isinstance(src, GeneratorSource):
            key = ("generator", src.name, json.dumps(src.params, sort_keys=True, default=str))
            vol = VOLUMES.get(key, lambda: generate(src.name, src.params))
            if not isinstance(vol, Volume):
                raise SceneError(f"generator {src.name!r} makes a mesh, not a volume")
        elif isinstance(src, RawSource):
            # Fields the scene leaves out come from the raw file's sidecar (or the defaults).
            path = scene.resolve(src.path)
            key = ("raw", str(path), json.dumps(src.load_options(), sort_keys=True, default=str),
                   files_signature(path), files_signature(str(path) + ".json"))
            vol = VOLUMES.get(key, lambda: load_raw(path, **src.load_options()))
        else:
            assert isinstance(src, FileSource)
            path = scene.resolve(src.path)
            key = ("file", str(path), json.dumps(src.load_options(), sort_keys=True, default=str), files_signature(path))
            vol = VOLUMES.get(key, lambda: load(path, **src.load_options()))
            if not isinstance(vol, Volume):
                raise SceneError(f"source: {src.path!r} holds a {type(vol).__name__.lower()}, not a volume; "
                                 f"list it under meshes")
    native = np.asarray(entry.world_from_voxel, float) if entry.world_from_voxel is not None else vol.world_from_voxel
    placed = entry.transform.to_matrix() @ native
    # Each factor may be fine and their product not (a tiny scale on tiny voxels).
    problem = world_from_voxel_problem(placed, what="the volume's placement (transform x world_from_voxel)")
    if problem:
        raise SceneError(f"volumes[{index}].transform: {problem}", path=scene.source_path)
    vol.world_from_voxel = placed
    return vol


def volume_transfer_function(scene: Scene, entry: VolumeEntry, vol: Volume, index: int) -> TransferFunction:
    """The transfer function that classifies a loaded volume.

    A pre-classified volume (``vol.classified``: its voxels hold sigma_t) takes the identity ramp
    when its entry keeps the default transfer function (left out, or written back as the default
    preset's name by ``Scene.to_dict``) or names ``"identity"``; explicit curves (inline or a file)
    apply to sigma_t as their axis; any other preset name is an error, every preset being in HU. A
    colour volume (an albedo grid, voxels = luminance in [0, 1]) needs explicit curves on luminance:
    a HU preset, the default included, is an error.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> s = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 50], "look_at": [0, 0, 0]}, "volumes":
    ...     [{"source": {"kind": "generator", "name": "homogeneous_box"}, "transfer_function": "bone"}]})
    >>> volume_transfer_function(s, s.volumes[0], load_volume(s, s.volumes[0], 0), 0).name
    'bone'
    """
    where = f"volumes[{index}] ({entry.name!r}).transfer_function"
    spec = entry.transfer_function
    default = type(entry).model_fields["transfer_function"].default
    given = "transfer_function" in entry.model_fields_set
    if vol.classified and spec in (IDENTITY_TF, default):
        return TransferFunction.identity(float(vol.hu.max()) if vol.hu.size else 0.0)
    if isinstance(spec, str) and vol.classified:
        raise SceneError(f"{where}: the volume is pre-classified (its voxels hold sigma_t in 1/mm), so the HU preset "
                         f"{spec!r} does not apply; leave transfer_function out (the identity ramp) or give curves "
                         "over sigma_t", path=scene.source_path)
    if isinstance(spec, str) and vol.albedo is not None:
        said = f"the HU preset {spec!r}" if given else f"the default HU preset {spec!r}"
        raise SceneError(f"{where}: the volume is a colour volume (its voxels hold luminance in [0, 1], its colour is "
                         f"the albedo), so {said} does not apply; give curves over luminance (inline or a file)",
                         path=scene.source_path)
    try:
        return scene.transfer_function(entry)
    except TransferFunctionError as e:
        raise SceneError(f"volumes[{index}].transfer_function: {e}", path=scene.source_path) from None


@contextlib.contextmanager
def _core_call(scene: Scene, where: str):
    """The core's ValueError for a value the model let through becomes a SceneError naming ``where``
    (the model validates first; this is the backstop)."""
    try:
        yield
    except ValueError as e:
        raise SceneError(f"{where}: {e}", path=scene.source_path) from None


def _unit(v) -> list[float]:
    """A direction scaled to length 1 in float64, so the core's float32 never sees 1e300 or 1e-300."""
    a = np.asarray(v, float)
    a = a / np.abs(a).max()
    return (a / np.linalg.norm(a)).tolist()


def _medium(vol: Volume, tf: TransferFunction, g: float, clip: list) -> tuple["_core.Medium", str]:
    """The core's medium of a placed volume and how it was had (``"reused"``, ``"reclassified"`` or
    ``"built"``). It is kept beside the cached scan: the same transfer function, phase g, clip and
    placement find it again (a camera-only change re-assembles the scene around it); another transfer
    function alone re-classifies it and, when only its colours changed, keeps its majorant grid."""
    from lvox.volume_cache import VOLUMES

    # The medium references its arrays, so the albedo's id cannot be reused while the key is kept.
    placement = (g, json.dumps(clip), np.asarray(vol.world_from_voxel, float).tobytes(),
                 None if vol.albedo is None else id(vol.albedo))
    how = "reused"

    def make(kept):
        nonlocal how
        same_place = next((medium for place, medium in kept if place == placement), None)
        if same_place is not None:
            how = "reclassified"
            return placement, same_place.with_transfer_function(tf.to_core())
        how = "built"
        return placement, _core.Medium(vol.hu, tf.to_core(), vol.world_from_voxel, g, clip=clip, albedo=vol.albedo)

    medium = VOLUMES.derived(vol, (placement, tf.model_dump_json()), make)[1]
    return medium, how


def assemble(scene: Scene) -> Assembled:
    """Loads every input of ``scene`` and builds the core scene (BVH, majorant grids).

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> s = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]},
    ...                      "meshes": [{"source": {"kind": "generator", "name": "box"}}]})
    >>> assemble(s).core.stats["triangles"]
    12
    """
    start = time.perf_counter()
    core = _core.Scene()
    out = Assembled(core)
    for i, entry in enumerate(scene.meshes):
        for mesh in load_meshes(scene, entry, i):
            with _core_call(scene, f"meshes[{i}] ({entry.name!r})"):
                mat = core.add_material(list(mesh.albedo), list(mesh.emission))
                core.add_mesh(mesh.vertices, mesh.faces, mat, np.eye(4))
            out.meshes.append(mesh)
    for i, entry in enumerate(scene.volumes):
        vol = load_volume(scene, entry, i)
        tf = volume_transfer_function(scene, entry, vol, i)
        g = scene.phase_g(entry, tf)
        # Classification (the transfer function's table and the majorant grid) is build work.
        classify_start = time.perf_counter()
        clip = entry.clip.half_spaces() if entry.clip else []
        with _core_call(scene, f"volumes[{i}] ({entry.name!r})"):
            medium, how = _medium(vol, tf, float(g), clip)
            core.add_medium(medium)
        out.media_reused += how == "reused"
        out.media_reclassified += how == "reclassified"
        out.build_seconds += time.perf_counter() - classify_start
        out.volumes.append(vol)
    for i, light in enumerate(scene.lights):
        rgb = list(light.power_rgb)
        with _core_call(scene, f"lights[{i}] ({light.type})"):
            if light.type == "point":
                core.add_point_light(list(light.position), rgb)
            elif light.type == "spot":
                core.add_spot_light(list(light.position), _unit(light.direction), rgb, light.cone_angle,
                                    light.falloff_start)
            elif light.type == "directional":
                core.add_directional_light(_unit(light.direction), rgb)
            elif light.type == "environment":
                texels = environment_texels(scene, light)
                core.set_environment(_core.EnvironmentLight(texels, light.world_from_local(), rgb), light.visible)
            else:
                core.add_quad_light(list(light.corner), list(light.edge_u), list(light.edge_v), rgb)
    cam = scene.camera
    with _core_call(scene, "camera"):
        core.set_camera(list(cam.position), list(cam.look_at), _unit(cam.up), cam.fov_y)
    with _core_call(scene, "background"):
        core.set_background(list(scene.background))
    build_start = time.perf_counter()
    with _core_call(scene, "scene"):
        core.build()
    end = time.perf_counter()
    out.build_seconds += end - build_start
    out.load_seconds = end - start - out.build_seconds
    return out
