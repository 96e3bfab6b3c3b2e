"""VTK image data (.vti, and legacy .vtk STRUCTURED_POINTS), read through :mod:`lvox.io._vtk`.

A .vti may instead hold a *pre-classified* volume: data arrays (point data, or cell data) named
``sigma_t`` (or ``density``: extinction in 1/mm, >= 0, one component) and ``albedo`` (three
components in [0, 1]); or a *colour volume*: a scalar array of three components (uint8/uint16 scaled
by the type's maximum, floats in [0, 1]). :func:`load_vti_classified` reads both (``lvox.io.load``
picks it by the arrays).
"""

from __future__ import annotations

import mmap
import re
from pathlib import Path

import numpy as np

from lvox.errors import LoadError
from lvox.io.formats._common import (
    block_averaged_colour,
    block_averaged_world,
    classified_options,
    _check_counts,
    _check_dtype,
    _check_numbers,
    _check_world,
    _open_file,
    _Source,
    _whole,
)

# --------------------------------------------------------------------------------------------------
# VTK image data (through lvox.io._vtk, the readers' only door to VTK)


_VTI_NUMBERS = {"WholeExtent": (6, True), "Extent": (6, True), "Origin": (3, False), "Spacing": (3, False),
                "Direction": (9, False)}  # attribute -> (count, whole numbers)
_VTI_TAG = re.compile(rb"<(ImageData|Piece)\b([^>]*)>")


def _check_vti_attributes(path: Path) -> None:
    """The placement attributes of a VTK XML image's ImageData and Piece tags, checked before VTK
    (which reads a damaged number as 0) and lvox's own block check see them."""
    with _open_file(path) as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
        end = buf.find(b"<AppendedData")  # the raw data after it may hold anything
        for tag in _VTI_TAG.finditer(buf, 0, end if end >= 0 else len(buf)):
            element = tag.group(1).decode()
            for key, value in re.findall(rb'(\w+)\s*=\s*"([^"]*)"', tag.group(2)):
                key, value = key.decode(), value.decode("latin-1")
                if key not in _VTI_NUMBERS:
                    continue
                count, whole = _VTI_NUMBERS[key]
                _check_words(value.split(), f"VTK {element} {key}", path, count=count, whole=whole,
                             spacing=key == "Spacing", signed=True)


def _check_legacy_vtk_fields(path: Path) -> None:
    """The DIMENSIONS, SPACING (or ASPECT_RATIO) and ORIGIN lines of a legacy STRUCTURED_POINTS file."""
    with _open_file(path) as fh:
        head = fh.read(4096)
    data = re.search(rb"(?mi)^[ \t]*(POINT_DATA|CELL_DATA)\b", head)
    head = head[: data.start()] if data else head  # the placement lines come before the data
    for line in re.finditer(rb"(?mi)^[ \t]*(DIMENSIONS|SPACING|ASPECT_RATIO|ORIGIN)\b([^\n]*)", head):
        key, words = line.group(1).decode().upper(), line.group(2).decode("latin-1").split()
        _check_words(words, f"VTK {key}", path, count=3, whole=key == "DIMENSIONS", spacing=key != "ORIGIN",
                     signed=False)


def _check_words(words: list[str], field: str, path: Path, *, count: int, whole: bool, spacing: bool,
                 signed: bool) -> None:
    """A header field of ``count`` whole numbers (of at most 9 digits), or of finite placement numbers."""
    value = " ".join(words)[:60]
    if whole:
        pattern = r"[+-]?\d{1,9}" if signed else r"\d{1,9}"
        if len(words) != count or not all(re.fullmatch(pattern, w) for w in words):
            raise LoadError(f"{field} = {value!r}: expected {count} whole numbers", path=path)
        return
    try:
        numbers = [float(w) for w in words]
    except ValueError:
        raise LoadError(f"{field} = {value!r} is not a list of numbers", path=path) from None
    _check_numbers(numbers, field, path, count=count, spacing=spacing)


