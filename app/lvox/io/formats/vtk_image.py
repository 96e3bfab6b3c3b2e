"""VTK image data (.vti, and legacy .vtk STRUCTURED_POINTS), read through :mod:`lvox.io._vtk`."""

from __future__ import annotations

import mmap
import re
from pathlib import Path

import numpy as np

from lvox.errors import LoadError
from lvox.io.formats._common import (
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
        raise LoadError(f"VTK image array {header.array!r} has {header.components} components per voxel; lvox reads "
                        "one scalar per voxel", path=path)
    _check_dtype(header.dtype, path)
    shape = tuple(_check_counts(header.shape, "VTK image extent (nz, ny, nx)", path, "axis {}"))
    world = _check_world(np.asarray(header.world_from_voxel, float), path, "VTK image Origin, Spacing and Direction")
    return _Source(shape, header.dtype, world, _whole(lambda: _vtk.read_image(path)[0]),
                   metadata={"array": header.array, "association": header.association})


