"""Mesh: a triangle mesh with one Lambertian material.

Examples
--------
>>> import numpy as np
>>> m = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]))
>>> m.vertices.dtype.name, m.faces.dtype.name, m.triangle_count
('float32', 'int32', 1)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lvox.errors import LoadError


@dataclass
class Mesh:
    """Vertices (N, 3) float32, faces (M, 3) int32 indices, albedo and emission RGB.

    Emission is one-sided: toward the winding normal (v1 - v0) x (v2 - v0).

    Examples
    --------
    >>> import numpy as np
    >>> Mesh(np.zeros((3, 3)), np.array([[0, 1, 3]]))
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: mesh 'mesh': face indices must be in [0, 3), got 0..3
    """

    vertices: np.ndarray
    faces: np.ndarray
    albedo: tuple[float, float, float] = (0.8, 0.8, 0.8)
    emission: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "mesh"
    #: What the loader found and did (source file, triangles removed or re-wound, ...).
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        v = np.ascontiguousarray(self.vertices, dtype=np.float32)
        f = np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3:
            raise LoadError(f"mesh {self.name!r}: vertices must be an (N, 3) array, got shape {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise LoadError(f"mesh {self.name!r}: faces must be an (M, 3) array, got shape {f.shape}")
        if f.size and not np.issubdtype(f.dtype, np.integer):
            raise LoadError(f"mesh {self.name!r}: faces must hold integer indices, got dtype {f.dtype}")
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise LoadError(f"mesh {self.name!r}: face indices must be in [0, {len(v)}), got {f.min()}..{f.max()}")
        self.vertices = v
        self.faces = np.ascontiguousarray(f, dtype=np.int32)
        self.albedo = tuple(float(c) for c in self.albedo)
        self.emission = tuple(float(c) for c in self.emission)

    @property
    def triangle_count(self) -> int:
        """Number of triangles.

        Examples
        --------
        >>> import numpy as np
        >>> Mesh(np.zeros((3, 3)), np.zeros((0, 3), np.int32)).triangle_count
        0
        """
        return int(len(self.faces))

    def transformed(self, world_from_object: np.ndarray) -> "Mesh":
        """A copy with vertices mapped by a 4x4 affine transform.

        Examples
        --------
        >>> import numpy as np
        >>> m = Mesh(np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]]), np.array([[0, 1, 2]]))
        >>> t = np.eye(4); t[:3, 3] = (10, 0, 0)
        >>> m.transformed(t).vertices[0].tolist()
        [11.0, 0.0, 0.0]
        """
        m = np.asarray(world_from_object, dtype=np.float64)
        v = self.vertices.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        return Mesh(v, self.faces, self.albedo, self.emission, self.name, dict(self.metadata))
