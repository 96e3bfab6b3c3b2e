"""Synthetic CT volumes in Hounsfield units (HU), in millimetres.

Every generator returns a plain dict::

    {"hu": int16 array (nz, ny, nx), "spacing": (sx, sy, sz), "origin": (ox, oy, oz)}

``size`` arguments are given as (nx, ny, nz), like ``spacing``, so the array
shape is ``size`` reversed. ``origin`` is the world position of the centre of
voxel (0, 0, 0); by default the volume is centred on the world origin. Air is
-1000 HU.
"""

from __future__ import annotations

import numpy as np

from . import _checks
from ._raster import Ellipsoid, centred_origin, rasterise

AIR_HU = -1000

# Upper bounds that keep a mistyped argument from allocating gigabytes.
_MAX_VOXELS_PER_AXIS = 2048
_MAX_VOXELS = 1 << 30
_MAX_SUPERSAMPLE = 8

# The head is laid out in mm for a 192 mm cube (96 mm half side) and scaled
# uniformly to the actual box. x = left-right (+x = patient left),
# y = posterior-anterior (+y = nose), z = inferior-superior (+z = crown).
# Proportions follow a real head (about 0.82 : 1 : 0.91 for LR : AP : SI),
# scaled so the longest axis, AP, leaves a few voxels of air in the box.
_HEAD_REFERENCE_HALF_SIDE = 96.0
_HEAD = (
    # Scalp and soft tissue; the skull below leaves a 4 mm layer of it.
    Ellipsoid((0.0, 0.0, 0.0), (72.0, 88.0, 80.0), 40),
    # Cortical bone shell, 6.5 mm thick once the brain is painted inside.
    Ellipsoid((0.0, 0.0, 0.0), (68.0, 84.0, 76.0), 1100),
    # Grey matter fills the cranial cavity...
    Ellipsoid((0.0, 0.0, 0.0), (61.5, 77.5, 69.5), 38),
    # ...and white matter is the slightly darker core.
    Ellipsoid((0.0, -4.0, 6.0), (48.0, 62.0, 50.0), 33),
    # Lateral ventricles (CSF): close together in front, apart at the back,
    # like the two tilted ellipses of the classic Shepp-Logan slice.
    Ellipsoid((-13.0, 2.0, 8.0), (7.0, 26.0, 13.0), 5, yaw_deg=-18.0),
    Ellipsoid((13.0, 2.0, 8.0), (7.0, 26.0, 13.0), 5, yaw_deg=18.0),
    # Slim midline third ventricle.
    Ellipsoid((0.0, -2.0, 0.0), (2.5, 12.0, 8.0), 5),
    # A hyperdense lesion in the right frontal lobe.
    Ellipsoid((26.0, 30.0, 4.0), (8.0, 8.0, 8.0), 70),
    # Pineal-like calcification behind the third ventricle.
    Ellipsoid((0.0, -24.0, 6.0), (4.0, 4.0, 4.0), 300),
    # Three small low-contrast spots of falling size (resolution targets).
    Ellipsoid((-20.0, -52.0, -28.0), (5.0, 5.0, 5.0), 45),
    Ellipsoid((0.0, -54.0, -28.0), (3.5, 3.5, 3.5), 45),
    Ellipsoid((16.0, -52.0, -28.0), (2.5, 2.5, 2.5), 45),
)


def _volume(hu, spacing, origin):
    return {"hu": hu, "spacing": tuple(spacing), "origin": tuple(float(o) for o in origin)}


def _grid_args(size, spacing):
    size = _checks.positive_ints("size", size, maximum=_MAX_VOXELS_PER_AXIS)
    if size[0] * size[1] * size[2] > _MAX_VOXELS:
        raise ValueError(f"size must have at most {_MAX_VOXELS} voxels in all; got {size!r}")
    spacing = _checks.positive_floats("spacing", spacing)
    return size, spacing


def _scaled(shape, factor):
    return Ellipsoid(
        tuple(factor * c for c in shape.centre),
        tuple(factor * r for r in shape.radii),
        shape.hu,
        shape.yaw_deg,
    )


