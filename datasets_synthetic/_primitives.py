"""Triangle-mesh building blocks: grids, surfaces of revolution, part assembly.

Winding rule used throughout: the geometric normal (v1 - v0) x (v2 - v0) points
to the side the surface is meant to be seen from.
"""

from __future__ import annotations

import numpy as np


def grid(corner, edge_u, edge_v, nu, nv):
    """Split the parallelogram ``corner + s*edge_u + t*edge_v`` into nu x nv quads.

    Returns (vertices, faces); the normals point along ``edge_u x edge_v``.
    """
    corner, edge_u, edge_v = (np.asarray(a, dtype=np.float64) for a in (corner, edge_u, edge_v))
    s = np.linspace(0.0, 1.0, nu + 1)
    t = np.linspace(0.0, 1.0, nv + 1)
    vertices = corner + s[:, None, None] * edge_u + t[None, :, None] * edge_v
    index = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a = index[:-1, :-1].ravel()
    b = index[1:, :-1].ravel()
    c = index[1:, 1:].ravel()
    d = index[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return vertices.reshape(-1, 3), faces


def strip(inner, outer):
    """Triangulate the band between two polylines of equal length.

    Triangles are wound like the quad (inner[k], outer[k], outer[k+1], inner[k+1]).
    """
    inner = np.asarray(inner, dtype=np.float64)
    outer = np.asarray(outer, dtype=np.float64)
    n = len(inner)
    k = np.arange(n - 1)
    faces = np.concatenate(
        [np.stack([k, n + k, n + k + 1], 1), np.stack([k, n + k + 1, k + 1], 1)]
    )
    return np.concatenate([inner, outer]), faces


def lathe(radii, heights, segments, centre):
    """Revolve the profile (radius, height) about a vertical axis through ``centre``.

    The profile runs from bottom to top; each profile edge becomes a ring of
    ``2 * segments`` triangles whose normals point to the profile's right-hand
    side (outwards for a rising profile, upwards for one moving inwards). A
    last point with radius 0 closes the top with a fan of ``segments``
    triangles instead of a degenerate ring.
    """
    radii = np.asarray(radii, dtype=np.float64)
    heights = np.asarray(heights, dtype=np.float64)
    closed_top = radii[-1] == 0.0
    ring_r, ring_h = (radii[:-1], heights[:-1]) if closed_top else (radii, heights)
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    cx, cy, cz = centre
    # Angle runs from +x towards -z so that the ring winding faces outwards.
    xs = cx + ring_r[:, None] * np.cos(phi)[None, :]
    zs = cz - ring_r[:, None] * np.sin(phi)[None, :]
    ys = np.broadcast_to(cy + ring_h[:, None], xs.shape)
    vertices = np.stack([xs, ys, zs], -1).reshape(-1, 3)
    rings = len(ring_r)
    index = np.arange(rings * segments).reshape(rings, segments)
    nxt = np.roll(index, -1, axis=1)
    a, b = index[:-1].ravel(), nxt[:-1].ravel()
    c, d = nxt[1:].ravel(), index[1:].ravel()
    faces = [np.stack([a, b, c], 1), np.stack([a, c, d], 1)]
    if closed_top:
        apex = len(vertices)
        vertices = np.vstack([vertices, [cx, cy + heights[-1], cz]])
        top, top_next = index[-1], nxt[-1]
        faces.append(np.stack([top, top_next, np.full(segments, apex)], 1))
    return vertices, np.concatenate(faces)


class PartBuilder:
    """Collects (vertices, faces) pieces of one named part."""

    def __init__(self, albedo, emission=(0.0, 0.0, 0.0)):
        self.albedo = tuple(float(c) for c in albedo)
        self.emission = tuple(float(c) for c in emission)
        self._vertices = []
        self._faces = []
        self._count = 0

    def add(self, piece, flip=False):
        """Append a (vertices, faces) piece; ``flip`` reverses its winding."""
        vertices, faces = piece
        faces = np.asarray(faces)
        if flip:
            faces = faces[:, ::-1]
        self._faces.append(faces + self._count)
        self._vertices.append(np.asarray(vertices, dtype=np.float64))
        self._count += len(vertices)
        return self

    def build(self):
        """Return the part dict with float32 vertices and int32 faces."""
        return {
            "vertices": np.concatenate(self._vertices).astype(np.float32),
            "faces": np.concatenate(self._faces).astype(np.int32),
            "albedo": self.albedo,
            "emission": self.emission,
        }
