"""Volume: a CT scan in Hounsfield units, placed in the world by ``world_from_voxel``.

``hu`` has shape (nz, ny, nx): x is the fastest axis. Voxel (i, j, k) has its centre at
``world_from_voxel @ (i, j, k, 1)`` (DICOM convention: positions are voxel centres), so the
scan covers voxel coordinates [-0.5, n - 0.5] on each axis. Units are millimetres.

Besides HU scans, a volume may be

- *pre-classified*: ``classified`` is True and ``hu`` holds the extinction sigma_t itself [1/mm,
  float32, >= 0], with ``albedo`` the per-voxel RGB single-scattering albedo. Both are interpolated
  trilinearly after classification (as Mitsuba's ``gridvolume``); the scene classifies ``hu`` with
  the identity ramp (:meth:`lvox.transfer.TransferFunction.identity`).
- a *colour volume* (an RGB voxel grid such as photographic cryosection data): ``hu`` holds the
  colour's Rec. 709 luminance in [0, 1] (:data:`LUMINANCE_WEIGHTS`), classified by a transfer
  function on luminance for sigma_t, and ``albedo`` is the colour itself (see :meth:`Volume.from_colour`).

``albedo``, where present, has shape (nz, ny, nx, 3), float32 in [0, 1], x fastest as ``hu``.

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
#: Rec. 709 luminance weights: a colour volume's scalar (what its transfer function classifies).
LUMINANCE_WEIGHTS = (0.2126, 0.7152, 0.0722)


def colour_to_albedo(rgb, what: str = "colour") -> np.ndarray:
    """An RGB voxel grid (nz, ny, nx, 3) as float32 albedo in [0, 1]: unsigned integers are scaled
    by their type's maximum (uint8 by 255, uint16 by 65535), floats are taken as they are and must be
    finite and within [0, 1]. A LoadError names ``what`` and the problem.

    Examples
    --------
    >>> colour_to_albedo(np.full((1, 1, 1, 3), 255, np.uint8)).tolist()
    [[[[1.0, 1.0, 1.0]]]]
    >>> colour_to_albedo(np.full((1, 1, 1, 3), 2.0))
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: colour: values must be within [0, 1] (found 2 to 2)
    """
    a = np.asarray(rgb)
    if a.ndim != 4 or a.shape[3] != 3 or min(a.shape) < 1:
        raise LoadError(f"{what}: expected a non-empty (nz, ny, nx, 3) RGB array, got shape {a.shape}")
    if a.dtype.kind == "u":
        return np.ascontiguousarray(a, dtype=np.float32) / np.float32(np.iinfo(a.dtype).max)
    if a.dtype.kind == "b" or a.dtype.kind == "i":
        raise LoadError(f"{what}: signed integer colours ({a.dtype}) are ambiguous; give uint8, uint16 or floats "
                        "in [0, 1]")
    if a.dtype.kind != "f":
        raise LoadError(f"{what}: values must be numbers, got dtype {a.dtype}")
    a = np.ascontiguousarray(a, dtype=np.float32)
    if not np.isfinite(a).all():
        raise LoadError(f"{what}: contains NaN or infinite values")
    lo, hi = float(a.min()), float(a.max())
    if lo < 0.0 or hi > 1.0:
        raise LoadError(f"{what}: values must be within [0, 1] (found {lo:g} to {hi:g})")
    return a


def downsample_classified(sigma_t: np.ndarray, albedo: np.ndarray, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """Block-averages a pre-classified grid by ``factor``: sigma_t is averaged, the albedo is the
    block's sigma_s over its sigma_t (the plain mean where the block is empty), so the scattering
    the block holds is kept. Partial edge blocks average what they have.

    Examples
    --------
    >>> s = np.array([[[1.0, 3.0]]], np.float32); a = np.array([[[[1, 1, 1], [0, 0, 0]]]], np.float32)
    >>> st, al = downsample_classified(s, a, 2)
    >>> float(st[0, 0, 0]), al[0, 0, 0].tolist()
    (2.0, [0.25, 0.25, 0.25])
    """
    from lvox.io.memory import downsample_blocks

    st = downsample_blocks(np.asarray(sigma_t, np.float32), factor)[0]
    scattering = [downsample_blocks(albedo[..., c] * sigma_t, factor)[0] for c in range(3)]
    mean = [downsample_blocks(np.ascontiguousarray(albedo[..., c]), factor)[0] for c in range(3)]
    with np.errstate(invalid="ignore", divide="ignore"):
        al = np.stack([np.where(st > 0, s / np.where(st > 0, st, 1), m) for s, m in zip(scattering, mean)], axis=-1)
    return np.ascontiguousarray(st, np.float32), np.ascontiguousarray(np.clip(al, 0.0, 1.0), np.float32)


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
    """HU voxels (int16 or float32, shape (nz, ny, nx)) and their placement; optionally a per-voxel
    RGB ``albedo`` (nz, ny, nx, 3), and ``classified`` when ``hu`` holds sigma_t [1/mm] itself (see
    the module's notes on pre-classified and colour volumes).

    Examples
    --------
    >>> import numpy as np
    >>> v = Volume(np.full((2, 2, 2), 40, np.int16), np.eye(4))
    >>> v.nbytes, v.world_bounds()[1].tolist()
    (16, [1.5, 1.5, 1.5])
    >>> c = Volume(np.full((1, 1, 2), 0.1, np.float32), np.eye(4), albedo=np.ones((1, 1, 2, 3)), classified=True)
    >>> c.nbytes, c.albedo.dtype.name
    (32, 'float32')
    """

    hu: np.ndarray
    world_from_voxel: np.ndarray
    metadata: dict = field(default_factory=dict)
    albedo: np.ndarray | None = None
    classified: bool = False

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
        if self.classified:
            hu = hu.astype(np.float32, copy=False)
            if not np.isfinite(hu).all():
                raise LoadError("sigma_t contains NaN or infinite values")
            if hu.size and float(hu.min()) < 0.0:
                raise LoadError(f"sigma_t must be >= 0 1/mm (found {float(hu.min()):g})")
        self.hu = np.ascontiguousarray(hu)
        if self.albedo is not None:
            a = np.asarray(self.albedo)
            if a.shape != (*hu.shape, 3):
                raise LoadError(f"albedo has shape {a.shape}, expected {(*hu.shape, 3)} (the voxels' (nz, ny, nx) "
                                "and 3 channels)")
            if a.dtype.kind != "f":
                raise LoadError(f"albedo must hold floats in [0, 1], got dtype {a.dtype}")
            a = np.ascontiguousarray(a, dtype=np.float32)
            if not np.isfinite(a).all():
                raise LoadError("albedo contains NaN or infinite values")
            if a.size and (float(a.min()) < 0.0 or float(a.max()) > 1.0):
                raise LoadError(f"albedo must be within [0, 1] (found {float(a.min()):g} to {float(a.max()):g})")
            self.albedo = a
        elif self.classified:
            raise LoadError("a pre-classified volume (sigma_t) needs an albedo grid")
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

    @classmethod
    def from_colour(cls, rgb, world_from_voxel, metadata=None) -> "Volume":
        """A colour volume from an RGB voxel grid (nz, ny, nx, 3): ``albedo`` is the colour (see
        :func:`colour_to_albedo` for the types and their scaling) and ``hu`` its Rec. 709 luminance in
        [0, 1], which the volume's transfer function classifies into sigma_t.

        Examples
        --------
        >>> rgb = np.zeros((1, 1, 2, 3), np.uint8); rgb[0, 0, 1] = (255, 0, 0)
        >>> v = Volume.from_colour(rgb, np.eye(4))
        >>> [round(float(x), 4) for x in v.hu.ravel()], v.albedo[0, 0, 1].tolist(), v.classified
        ([0.0, 0.2126], [1.0, 0.0, 0.0], False)
        """
        albedo = colour_to_albedo(rgb)
        luminance = np.clip(albedo @ np.asarray(LUMINANCE_WEIGHTS, np.float32), 0.0, 1.0).astype(np.float32)
        return cls(luminance, world_from_voxel, dict(metadata or {}), albedo=albedo)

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
        """Bytes of the voxel array (and of the albedo grid, where there is one).

        Examples
        --------
        >>> import numpy as np
        >>> Volume(np.zeros((2, 2, 2), np.float32), np.eye(4)).nbytes
        32
        """
        return int(self.hu.nbytes) + (int(self.albedo.nbytes) if self.albedo is not None else 0)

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
