"""Procedural meshes and volumes that scene files name by ``{"kind": "generator", "name": ...}``.

lvox ships two simple mesh generators (``quad``, ``box``). Other packages add their own through the
``lvox.generators`` entry-point group; lvox loads them by name only when a scene asks, so the
library never imports them itself. A generator takes keyword parameters (JSON values) and returns
plain numpy data:

- a volume: ``{"hu": (nz, ny, nx) array, "spacing": (sx, sy, sz), "origin": (ox, oy, oz)}``;
- a mesh: ``{part: {"vertices": (N, 3), "faces": (M, 3), "albedo": rgb, "emission": rgb}}``.

Examples
--------
>>> parts = generate("quad", {"size": [2.0, 2.0]})
>>> [m.triangle_count for m in parts]
[2]
"""

from __future__ import annotations

import functools
import math

from importlib import metadata
from typing import Any, Callable

import numpy as np

from lvox.errors import SceneError
from lvox.mesh import Mesh
from lvox.volume import Volume

ENTRY_POINT_GROUP = "lvox.generators"


def quad(size=(1000.0, 1000.0), albedo=(0.8, 0.8, 0.8)) -> dict:
    """A rectangle in the y = 0 plane centred on the origin, facing +y.

    Examples
    --------
    >>> quad(size=(2, 4))["quad"]["vertices"].max(axis=0).tolist()
    [1.0, 0.0, 2.0]
    """
    sx, sz = (float(s) for s in size)
    if not (sx > 0 and sz > 0):
        raise ValueError(f"size must be two positive lengths, got {size!r}")
    v = np.array([[-sx / 2, 0, -sz / 2], [sx / 2, 0, -sz / 2], [sx / 2, 0, sz / 2], [-sx / 2, 0, sz / 2]], np.float32)
    f = np.array([[0, 2, 1], [0, 3, 2]], np.int32)  # normal +y
    return {"quad": {"vertices": v, "faces": f, "albedo": tuple(albedo), "emission": (0.0, 0.0, 0.0)}}


def box(size=(100.0, 100.0, 100.0), center=(0.0, 0.0, 0.0), albedo=(0.8, 0.8, 0.8)) -> dict:
    """An axis-aligned box with outward normals.

    Examples
    --------
    >>> box(size=(2, 2, 2))["box"]["faces"].shape
    (12, 3)
    """
    s = np.array(size, float) / 2
    if s.shape != (3,) or not (s > 0).all():
        raise ValueError(f"size must be three positive lengths, got {size!r}")
    c = np.array(center, float)
    corners = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], float) * s + c
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    faces = [tri for a, b, cc, d in quads for tri in ((a, b, cc), (a, cc, d))]
    return {"box": {"vertices": corners.astype(np.float32), "faces": np.array(faces, np.int32),
                    "albedo": tuple(albedo), "emission": (0.0, 0.0, 0.0)}}


_BUILTIN: dict[str, Callable[..., dict]] = {"quad": quad, "box": box}


@functools.lru_cache(maxsize=1)
def _plugins() -> dict[str, metadata.EntryPoint]:
    # Scanning the installed distributions costs ~10 ms: once per process, not once per scene entry.
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def generator_names() -> list[str]:
    """Every generator a scene may name: lvox's own and those of installed plugins.

    Examples
    --------
    >>> {"quad", "box"} <= set(generator_names())
    True
    """
    return sorted(set(_BUILTIN) | set(_plugins()))


def _find(name: str) -> Callable[..., dict]:
    if name in _BUILTIN:
        return _BUILTIN[name]
    plugins = _plugins()
    if name not in plugins:
        raise SceneError(f"no generator named {name!r}; available: {', '.join(generator_names())}")
    return plugins[name].load()


#: Bytes a volume generator holds per voxel at its peak: a float32 work array, its sub-sample
#: accumulator and the result (lvox's phantoms rasterise this way).
_GENERATOR_BYTES_PER_VOXEL = 12


def _check_volume_memory(name: str, params: dict) -> None:
    """Refuses a volume generator whose ``size`` (three voxel counts) would exceed the memory limit,
    before it allocates anything (generators of lvox's convention take ``size=(nx, ny, nz)``)."""
    from lvox.errors import MemoryLimitError
    from lvox.io.memory import require_memory

    size = params.get("size")
    if not isinstance(size, (list, tuple)) or len(size) != 3:
        return
    try:
        voxels = math.prod(int(n) for n in size)
    except (TypeError, ValueError, OverflowError):
        return  # not counts: the generator's own check says what is wrong
    if voxels > 0:
        require_memory(voxels * _GENERATOR_BYTES_PER_VOXEL,
                       f"generator {name!r} with size {list(size)} ({voxels:,} voxels)", "choose a smaller size",
                       error=MemoryLimitError)


def generate(name: str, params: dict[str, Any] | None = None) -> list[Mesh] | Volume:
    """Runs a generator: a list of meshes (one per part) or a Volume.

    Examples
    --------
    >>> generate("box", {"size": [1, 2, 3]})[0].vertices.max(axis=0).tolist()
    [0.5, 1.0, 1.5]
    """
    fn = _find(name)
    _check_volume_memory(name, params or {})
    try:
        out = fn(**(params or {}))
    except (TypeError, ValueError, OverflowError) as e:  # OverflowError: float(10**400)
        raise SceneError(f"generator {name!r} rejected its params {str(params)[:200]}: {e}") from None
    if isinstance(out, dict) and "hu" in out:
        return Volume.from_spacing(out["hu"], out.get("spacing", (1, 1, 1)), out.get("origin", (0, 0, 0)),
                                   metadata={"generator": name})
    if not isinstance(out, dict) or not out:
        raise SceneError(f"generator {name!r} returned {type(out).__name__}, expected mesh parts or a volume")
    return [
        Mesh(p["vertices"], p["faces"], p.get("albedo", (0.8, 0.8, 0.8)), p.get("emission", (0, 0, 0)), name=part)
        for part, p in out.items()
    ]