def shepp_logan_head(*, size=(96, 96, 96), spacing=(2.0, 2.0, 2.0), supersample=2):
    """Return a 3D Shepp-Logan-style head phantom with CT values.

    Ellipsoids in the spirit of the Kak-Slaney / Yu-Ye-Wang 3D phantom, with
    Hounsfield values: air -1000, scalp 40, a cortical skull shell 1100
    (6.5 mm thick at the default size), grey matter 38, white matter 33,
    ventricles (CSF) 5, a 70 HU lesion, a 300 HU calcification and three
    small 45 HU spots. Axes: x left-right, y posterior-anterior (+y towards
    the face), z inferior-superior (+z towards the crown).

    The head is designed for a 192 mm cube (about 144 x 176 x 160 mm, LR x AP
    x SI) and scaled uniformly to fit the smallest side of the actual box.

    Parameters
    ----------
    size : sequence of 3 int
        Voxel counts (nx, ny, nz).
    spacing : sequence of 3 float
        Voxel size (sx, sy, sz) in mm.
    supersample : int
        Sub-samples per voxel and axis; edges are averaged over
        ``supersample**3`` samples (partial volume). 1 samples voxel centres.

    Returns
    -------
    dict
        ``hu`` (int16, shape (nz, ny, nx)), ``spacing`` and ``origin``
        (centre of voxel 0, in mm; the head is centred on the world origin).

    Examples
    --------
    >>> from datasets_synthetic import shepp_logan_head
    >>> head = shepp_logan_head(size=(24, 24, 24), spacing=(8.0, 8.0, 8.0))
    >>> head["hu"].shape, head["hu"].dtype
    ((24, 24, 24), dtype('int16'))
    >>> int(head["hu"][0, 0, 0])  # a corner of the box is air
    -1000
    >>> head["origin"]
    (-92.0, -92.0, -92.0)
    """
    size, spacing = _grid_args(size, spacing)
    supersample = _checks.positive_int("supersample", supersample, maximum=_MAX_SUPERSAMPLE)
    half_sides = [n * s / 2.0 for n, s in zip(size, spacing)]
    factor = min(half_sides) / _HEAD_REFERENCE_HALF_SIDE
    shapes = [_scaled(shape, factor) for shape in _HEAD]
    origin = centred_origin(size, spacing)
    hu = rasterise(size, spacing, origin, AIR_HU, shapes, supersample)
    return _volume(hu, spacing, origin)


def sphere_shell(
    *,
    size=(64, 64, 64),
    spacing=(1.0, 1.0, 1.0),
    outer_radius=28.0,
    thickness=3.0,
    hu_shell=1000,
    hu_inside=0,
    hu_outside=-1000,
    supersample=2,
):
    """Return a hollow sphere shell centred on the world origin (thin-wall test).

    Parameters
    ----------
    size : sequence of 3 int
        Voxel counts (nx, ny, nz).
    spacing : sequence of 3 float
        Voxel size (sx, sy, sz) in mm.
    outer_radius : float
        Outer radius of the shell in mm. Parts outside the box are cut off.
    thickness : float
        Wall thickness in mm, ``0 < thickness < outer_radius``.
    hu_shell, hu_inside, hu_outside : float
        HU of the wall, of the cavity and of the surroundings.
    supersample : int
        Sub-samples per voxel and axis for partial-volume edges.

    Returns
    -------
    dict
        ``hu`` (int16, shape (nz, ny, nx)), ``spacing`` and ``origin``.

    Examples
    --------
    >>> from datasets_synthetic import sphere_shell
    >>> ball = sphere_shell(size=(16, 16, 16), outer_radius=7.0, thickness=2.0)
    >>> ball["hu"].shape
    (16, 16, 16)
    >>> int(ball["hu"][0, 0, 0]), int(ball["hu"][8, 8, 8])  # outside, cavity
    (-1000, 0)
    """
    size, spacing = _grid_args(size, spacing)
    outer_radius = _checks.positive_float("outer_radius", outer_radius)
    thickness = _checks.positive_float("thickness", thickness)
    if thickness >= outer_radius:
        raise ValueError(
            f"thickness must be smaller than outer_radius ({outer_radius!r}); got {thickness!r}"
        )
    hu_shell = _checks.hu("hu_shell", hu_shell)
    hu_inside = _checks.hu("hu_inside", hu_inside)
    hu_outside = _checks.hu("hu_outside", hu_outside)
    supersample = _checks.positive_int("supersample", supersample, maximum=_MAX_SUPERSAMPLE)
    inner_radius = outer_radius - thickness
    shapes = [
        Ellipsoid((0.0, 0.0, 0.0), (outer_radius,) * 3, hu_shell),
        Ellipsoid((0.0, 0.0, 0.0), (inner_radius,) * 3, hu_inside),
    ]
    origin = centred_origin(size, spacing)
    hu = rasterise(size, spacing, origin, hu_outside, shapes, supersample)
    return _volume(hu, spacing, origin)