def _open_vti(path: Path) -> _Source:
    try:
        from lvox.io import _vtk
    except ImportError:
        raise LoadError(f"reading {path.suffix} volumes needs PyVista/VTK (pip install pyvista, or lvox[formats])",
                        path=path) from None
    if path.suffix.lower() == ".vti":
        _check_vti_attributes(path)
    else:
        _check_legacy_vtk_fields(path)
    header = _vtk.image_header(path)
    if header.components != 1:
        more = "; three components (a colour volume) are read by lvox.io.load" if header.components == 3 else ""
        raise LoadError(f"VTK image array {header.array!r} has {header.components} components per voxel; lvox reads "
                        f"one scalar per voxel{more}", path=path)
    _check_dtype(header.dtype, path)
    shape = tuple(_check_counts(header.shape, "VTK image extent (nz, ny, nx)", path, "axis {}"))
    world = _check_world(np.asarray(header.world_from_voxel, float), path, "VTK image Origin, Spacing and Direction")
    return _Source(shape, header.dtype, world, _whole(lambda: _vtk.read_image(path)[0]),
                   metadata={"array": header.array, "association": header.association})




# --------------------------------------------------------------------------------------------------
# Pre-classified and colour volumes in a .vti

_VTI_SIGMA = ("sigma_t", "density")


def _vti_arrays(path: Path):
    """(reader after UpdateInformation, header, {name: components} of the header's association)."""
    from lvox.io import _vtk

    reader = _vtk._image_reader(path, update=False)
    header = _vtk._header_of(reader, path)
    if header.association == "point":
        names = [reader.GetPointArrayName(i) for i in range(reader.GetNumberOfPointArrays())]
    else:
        names = [reader.GetCellArrayName(i) for i in range(reader.GetNumberOfCellArrays())]
    return reader, header, names


def vti_volume_kind(path) -> str:
    """What a VTK XML image holds: ``"hu"`` (one scalar array), ``"classified"`` (arrays named
    ``sigma_t`` or ``density``, with ``albedo``) or ``"colour"`` (a three-component scalar array).
    A partial set is a LoadError naming the file and what is missing.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, pyvista as pv
    >>> with tempfile.TemporaryDirectory() as d:
    ...     g = pv.ImageData(dimensions=(2, 2, 2))
    ...     g.point_data["sigma_t"] = np.zeros(8, np.float32); g.point_data["albedo"] = np.ones((8, 3), np.float32)
    ...     g.save(pathlib.Path(d, "c.vti"))
    ...     vti_volume_kind(pathlib.Path(d, "c.vti"))
    'classified'
    """
    path = Path(path)
    if path.suffix.lower() != ".vti":
        return "hu"
    try:
        from lvox.io import _vtk  # noqa: F401
    except ImportError:
        return "hu"  # the HU reader says what is missing
    _check_vti_attributes(path)
    _reader, header, names = _vti_arrays(path)
    found = set(names) & {*_VTI_SIGMA, "albedo"}
    if found and "albedo" not in found:
        return "hu"  # a lone 'density' (or 'sigma_t') array is a scalar volume, read as it always was
    if found:
        if {"sigma_t", "density"} <= found:
            raise LoadError("VTK image has both 'sigma_t' and 'density' arrays (the same quantity): give one", path=path)
        if "albedo" not in found:
            raise LoadError(f"VTK image has a {sorted(found)[0]!r} array but no 'albedo' array: a pre-classified volume "
                            "needs its 3-component albedo", path=path)
        if not found & set(_VTI_SIGMA):
            raise LoadError("VTK image has an 'albedo' array but no 'sigma_t' (or 'density') array: a pre-classified "
                            "volume needs its extinction [1/mm]", path=path)
        return "classified"
    # Three components are a colour only where they look like one: integer samples (8/16-bit RGB) or
    # an array named for colour. A float vector field is not a colour; the HU reader says so.
    colour_named = str(header.array).lower() in ("rgb", "color", "colour", "colors", "colours")
    is_colour = header.components == 3 and (header.dtype.kind == "u" or colour_named)
    return "colour" if is_colour else "hu"


