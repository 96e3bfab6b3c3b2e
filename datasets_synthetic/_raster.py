"""Anti-aliased rasterisation of ellipsoids onto a voxel grid.

Each voxel is the mean of ``supersample**3`` point samples, which mimics the
partial-volume effect of a real scanner. Ellipsoids are painted in order and a
later one overwrites an earlier one at each sample, so nested shells (scalp,
skull, brain) are simply listed from the outside in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Sub-samples per slab (about 4 MB of float32): bounds memory at any grid size.
_SLAB_SAMPLES = 1 << 20


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid in mm, optionally turned by ``yaw_deg`` about the z axis.

    ``yaw_deg`` turns the local x axis towards +y (counter-clockwise seen from
    +z). Points with ``(u/a)^2 + (v/b)^2 + (w/c)^2 <= 1`` in the local frame
    receive ``hu``.
    """

    centre: tuple[float, float, float]
    radii: tuple[float, float, float]
    hu: float
    yaw_deg: float = 0.0

    def half_extent(self):
        """World-axis half sizes of the bounding box."""
        a, b, c = self.radii
        t = math.radians(self.yaw_deg)
        hx = math.hypot(a * math.cos(t), b * math.sin(t))
        hy = math.hypot(a * math.sin(t), b * math.cos(t))
        return hx, hy, c


def centred_origin(size, spacing):
    """Origin (centre of voxel 0) that puts the grid centre on the world origin."""
    # Adding 0.0 turns the -0.0 of a one-voxel axis into 0.0.
    return tuple(-(n - 1) / 2.0 * s + 0.0 for n, s in zip(size, spacing))


def _sample_axis(n, spacing, origin, ss):
    """World coordinates of the ``n * ss`` sub-samples along one axis."""
    offsets = ((np.arange(ss) + 0.5) / ss - 0.5) * spacing
    centres = origin + np.arange(n) * spacing
    return (centres[:, None] + offsets[None, :]).ravel()


def _index_range(coords, lo, hi):
    """Half-open index range of the sorted ``coords`` inside [lo, hi]."""
    return int(np.searchsorted(coords, lo, "left")), int(np.searchsorted(coords, hi, "right"))


def _paint(values, xs, ys, zs, shape):
    """Overwrite the samples of ``values`` (z, y, x) that lie inside ``shape``."""
    hx, hy, hz = shape.half_extent()
    cx, cy, cz = shape.centre
    i0, i1 = _index_range(xs, cx - hx, cx + hx)
    j0, j1 = _index_range(ys, cy - hy, cy + hy)
    k0, k1 = _index_range(zs, cz - hz, cz + hz)
    if i0 >= i1 or j0 >= j1 or k0 >= k1:
        return
    # Work on the bounding sub-block only: small features stay cheap.
    dx = (xs[i0:i1] - cx)[None, :]
    dy = (ys[j0:j1] - cy)[:, None]
    dz = (zs[k0:k1] - cz)[:, None, None]
    a, b, c = shape.radii
    t = math.radians(shape.yaw_deg)
    u = (dx * math.cos(t) + dy * math.sin(t)) / a
    v = (dy * math.cos(t) - dx * math.sin(t)) / b
    inside = (u * u + v * v)[None, :, :] + (dz / c) ** 2 <= 1.0
    values[k0:k1, j0:j1, i0:i1][inside] = shape.hu


def rasterise(size, spacing, origin, background, shapes, supersample):
    """Average ``supersample**3`` samples per voxel of the painted ``shapes``.

    Parameters are in (x, y, z) order; the result is int16 of shape (nz, ny, nx).
    """
    nx, ny, nz = size
    sx, sy, sz = spacing
    ss = supersample
    xs = _sample_axis(nx, sx, origin[0], ss)
    ys = _sample_axis(ny, sy, origin[1], ss)
    out = np.empty((nz, ny, nx), dtype=np.int16)
    layers = max(1, _SLAB_SAMPLES // (xs.size * ys.size * ss))
    for k_start in range(0, nz, layers):
        k_stop = min(nz, k_start + layers)
        zs = _sample_axis(k_stop - k_start, sz, origin[2] + k_start * sz, ss)
        values = np.full((zs.size, ys.size, xs.size), background, dtype=np.float32)
        for shape in shapes:
            _paint(values, xs, ys, zs, shape)
        blocks = values.reshape(k_stop - k_start, ss, ny, ss, nx, ss)
        out[k_start:k_stop] = np.rint(blocks.mean(axis=(1, 3, 5)))
    return out