def step_wedge(
    *,
    steps=(-500, 0, 200, 500, 1000, 2000),
    step_size=(8, 32, 32),
    spacing=(1.0, 1.0, 1.0),
):
    """Return blocks of constant HU placed side by side along x.

    Values are exact (no smoothing), which makes this the calibration target
    for transfer functions and HU-to-density mappings.

    Parameters
    ----------
    steps : sequence of float
        HU of each block, from low x to high x.
    step_size : sequence of 3 int
        Voxels per block along (x, y, z).
    spacing : sequence of 3 float
        Voxel size (sx, sy, sz) in mm.

    Returns
    -------
    dict
        ``hu`` (int16, shape (nz, ny, nx) with ``nx = len(steps) * step_size[0]``),
        ``spacing``, ``origin`` (volume centred on the world origin) and
        ``steps``: a list of ``(hu, x_begin, x_end)`` voxel index ranges,
        ``x_end`` exclusive.

    Examples
    --------
    >>> from datasets_synthetic import step_wedge
    >>> wedge = step_wedge(steps=[0, 1000], step_size=[2, 3, 4])
    >>> wedge["hu"].shape
    (4, 3, 4)
    >>> wedge["hu"][0, 0].tolist()
    [0, 0, 1000, 1000]
    >>> wedge["steps"]
    [(0, 0, 2), (1000, 2, 4)]
    """
    try:
        values = list(steps)
    except TypeError:
        values = []
    if not values:
        raise ValueError(f"steps must be a non-empty list of HU values; got {steps!r}")
    values = [_checks.hu(f"steps[{i}]", v) for i, v in enumerate(values)]
    step_size = _checks.positive_ints("step_size", step_size, maximum=_MAX_VOXELS_PER_AXIS)
    spacing = _checks.positive_floats("spacing", spacing)
    wx, wy, wz = step_size
    nx = wx * len(values)
    if nx > _MAX_VOXELS_PER_AXIS:
        raise ValueError(
            f"steps and step_size give {nx} voxels along x; "
            f"expected at most {_MAX_VOXELS_PER_AXIS}"
        )
    row = np.repeat(np.asarray(values, dtype=np.int16), wx)
    hu = np.broadcast_to(row, (wz, wy, nx)).copy()
    table = [(v, i * wx, (i + 1) * wx) for i, v in enumerate(values)]
    volume = _volume(hu, spacing, centred_origin((nx, wy, wz), spacing))
    volume["steps"] = table
    return volume


def homogeneous_box(*, size=(16, 16, 16), spacing=(1.0, 1.0, 1.0), hu=0):
    """Return a volume whose every voxel has the same HU.

    The volume's bounding box is the box itself, so a ray's transmittance is
    ``exp(-mu * chord length)`` exactly: the reference for analytic tests.

    Parameters
    ----------
    size : sequence of 3 int
        Voxel counts (nx, ny, nz).
    spacing : sequence of 3 float
        Voxel size (sx, sy, sz) in mm.
    hu : float
        The HU of every voxel.

    Returns
    -------
    dict
        ``hu`` (int16, shape (nz, ny, nx)), ``spacing`` and ``origin``.

    Examples
    --------
    >>> from datasets_synthetic import homogeneous_box
    >>> box = homogeneous_box(size=(4, 3, 2), spacing=(1.0, 1.0, 2.0), hu=50)
    >>> box["hu"].shape, int(box["hu"].min()), int(box["hu"].max())
    ((2, 3, 4), 50, 50)
    >>> box["origin"]
    (-1.5, -1.0, -1.0)
    """
    size, spacing = _grid_args(size, spacing)
    value = _checks.hu("hu", hu)
    nx, ny, nz = size
    grid = np.full((nz, ny, nx), value, dtype=np.int16)
    return _volume(grid, spacing, centred_origin(size, spacing))
