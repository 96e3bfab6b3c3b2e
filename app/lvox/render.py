"""render(): the typed front door to the C++ integrators, and RenderResult.

Examples
--------
>>> from lvox.scene import Scene
>>> s = Scene.from_dict({
...     "lvox_scene": 1, "film": {"width": 8, "height": 6},
...     "camera": {"position": [0, 300, 400], "look_at": [0, 0, 0]},
...     "lights": [{"type": "point", "position": [0, 500, 0], "intensity": 250000}],
...     "meshes": [{"source": {"kind": "generator", "name": "quad"}}]})
>>> r = render(s, spp=1)
>>> r.image.shape, r.image.dtype.name, sorted(r.aovs)
((6, 8, 3), 'float32', ['albedo', 'alpha', 'depth', 'emission', 'normal', 'variance'])
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from lvox import _core
from lvox._assemble import assemble
from lvox.denoise import denoise_image, require, split_settings
from lvox.errors import MemoryLimitError, RenderCancelled, SettingsError
from lvox.integrators import MAX_FILM_SIZE, MAX_THREADS, validate_settings
from lvox.io.memory import format_size, require_memory
from lvox.scene import Scene

#: ``mc``'s ``max_depth`` counts scattering events (surface or medium) on a path. 1 is direct light
#: only (what ``direct`` computes); this depth, direct light plus one indirect bounce, is what
#: point-based color bleeding computes, so PCB is compared with ``mc`` at it. -1 is unlimited.
#: (Mitsuba 3 counts path vertices instead: its ``max_depth`` is one more.)
PCB_MATCHING_DEPTH = 2


@dataclass
class RenderResult:
    """A finished render: linear RGB, AOVs and statistics.

    ``image`` is H x W x 3 float32 linear Rec.709; ``aovs`` holds ``albedo`` (H x W x 3: of the first
    surface, or the expected albedo where camera rays first interact in a medium; an emitter's
    normalized colour), ``normal`` (H x W x 3, world space, facing the camera: the surface's, or the
    density gradient's in a medium), ``emission`` (H x W x 3: the part of the image emitted by what the
    camera sees directly), ``depth`` (H x W, distance along the ray), ``alpha`` (H x W) and
    ``variance`` (H x W x 3: the variance of each pixel's estimate, from its samples); with
    ``denoise`` also ``color_noisy``. ``stats`` has ``phase_seconds`` (load, build, render), counts, passes, spp and bytes.

    Examples
    --------
    >>> import numpy as np
    >>> r = RenderResult(np.zeros((2, 2, 3), np.float32), {}, {"phase_seconds": {"render": 0.5}}, "direct", {})
    >>> r.total_seconds
    0.5
    """

    image: np.ndarray
    aovs: dict[str, np.ndarray]
    stats: dict[str, Any]
    integrator: str
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def total_seconds(self) -> float:
        """Sum of the phase times.

        Examples
        --------
        >>> import numpy as np
        >>> RenderResult(np.zeros((1, 1, 3), np.float32), {}, {"phase_seconds": {"a": 1, "b": 2}}, "direct").total_seconds
        3
        """
        return sum(self.stats.get("phase_seconds", {}).values())

    def save(self, path: str | os.PathLike, *, exposure: float = 0.0, bits: int | None = None) -> Path:
        """Writes the image (EXR: linear float with the AOVs as extra channels; PNG/TIFF: exposure-scaled sRGB).

        Examples
        --------
        >>> import numpy as np, tempfile, pathlib
        >>> r = RenderResult(np.ones((2, 2, 3), np.float32), {"alpha": np.ones((2, 2), np.float32)}, {}, "direct")
        >>> with tempfile.TemporaryDirectory() as d:
        ...     r.save(pathlib.Path(d, "x.png")).suffix
        '.png'
        """
        from lvox.io.image import write_image

        path = Path(path)
        aovs = self.aovs if path.suffix.lower() == ".exr" else None
        return write_image(path, self.image, aovs=aovs, exposure=exposure, bits=bits)

    def summary(self) -> str:
        """Human-readable lines: time per phase, counts and memory.

        Examples
        --------
        >>> import numpy as np
        >>> r = RenderResult(np.zeros((1, 1, 3), np.float32), {}, {"phase_seconds": {"render": 0.25}}, "direct")
        >>> print(r.summary().splitlines()[0])
        integrator direct, 1x1 pixels
        """
        st = self.stats
        h, w = self.image.shape[:2]
        lines = [f"integrator {self.integrator}, {w}x{h} pixels"]
        phases = st.get("phase_seconds", {})
        if phases:
            lines.append("time: " + ", ".join(f"{k} {v:.3f} s" for k, v in phases.items()) + f" (total {self.total_seconds:.3f} s)")
        counts = [(k, st[k]) for k in ("triangles", "emissive_triangles", "media", "voxels", "lights", "bvh_nodes",
                                       "camera_rays", "shadow_rays", "medium_steps", "shadow_medium_steps") if k in st]
        if counts:
            lines.append("counts: " + ", ".join(f"{k} {v:,}" for k, v in counts))
        dn = st.get("denoise")
        if dn:
            lines.append(f"denoised: {dn['denoiser']} ({'prefiltered' if dn['prefiltered_guides'] else 'raw'} guides) "
                         f"in {dn['seconds']:.3f} s; {dn['previews']} preview{'' if dn['previews'] == 1 else 's'} in "
                         f"{dn['preview_seconds']:.3f} s")
        cloud = st.get("point_cloud")
        if cloud:
            lines.append(f"point cloud: surfels {cloud['surfels']:,}, lvoxels {cloud['lvoxels']:,}, "
                         f"octree nodes {cloud['octree_nodes']:,}, gather rays {st.get('cloud_rays', 0):,} "
                         f"({100 * st.get('cluster_share', 0):.0f}% of hits by clusters)")
        mem = st.get("bytes", {})
        if mem:
            lines.append("memory: " + ", ".join(f"{k} {_fmt_bytes(v)}" for k, v in mem.items()))
        return "\n".join(lines)


def _fmt_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


#: Bytes a render holds per pixel: the core's film and its AOVs (17 floats), their running sums,
#: the preview copy, the arrays handed to Python, the noisy colour and the denoiser's buffers.
_BYTES_PER_PIXEL = 200
_DENOISE_BYTES_PER_PIXEL = 80


def film_memory(width: int, height: int, *, denoised: bool = False, previews: bool = False) -> int:
    """Bytes a render of ``width`` x ``height`` holds for its image and AOVs (an upper estimate).

    Examples
    --------
    >>> film_memory(320, 240) / 2**20
    14.6484375
    """
    per_pixel = _BYTES_PER_PIXEL + (_DENOISE_BYTES_PER_PIXEL if denoised else 0) + (68 if previews else 0)
    return int(width) * int(height) * per_pixel


def _check_render_memory(film_bytes: int, volume_bytes: int, width: int, height: int) -> int:
    """Raises MemoryLimitError when the film and the volumes leave nothing of the memory limit;
    returns the bytes left for the point cloud."""
    held = f" with {format_size(volume_bytes)} of volumes" if volume_bytes else ""
    # +1: what is left is the point cloud's budget, which must be a byte at least (0 would mean no limit).
    cap = require_memory(film_bytes + volume_bytes + 1, f"a {width}x{height} render ({format_size(film_bytes)} for its "
                         f"image and AOVs{held})", "render a smaller film", error=MemoryLimitError)
    return cap - film_bytes - volume_bytes


def render(scene, integrator: str | None = None, *, width: int | None = None, height: int | None = None,
           seed: int | None = None, threads: int | None = None,
           progress: Callable[[float], bool | None] | None = None, cancel=None,
           preview: Callable[[np.ndarray, int], None] | None = None, **settings) -> RenderResult:
    """Renders a scene and returns a RenderResult.

    Parameters
    ----------
    scene : lvox.Scene or path
        The scene (a path is loaded with ``Scene.load``).
    integrator : str, optional
        ``direct`` (more as they are built); the scene's own by default.
    width, height, seed : int, optional
        Override the scene's film size and seed.
    threads : int, optional
        Worker threads (default: all cores). The image does not depend on it.
    progress : callable, optional
        Called about ten times a second with the finished fraction; returning False cancels.
    cancel : object with ``is_set()``, optional
        For example a ``threading.Event``; setting it cancels the render from another thread.
    preview : callable, optional
        Called with ``(image, passes)`` after each progressive pass but the last: the H x W x 3
        linear image so far (for an app that shows a render as it refines), denoised when ``denoise``
        is set. A callable of three parameters also gets a dict with ``denoise_seconds`` and the
        ``noisy`` image.
    **settings
        Integrator settings (``lvox.integrator_settings(name)`` lists them); they override
        the scene's when it names the same integrator. ``denoise="oidn"`` denoises the image (and each
        preview) with Intel Open Image Denoise; the noisy image is kept as the AOV ``color_noisy``.

    Raises
    ------
    RenderCancelled
        When cancelled by ``progress`` or ``cancel``; KeyboardInterrupt on Ctrl-C. Nothing is written.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> s = Scene.from_dict({"lvox_scene": 1, "film": {"width": 4, "height": 4},
    ...                      "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]}})
    >>> float(render(s, spp=1).image.max())
    0.0
    """
    if not isinstance(scene, Scene):
        scene = Scene.load(scene)
    name = integrator or scene.integrator.name
    merged = dict(scene.integrator.settings) if name == scene.integrator.name else {}
    merged.update(settings)
    merged = validate_settings(name, merged)
    width = scene.film.width if width is None else int(width)
    height = scene.film.height if height is None else int(height)
    seed = scene.seed if seed is None else int(seed)
    if not (1 <= width <= MAX_FILM_SIZE and 1 <= height <= MAX_FILM_SIZE):
        raise SettingsError(f"width and height must be in [1, {MAX_FILM_SIZE}], got {width}x{height}")
    if threads is not None and not 0 <= threads <= MAX_THREADS:
        raise SettingsError(f"threads must be in [0, {MAX_THREADS}] (0: all cores), got {threads}")
    if seed < 0:
        raise SettingsError(f"seed must be >= 0, got {seed}")

    post, core_settings = split_settings(merged)
    denoising = post["denoise"] == "oidn"
    if denoising:
        require()  # a missing pyoidn fails before the render, not after it
    prefilter = post["denoise_guides"] == "prefilter"
    film_bytes = film_memory(width, height, denoised=denoising, previews=preview is not None)
    _check_render_memory(film_bytes, 0, width, height)  # before loading anything
    assembled = assemble(scene)
    volume_bytes = sum(v.nbytes for v in assembled.volumes)
    cloud_budget = _check_render_memory(film_bytes, volume_bytes, width, height)
    previews = {"count": 0, "seconds": 0.0}
    core_preview = None
    if preview is not None:
        wants_info = _positional_parameters(preview) >= 3

        def core_preview(image, passes, guides):
            info = {"denoise_seconds": 0.0, "noisy": image}
            if denoising:
                image, info["denoise_seconds"] = denoise_image(image, guides["albedo"], guides["normal"],
                                                               emission=guides["emission"], prefilter=prefilter,
                                                               threads=threads or 0)
                previews["count"] += 1
                previews["seconds"] += info["denoise_seconds"]
            return preview(image, passes, info) if wants_info else preview(image, passes)

    try:
        out = _core.render(assembled.core, name, core_settings, width, height, seed=seed, threads=threads or 0,
                           progress=progress, cancel=cancel, preview=core_preview, memory_limit=cloud_budget)
    except _core.MemoryBudgetError as e:
        raise MemoryLimitError(f"{name}: {e} (LVOX_MEMORY_LIMIT sets the limit)") from None
    except MemoryError:
        raise MemoryLimitError(f"{name}: ran out of memory while rendering {width}x{height}; "
                               "lower the film size or LVOX_MEMORY_LIMIT") from None
    except ValueError as e:  # the checks above mirror the core's; this is the backstop
        raise SettingsError(f"{name}: {e}") from None
    core_stats = out.pop("stats")
    if core_stats["cancelled"]:
        raise RenderCancelled(f"render cancelled ({name}, {width}x{height})")
    scene_stats = assembled.core.stats
    phases = {"load": assembled.load_seconds, "build": assembled.build_seconds}
    phases.update(core_stats.pop("phase_seconds"))
    # What a point-based integrator built: counts are whole numbers, sizes in bytes.
    point_cloud = {k: int(v) for k, v in core_stats.pop("integrator").items()}
    gather_hits = core_stats["cloud_cluster_hits"] + core_stats["cloud_leaf_hits"]
    stats: dict[str, Any] = {
        "phase_seconds": phases,
        "triangles": scene_stats["triangles"],
        "emissive_triangles": scene_stats["emissive_triangles"],
        "degenerate_triangles_skipped": scene_stats["degenerate_triangles_skipped"],
        "media": scene_stats["media"],
        "media_reused": assembled.media_reused,
        "media_reclassified": assembled.media_reclassified,
        "voxels": int(sum(v.hu.size for v in assembled.volumes)),
        "lights": len(scene.lights),
        "bvh_nodes": scene_stats["bvh_nodes"],
        "majorant_blocks": scene_stats["majorant_blocks"],
        "majorant_empty_blocks": scene_stats["majorant_empty_blocks"],
        **core_stats,
        "bytes": {"bvh": scene_stats["bvh_bytes"], "triangles": scene_stats["triangle_bytes"],
                  "voxels": scene_stats["voxel_bytes"], "majorant": scene_stats["majorant_bytes"]},
    }
    if point_cloud:
        stats["point_cloud"] = point_cloud
        stats["cluster_share"] = core_stats["cloud_cluster_hits"] / gather_hits if gather_hits else 0.0
        stats["bytes"].update({"point_cloud": point_cloud["bytes_point_cloud"], "surfels": point_cloud["bytes_surfels"],
                               "lvoxels": point_cloud["bytes_lvoxels"], "octree": point_cloud["bytes_octree"]})
    image = out.pop("image")
    if denoising:
        out["color_noisy"] = image
        image, seconds = denoise_image(image, out["albedo"], out["normal"], emission=out["emission"],
                                       prefilter=prefilter, threads=threads or 0)
        stats["phase_seconds"]["denoise"] = seconds
        stats["denoise"] = {"denoiser": "oidn", "prefiltered_guides": prefilter, "seconds": seconds,
                            "previews": previews["count"], "preview_seconds": previews["seconds"]}
    return RenderResult(image, out, stats, name, merged)


def _positional_parameters(fn) -> int:
    import inspect

    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return 2
    if any(p.kind is p.VAR_POSITIONAL for p in params):
        return 3
    return sum(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) for p in params)
