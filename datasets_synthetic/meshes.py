"""Procedural triangle-mesh scenes, in millimetres.

Every generator returns a dict of named parts::

    {name: {"vertices": float32 (N, 3), "faces": int32 (M, 3),
            "albedo": (r, g, b), "emission": (r, g, b)}}

World convention: y is up and the floor lies at y = 0. Each triangle's
geometric normal (v1 - v0) x (v2 - v0) points to the side it is seen from:
into a room, out of a solid.
"""

from __future__ import annotations

from . import _checks
from ._atrium import build_atrium
from ._primitives import PartBuilder, grid

# Albedos of the classic Cornell box (approximate RGB of its measured spectra).
CORNELL_WHITE = (0.725, 0.71, 0.68)
CORNELL_RED = (0.63, 0.065, 0.05)
CORNELL_GREEN = (0.14, 0.45, 0.091)

_MAX_SUBDIVISIONS = 512


def cornell_room(
    *,
    width=550.0,
    height=550.0,
    depth=550.0,
    light_opening=(130.0, 105.0),
    subdivisions=1,
):
    """Return a Cornell-style room, open at the front (z = +depth/2).

    The room spans x in [-width/2, width/2], y in [0, height] and z in
    [-depth/2, depth/2]; a camera at z > 0 looks along -z into it. The left
    wall (x = -width/2) is red, the right wall green, the rest white. The
    ceiling has a rectangular hole of ``light_opening`` centred in it, built
    from the four quads around the hole, for the scene to fill with a quad
    light. Nothing emits.

    Parameters
    ----------
    width, height, depth : float
        Room size along x, y and z in mm.
    light_opening : sequence of 2 float
        Size (along x, along z) of the hole in the ceiling, each smaller than
        the ceiling's side.
    subdivisions : int
        Each quad is split into an n x n grid of 2 n^2 triangles; the room has
        ``16 * n**2`` triangles in all.

    Returns
    -------
    dict
        Parts "floor", "ceiling", "back_wall", "left_wall", "right_wall".

    Examples
    --------
    >>> from datasets_synthetic import cornell_room
    >>> room = cornell_room(subdivisions=2)
    >>> sorted(room)
    ['back_wall', 'ceiling', 'floor', 'left_wall', 'right_wall']
    >>> sum(len(part["faces"]) for part in room.values())
    64
    >>> room["left_wall"]["albedo"]
    (0.63, 0.065, 0.05)
    """
    w = _checks.positive_float("width", width)
    h = _checks.positive_float("height", height)
    d = _checks.positive_float("depth", depth)
    n = _checks.positive_int("subdivisions", subdivisions, maximum=_MAX_SUBDIVISIONS)
    ox, oz = _checks.positive_floats("light_opening", light_opening, count=2)
    if not (ox < w and oz < d):
        raise ValueError(
            f"light_opening must be smaller than the ceiling (x < width = {w!r}, "
            f"z < depth = {d!r}); got {light_opening!r}"
        )
    hx, hz = ox / 2.0, oz / 2.0
    x0, x1, z0, z1 = -w / 2.0, w / 2.0, -d / 2.0, d / 2.0

    # Edge pairs are ordered so that edge_u x edge_v is the inward normal.
    floor = PartBuilder(CORNELL_WHITE).add(grid((x0, 0, z0), (0, 0, d), (w, 0, 0), n, n))
    back = PartBuilder(CORNELL_WHITE).add(grid((x0, 0, z0), (w, 0, 0), (0, h, 0), n, n))
    left = PartBuilder(CORNELL_RED).add(grid((x0, 0, z0), (0, h, 0), (0, 0, d), n, n))
    right = PartBuilder(CORNELL_GREEN).add(grid((x1, 0, z0), (0, 0, d), (0, h, 0), n, n))
    ceiling = PartBuilder(CORNELL_WHITE)
    # Full-width strips behind and in front of the hole, then its two sides;
    # (x, 0, 0) x (0, 0, z) = -y faces down into the room.
    for xa, xb, za, zb in (
        (x0, x1, z0, -hz),
        (x0, x1, hz, z1),
        (x0, -hx, -hz, hz),
        (hx, x1, -hz, hz),
    ):
        ceiling.add(grid((xa, h, za), (xb - xa, 0, 0), (0, 0, zb - za), n, n))
    return {
        "floor": floor.build(),
        "ceiling": ceiling.build(),
        "back_wall": back.build(),
        "left_wall": left.build(),
        "right_wall": right.build(),
    }


def ground_plane(*, size=1000.0, albedo=(0.8, 0.8, 0.8)):
    """Return a square ground at y = 0 centred on the origin, facing +y.

    Parameters
    ----------
    size : float
        Side length in mm.
    albedo : sequence of 3 float
        Diffuse reflectance (r, g, b), each in [0, 1].

    Returns
    -------
    dict
        One part, "ground", of two triangles.

    Examples
    --------
    >>> from datasets_synthetic import ground_plane
    >>> ground = ground_plane(size=10.0)["ground"]
    >>> ground["faces"].shape, float(ground["vertices"][:, 0].max())
    ((2, 3), 5.0)
    """
    s = _checks.positive_float("size", size)
    albedo = _checks.colour("albedo", albedo)
    half = s / 2.0
    part = PartBuilder(albedo).add(grid((-half, 0, -half), (0, 0, s), (s, 0, 0), 1, 1))
    return {"ground": part.build()}


def atrium(*, target_triangles=60000, length=1200.0, width=600.0, height=500.0):
    """Return an arcaded atrium in the spirit of Crytek Sponza.

    A floor, two long side walls (z = +-width/2), two rows of columns (base,
    tapering shaft, capital) along x at z = +-0.3 width, semicircular arches
    between neighbouring columns, an upper gallery floor over each side aisle
    and red banners hanging in every other bay (for colour bleeding). The
    ends at x = +-length/2 and the top are open. Only the floor reaches the
    middle: the region ``|x|, |z| < min(length, width) / 4`` (150 mm at the
    default size) is free for a CT volume to stand in.

    The tessellation (column segments, shaft rings, arch segments, grids) is
    chosen so that the total triangle count is within 15% of
    ``target_triangles``.

    Parameters
    ----------
    target_triangles : int
        Wanted total number of triangles (about 60 000 like the Sponza model).
    length, width, height : float
        Size along x, z and y in mm.

    Returns
    -------
    dict
        Parts "floor", "walls", "columns", "arches", "gallery", "banners".

    Raises
    ------
    ValueError
        If an argument is invalid, or ``target_triangles`` cannot be met
        within 15% for this size (too small for the coarsest tessellation).

    Examples
    --------
    >>> from datasets_synthetic import atrium
    >>> scene = atrium(target_triangles=8000)
    >>> sorted(scene)
    ['arches', 'banners', 'columns', 'floor', 'gallery', 'walls']
    >>> total = sum(len(part["faces"]) for part in scene.values())
    >>> abs(total - 8000) <= 0.15 * 8000
    True
    """
    target = _checks.positive_int("target_triangles", target_triangles, maximum=5_000_000)
    length = _checks.positive_float("length", length)
    width = _checks.positive_float("width", width)
    height = _checks.positive_float("height", height)
    return build_atrium(target, length, width, height)
