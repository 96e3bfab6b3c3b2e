"""Raw volumes: headerless voxel files described by dims, dtype, byte order and header offset.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     p = pathlib.Path(d, "v.raw")
...     _ = p.write_bytes(np.arange(24, dtype=">i2").tobytes())
...     v = load_raw(p, dims=(4, 3, 2), dtype="int16", endian="big", intercept=-1024)
...     int(v.hu[1, 2, 3])
-1001
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lvox.errors import LoadError
from lvox.volume import affine_from_spacing, Volume

#: dtype names accepted in raw specs, and their numpy kinds.
RAW_DTYPES = {"uint8": "u1", "int8": "i1", "uint16": "u2", "int16": "i2", "uint32": "u4", "int32": "i4",
              "float32": "f4", "float64": "f8"}


def _fitting_dims(data_bytes: int, itemsize: int, dims: tuple[int, int, int]) -> str:
    """A suggestion of dims that fit the file exactly (same x and y, another z), or ''."""
    nx, ny, _ = dims
    slice_bytes = nx * ny * itemsize
    if data_bytes > 0 and data_bytes % slice_bytes == 0:
        return f"; dims ({nx}, {ny}, {data_bytes // slice_bytes}) would fit"
    return ""


def load_raw(path: str | os.PathLike, *, dims, dtype: str = "int16", endian: str = "little", offset: int = 0,
             spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), slope: float = 1.0, intercept: float = 0.0) -> Volume:
    """Reads a raw volume (x fastest) and maps stored values to HU as ``stored * slope + intercept``.

    The file size must equal ``offset + nx*ny*nz*itemsize``; a mismatch is an error that states both
    byte counts.

    Examples
    --------
    >>> load_raw("/nonexistent.raw", dims=(1, 1, 1))
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: /nonexistent.raw: no such raw volume file
    """
    path = Path(path)
    if dtype not in RAW_DTYPES:
        raise LoadError(f"dtype {dtype!r} is not one of {', '.join(RAW_DTYPES)}", path=path)
    if endian not in ("little", "big"):
        raise LoadError(f"endian {endian!r} must be 'little' or 'big'", path=path)
    dims = tuple(int(d) for d in dims)
    if len(dims) != 3 or min(dims) < 1:
        raise LoadError(f"dims must be three positive integers (nx, ny, nz), got {dims!r}", path=path)
    if offset < 0:
        raise LoadError(f"offset must be >= 0 bytes, got {offset}", path=path)
    np_dtype = np.dtype(("<" if endian == "little" else ">") + RAW_DTYPES[dtype])
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise LoadError("no such raw volume file", path=path) from None
    nx, ny, nz = dims
    expected = offset + nx * ny * nz * np_dtype.itemsize
    if size != expected:
        fit = _fitting_dims(size - offset, np_dtype.itemsize, dims)
        raise LoadError(
            f"file has {size} bytes but dims {dims} of {dtype} with a {offset}-byte header need {expected}{fit}",
            path=path,
        )
    data = np.fromfile(path, dtype=np_dtype, count=nx * ny * nz, offset=offset).reshape(nz, ny, nx)
    if slope == 1.0 and intercept == float(int(intercept)) and np.issubdtype(np_dtype, np.integer):
        lo, hi = int(data.min()) + int(intercept), int(data.max()) + int(intercept)
        if -32768 <= lo and hi <= 32767:
            return Volume(
                (data.astype(np.int32) + int(intercept)).astype(np.int16),
                affine_from_spacing(spacing, origin),
                {"source": str(path)},
            )
    hu = (data.astype(np.float32) * np.float32(slope) + np.float32(intercept)).astype(np.float32)
    return Volume(hu, affine_from_spacing(spacing, origin), {"source": str(path)})
