"""Guessing how to read raw voxels nobody described: the dims from a slice's size and the file
count, and the byte order and signedness from the data itself.

The data decides because CT values are smooth: neighbouring voxels differ by tens of HU, while a
wrong byte order scrambles every value and a wrong signedness turns the padding of ``-2000``
(stored as 0xF830) into 63 536 next to 0 HU. Of the readings that fit the size, the one whose
neighbouring values differ least (total variation per value) is the guess.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     for z in range(3):
...         img = np.full((8, 8), -2000, ">i2"); img[2:6, 2:6] = np.arange(16).reshape(4, 4) + z
...         _ = pathlib.Path(d, str(z + 1)).write_bytes(img.tobytes())
...     g = guess_raw_layout(d)
...     g.dims, g.dtype, g.endian
((8, 8, 3), 'int16', 'big')
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from lvox.errors import LoadError
from lvox.io.raw import RAW_DTYPES, SliceSet, candidate_dims, find_slices

# How much of a file the byte-order test reads (bytes): enough rows of a slice, quick on any disk.
_SAMPLE_BYTES = 1 << 20
# In-plane sizes tried for a slice that is not square (most CT slices are).
_COMMON_WIDTHS = (512, 256, 1024, 128, 64, 2048)


class RawGuess(NamedTuple):
    """A proposed reading of raw data: ``dims`` (None when no dims fit), ``dtype``, ``endian``,
    the slice ``files`` of a folder (empty for one file), the folder's ``slices`` found by
    :func:`~lvox.io.raw.find_slices` (None for one file) and ``why``, one sentence for the user.

    Examples
    --------
    >>> RawGuess((4, 4, 4), "int16", "little", [], None, "a cube").dims
    (4, 4, 4)
    """

    dims: tuple[int, int, int] | None
    dtype: str
    endian: str
    files: list[Path]
    slices: SliceSet | None
    why: str


def value_roughness(data: bytes, dtype: str, endian: str) -> float:
    """Mean absolute difference of neighbouring values of ``data`` read as ``dtype``/``endian``:
    small for a smooth image, thousands for the same bytes read in the wrong byte order.

    Examples
    --------
    >>> import numpy as np
    >>> b = np.linspace(-1000, 1000, 512).astype(">i2").tobytes()
    >>> value_roughness(b, "int16", "big") < 10 < 1000 < value_roughness(b, "int16", "little")
    True
    """
    kind = np.dtype(("<" if endian == "little" else ">") + RAW_DTYPES[dtype])
    n = len(data) // kind.itemsize
    values = np.frombuffer(data[: n * kind.itemsize], kind).astype(np.float64)
    if values.size < 2:
        return math.inf
    return float(np.abs(np.diff(values)).mean())


def guess_value_type(data: bytes, itemsize: int = 2) -> tuple[str, str]:
    """(dtype, endian) of ``itemsize``-byte integers that read ``data`` most smoothly.

    Signed wins a tie (CT stores HU signed), and so does little-endian (today's machines).

    Examples
    --------
    >>> import numpy as np
    >>> guess_value_type(np.array([-2000, -2000, 5, 10, -2000], ">i2").tobytes())
    ('int16', 'big')
    >>> guess_value_type(np.array([40000, 41000, 30000, 31000], "<u2").tobytes())
    ('uint16', 'little')
    """
    names = {1: ("int8", "uint8"), 2: ("int16", "uint16"), 4: ("int32", "uint32")}[itemsize]
    endians = ("little",) if itemsize == 1 else ("little", "big")
    scored = [(value_roughness(data, dtype, endian), rank, dtype, endian)
              for rank, (dtype, endian) in enumerate((d, e) for e in endians for d in names)]
    _, _, dtype, endian = min(scored)
    return dtype, endian


def slice_planes(values: int, limit: int = 3) -> list[tuple[int, int]]:
    """(nx, ny) candidates for a slice of ``values`` voxels: a square first, then rows of a common width
    (wide before tall).

    Examples
    --------
    >>> slice_planes(512 * 512)
    [(512, 512), (1024, 256), (256, 1024)]
    >>> slice_planes(512 * 256)
    [(512, 256), (256, 512), (1024, 128)]
    """
    side = math.isqrt(values)
    found = [(side, side)] if side * side == values else []
    for width in _COMMON_WIDTHS:
        for plane in ((width, values // width), (values // width, width)):
            if values % width == 0 and plane not in found and plane[0] * plane[1] == values and min(plane) >= 16:
                found.append(plane)
    # Common sizes on both axes first, then the squarer, then wide before tall.
    wide_first = found[:1] + sorted(found[1:], key=lambda p: (p[0] not in _COMMON_WIDTHS or p[1] not in
                                                            _COMMON_WIDTHS, max(p) / min(p), p[0] < p[1]))
    return wide_first[:limit]


def _sample(path: Path, offset: int, size: int) -> bytes:
    """Up to ``_SAMPLE_BYTES`` from the middle of a file's data (where the scan is, not the padding)."""
    start = max(0, (size - offset) // 2 - _SAMPLE_BYTES // 2)
    start = offset + start - start % 8  # on a value's first byte whatever the item size (1, 2, 4 or 8)
    with open(path, "rb") as f:
        f.seek(start)
        return f.read(_SAMPLE_BYTES)


def guess_raw_layout(path: str | os.PathLike, offset: int = 0) -> RawGuess:
    """A first reading of a raw file or a folder of raw slices, for a dialog to propose.

    A folder's dims are (nx, ny, number of slices) from one slice's size; a file's come from
    :func:`~lvox.io.raw.candidate_dims`. The value type is 16-bit unless the size only fits
    bytes, with byte order and signedness from :func:`guess_value_type`.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "v.raw"); _ = p.write_bytes(np.arange(4096, dtype="<i2").tobytes())
    ...     guess_raw_layout(p)[:3]
    ((16, 16, 16), 'int16', 'little')
    """
    path = Path(path)
    if path.is_dir():
        found = find_slices(path)
        data_bytes = found.size - offset
        middle = found.files[len(found.files) // 2]
        where = (f"{len(found.files)} slice files of {found.size:,} bytes ({found.files[0].name} .. "
                 f"{found.files[-1].name})")
    else:
        if not path.is_file():
            raise LoadError("no such raw file or slice folder", path=path)
        found, middle = None, path
        data_bytes = path.stat().st_size - offset
        where = f"{data_bytes:,} bytes of data"
    if data_bytes <= 0:
        raise LoadError(f"no data after a {offset}-byte header", path=middle)
    itemsize = 2 if data_bytes % 2 == 0 else 1
    dtype, endian = guess_value_type(_sample(middle, offset, offset + data_bytes), itemsize)
    values = data_bytes // itemsize
    if found is not None:
        planes = slice_planes(values, limit=1)
        dims = (*planes[0], len(found.files)) if planes else None
    else:
        fits = candidate_dims(data_bytes, itemsize, limit=1)
        dims = fits[0] if fits else None
    order = "big-endian" if endian == "big" else "little-endian"
    why = f"{where}; the values read most smoothly as {order} {dtype}"
    if dims is None:
        why += "; no usual dims fit, type them"
    return RawGuess(dims, dtype, endian, list(found.files) if found else [], found, why)


def read_raw_slice(path: str | os.PathLike, dims, dtype: str, endian: str, offset: int = 0,
                   z: int | None = None, files: list[Path] | None = None) -> np.ndarray | None:
    """Slice ``z`` (default the middle one) as a (ny, nx) float array, or None when the dims do not
    fit the data: what a raw dialog previews while the user types.

    ``path`` is a raw file (``offset`` skipped once) or a slice folder (``offset`` skipped in
    each file; ``files``, its slice files in order, when already listed).

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "v.raw"); _ = p.write_bytes(np.arange(24, dtype="<i2").tobytes())
    ...     read_raw_slice(p, (4, 3, 2), "int16", "little", z=1)[0].tolist()
    [12.0, 13.0, 14.0, 15.0]
    """
    path = Path(path)
    nx, ny, nz = (tuple(dims) + (1,))[:3]
    kind = np.dtype(("<" if endian == "little" else ">") + RAW_DTYPES[dtype])
    plane = nx * ny * kind.itemsize
    if path.is_dir():
        files = find_slices(path).files if files is None else files
        z = len(files) // 2 if z is None else z
        if not 0 <= z < len(files) or files[z].stat().st_size != offset + plane:
            return None
        source, start = files[z], offset
    else:
        z = nz // 2 if z is None else z
        if not 0 <= z < nz or path.stat().st_size != offset + plane * nz:
            return None
        source, start = path, offset + z * plane
    with open(source, "rb") as f:
        f.seek(start)
        data = f.read(plane)
    if len(data) != plane:
        return None
    return np.frombuffer(data, kind).reshape(ny, nx).astype(np.float64)