def load_vti_classified(path, *, downsample: int = 1, storage: str | None = None,
                        memory_limit: int | None = None):
    """Reads a pre-classified (``sigma_t`` or ``density`` with ``albedo`` arrays) or colour
    (a three-component array) VTK XML image into a :class:`~lvox.volume.Volume`; placement as for HU
    images. ``downsample`` block-averages; ``storage`` may only be None or ``"float32"``.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, pyvista as pv
    >>> with tempfile.TemporaryDirectory() as d:
    ...     g = pv.ImageData(dimensions=(3, 2, 2), spacing=(0.5, 0.5, 0.5))
    ...     g.point_data["rgb"] = np.full((12, 3), 255, np.uint8)
    ...     g.save(pathlib.Path(d, "c.vti"))
    ...     v = load_vti_classified(pathlib.Path(d, "c.vti"))
    >>> v.classified, v.hu.shape, float(v.albedo.max())
    (False, (2, 2, 3), 1.0)
    """
    from lvox.io import _vtk
    from lvox.io.memory import check_memory
    from lvox.io.formats.numpy_files import classified_volume
    from lvox.volume import Volume, colour_to_albedo

    path = Path(path)
    kind = vti_volume_kind(path)
    if kind == "hu":
        raise LoadError("VTK image holds one scalar array (HU), not a pre-classified or colour volume", path=path)
    f = classified_options(downsample, storage, kind, path)
    _reader, header, names = _vti_arrays(path)
    shape = tuple(_check_counts(header.shape, "VTK image extent (nz, ny, nx)", path, "axis {}"))
    world = _check_world(np.asarray(header.world_from_voxel, float), path, "VTK image Origin, Spacing and Direction")
    check_memory(int(np.prod(shape)) * 16 * 2, shape=shape, itemsize=16, path=path, limit=memory_limit, downsample=f)
    reader = _vtk._image_reader(path, update=True)
    image = reader.GetOutput()
    data = image.GetPointData() if header.association == "point" else image.GetCellData()
    expected = int(np.prod(shape))

    def array(name, components):
        a = data.GetArray(name) if name else data.GetScalars()
        label = name or header.array
        if a is None or a.GetNumberOfTuples() != expected:
            got = 0 if a is None else a.GetNumberOfTuples()
            raise LoadError(f"VTK image array {label!r} has {got} values, its extent needs {expected} (mismatched or "
                            "damaged arrays?)", path=path)
        if a.GetNumberOfComponents() != components:
            raise LoadError(f"VTK image array {label!r} has {a.GetNumberOfComponents()} components per voxel, "
                            f"expected {components}", path=path)
        values = np.array(_vtk.vtk_to_numpy(a))
        return values.reshape(shape if components == 1 else (*shape, components))

    m = world
    metadata = {"source": str(path), "format": "vti", "kind": kind, "file_shape": shape,
                "association": header.association}
    m = block_averaged_world(m, metadata, f)
    try:
        if kind == "colour":
            rgb = colour_to_albedo(array(header.array, 3), f"VTK image array {header.array!r}")
            rgb = block_averaged_colour(rgb, f)
            metadata["arrays"] = header.array
            return Volume.from_colour(rgb, m, metadata)
        name = next(n for n in _VTI_SIGMA if n in names)
        sigma, albedo = array(name, 1), array("albedo", 3)
        for n, a in ((name, sigma), ("albedo", albedo)):
            if a.dtype.kind != "f":
                raise LoadError(f"VTK image array {n!r} has type {a.dtype}; expected floats", path=path)
        metadata["arrays"] = f"{name}, albedo"
        return classified_volume(sigma, albedo, name, "VTK image array", m, metadata, f, path)
    except LoadError as e:
        if e.path:
            raise
        raise LoadError(e.message, path=path) from None
