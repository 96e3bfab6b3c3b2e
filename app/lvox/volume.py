"""Volume: a CT scan in Hounsfield units, placed in the world by ``world_from_voxel``.

``hu`` has shape (nz, ny, nx): x is the fastest axis. Voxel (i, j, k) has its centre at
``world_from_voxel @ (i, j, k, 1)`` (DICOM convention: positions are voxel centres), so the
scan covers voxel coordinates [-0.5, n - 0.5] on each axis. Units are millimetres.

Examples
--------
>>> import numpy as np
>>> v = Volume.from_spacing(np.zeros((4, 5, 6), np.int16), spacing=(0.5, 0.5, 2.0))
>>> v.dims, v.spacing.tolist()
((6, 5, 4), [0.5, 0.5, 2.0])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lvox.errors import LoadError

#: The HU of air, given to voxels without data: outside a scan's field of view or reconstruction
#: circle, padding, and NaN/Inf values.
AIR_HU = -1000
#: Longest voxel edge lvox accepts (1 km): anything longer is a damaged header, and float32 math
#: on it would overflow.
MAX_VOXEL_MM = 1e6
#: Farthest volume origin lvox accepts from the world origin (1000 km).
MAX_WORLD_MM = 1e9
#: Shortest voxel edge lvox accepts (1 nm): shorter ones underflow the core's float32 inverse.
MIN_VOXEL_MM = 1e-6


def world_from_voxel_problem(m, what: str = "world_from_voxel") -> str | None:
    """Why an affine 4x4 cannot place a volume in lvox's float32 core (None when it can): each voxel
    step must be finite and at most MAX_VOXEL_MM long, the origin within MAX_WORLD_MM, and the axes
    must not collapse (the determinant, relative to the steps' lengths, above 1e-9 — the same rule
    the core applies).

    Examples
    --------
    >>> world_from_voxel_problem(np.diag([1e-300, 1.0, 1.0, 1.0]))
    'world_from_voxel is singular (a zero spacing or collapsed axes)'
    >>> world_from_voxel_problem(np.diag([0.01, 0.01, 0.01, 1.0])) is None
    True
    """
    m = np.asarray(m, dtype=np.float64)
    with np.errstate(over="ignore"):  # a step of 1e300 squares to inf: refused below, not warned about
        steps = np.linalg.norm(m[:3, :3], axis=0)
    if not (steps <= MAX_VOXEL_MM).all():
        return f"{what}: axis scales {steps.tolist()} (mm per voxel) go beyond {MAX_VOXEL_MM:g} (a damaged header?)"
    if not (np.abs(m[:3, 3]) <= MAX_WORLD_MM).all():
        return f"{what}: origin {m[:3, 3].tolist()} mm is beyond {MAX_WORLD_MM:g} mm (a damaged header?)"
    # Relative to the steps' lengths, so a fine but valid grid (0.01 mm voxels) is not "singular".
    if not steps.min() > MIN_VOXEL_MM or not abs(np.linalg.det(m[:3, :3])) >= 1e-9 * float(np.prod(steps)):
        return f"{what} is singular (a zero spacing or collapsed axes)"
    return None


def affine_from_spacing(spacing, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """``world_from_voxel`` for an axis-aligned grid: a scale by spacing, then a shift to origin.

    Examples
    --------
    >>> affine_from_spacing((1, 2, 3), (10, 0, 0)) @ [1, 1, 1, 1]
    array([11.,  2.,  3.,  1.])
    """
    m = np.eye(4)
    m[0, 0], m[1, 1], m[2, 2] = (float(s) for s in spacing)
    m[:3, 3] = [float(o) for o in origin]
    return m


@dataclass
class Volume:
    """HU voxels (int16 or float32, shape (nz, ny, nx)) and their placement.

    Examples
    --------
    >>> import numpy as np
    >>> v = Volume(np.full((2, 2, 2), 40, np.int16), np.eye(4))
    >>> v.nbytes, v.world_bounds()[1].tolist()
    (16, [1.5, 1.5, 1.5])
    """

    hu: np.ndarray
    world_from_voxel: np.ndarray
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        hu = np.asarray(self.hu)
        if hu.ndim != 3 or min(hu.shape) < 1:
            raise LoadError(f"volume must be a non-empty 3D array (nz, ny, nx), got shape {hu.shape}")
        if hu.dtype != np.int16 and hu.dtype != np.float32:
            if np.issubdtype(hu.dtype, np.integer) and hu.size and hu.min() >= -32768 and hu.max() <= 32767:
                hu = hu.astype(np.int16)
            elif np.issubdtype(hu.dtype, np.number) and not np.issubdtype(hu.dtype, np.complexfloating):
                hu = hu.astype(np.float32)
            else:
                raise LoadError(f"volume values must be numbers, got dtype {hu.dtype}")
        if hu.dtype == np.float32 and not np.isfinite(hu).all():
            raise LoadError("volume contains NaN or infinite values")
        self.hu = np.ascontiguousarray(hu)
        m = np.asarray(self.world_from_voxel, dtype=np.float64)
        if m.shape != (4, 4) or not np.isfinite(m).all():
            raise LoadError("world_from_voxel must be a finite 4x4 matrix")
        if not np.allclose(m[3], [0, 0, 0, 1]):
            raise LoadError("world_from_voxel must be affine (last row 0 0 0 1)")
        problem = world_from_voxel_problem(m)
        if problem:
            raise LoadError(problem)
        self.world_from_voxel = m

    @classmethod
    def from_spacing(cls, hu, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), metadata=None) -> "Volume":
        """An axis-aligned volume; ``origin`` is the world position of voxel (0, 0, 0)'s centre.

        Examples
        --------
        >>> import numpy as np
        >>> Volume.from_spacing(np.zeros((1, 1, 3), np.int16), (2, 2, 2), (-2, 0, 0)).world_bounds()[0].tolist()
        [-3.0, -1.0, -1.0]
        """
        return cls(hu, affine_from_spacing(spacing, origin), dict(metadata or {}))

    @property
    def dims(self) -> tuple[int, int, int]:
        """(nx, ny, nz).

        Examples
        --------
        >>> import numpy as np
        >>> Volume(np.zeros((3, 2, 1), np.int16), np.eye(4)).dims
        (1, 2, 3)
        """
        nz, ny, nx = self.hu.shape
        return nx, ny, nz

    @property
    def spacing(self) -> np.ndarray:
        """World length [mm] of one voxel step along i, j and k.

        Examples
        --------
        >>> import numpy as np
        >>> Volume.from_spacing(np.zeros((1, 1, 1), np.int16), (0.7, 0.7, 2.5)).spacing.round(3).tolist()
        [0.7, 0.7, 2.5]
        """
        return np.linalg.norm(self.world_from_voxel[:3, :3], axis=0)

    @property
    def nbytes(self) -> int:
        """Bytes of the voxel array.

        Examples
        --------
        >>> import numpy as np
        >>> Volume(np.zeros((2, 2, 2), np.float32), np.eye(4)).nbytes
        32
        """
        return int(self.hu.nbytes)

    def world_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corners of the world-space box that holds the scan.

        Examples
        --------
        >>> import numpy as np
        >>> lo, hi = Volume.from_spacing(np.zeros((2, 2, 2), np.int16)).world_bounds()
        >>> lo.tolist(), hi.tolist()
        ([-0.5, -0.5, -0.5], [1.5, 1.5, 1.5])
        """
        nx, ny, nz = self.dims
        corners = np.array([[x, y, z, 1.0] for x in (-0.5, nx - 0.5) for y in (-0.5, ny - 0.5) for z in (-0.5, nz - 0.5)])
        world = corners @ self.world_from_voxel.T
        return world[:, :3].min(axis=0), world[:, :3].max(axis=0)
