"""NumPy volumes (.npy, and .npz with 'hu' and optional placement arrays), headers parsed in bounded reads."""

from __future__ import annotations

import ast
import math
import struct
import warnings
import zipfile
import zlib
from pathlib import Path

import numpy as np

from lvox.errors import LoadError
from lvox.io.formats._common import (
    _STEP_BYTES,
    _check_deflated,
    _check_dtype,
    _check_numbers,
    _check_world,
    _memmap,
    _open_file,
    _Source,
    _whole,
)
from lvox.volume import affine_from_spacing

# --------------------------------------------------------------------------------------------------
# numpy: the .npy header is parsed here, in bounded reads, so that no length or shape in it reaches
# numpy's allocator unchecked.

_NPY_MAX_HEADER = 10000  # numpy's own limit (np.load's max_header_size)


def _npy_header(f, path, what: str) -> tuple[tuple[int, ...], bool, np.dtype, int]:
    """(shape, fortran_order, dtype, offset of the data) of the .npy stream ``f``, read from its start."""
    prefix = f.read(10)
    if len(prefix) < 10 or not prefix.startswith(b"\x93NUMPY"):
        raise LoadError(f"{what} is not a numpy array (no \\x93NUMPY magic, or fewer than 10 bytes)", path=path)
    version = (prefix[6], prefix[7])
    if version == (1, 0):
        length, start = struct.unpack("<H", prefix[8:10])[0], 10
    elif version in ((2, 0), (3, 0)):
        more = f.read(2)
        if len(more) < 2:
            raise LoadError(f"{what} ends inside its header (truncated file?)", path=path)
        length, start = struct.unpack("<I", prefix[8:10] + more)[0], 12
    else:
        raise LoadError(f"{what} has .npy format version {version[0]}.{version[1]}; numpy writes 1.0, 2.0 or 3.0",
                        path=path)
    if length > _NPY_MAX_HEADER:
        raise LoadError(f"{what} header length is {length} bytes, above numpy's limit of {_NPY_MAX_HEADER} "
                        "(damaged file?)", path=path)
    text = f.read(length)
    if len(text) < length:
        raise LoadError(f"{what} ends inside its {length}-byte header (truncated file?)", path=path)
    try:
        with warnings.catch_warnings():  # a bad escape in the text warns in Python itself: no lvox warning
            warnings.simplefilter("ignore")
            header = ast.literal_eval(text.decode("utf-8" if version[0] == 3 else "latin-1"))
    except (SyntaxError, ValueError, TypeError, MemoryError, RecursionError, UnicodeDecodeError):
        header = None
    if not isinstance(header, dict) or set(header) != {"descr", "fortran_order", "shape"}:
        raise LoadError(f"{what} header {text[:80].decode('latin-1')!r} is not numpy's dict of 'descr', "
                        "'fortran_order' and 'shape'", path=path)
    shape, fortran, descr = header["shape"], header["fortran_order"], header["descr"]
    if not isinstance(shape, tuple) or not all(type(n) is int for n in shape):
        raise LoadError(f"{what} header 'shape' is {shape!r}, expected a tuple of whole numbers", path=path)
    if not isinstance(fortran, bool):
        raise LoadError(f"{what} header 'fortran_order' is {fortran!r}, expected True or False", path=path)
    if not isinstance(descr, str):
        raise LoadError(f"{what} header 'descr' is {str(descr)[:60]}: a record type; lvox reads one integer or float "
                        "per voxel", path=path)
    try:
        with warnings.catch_warnings():  # numpy deprecates some old type codes; any such type is refused below
            warnings.simplefilter("ignore", DeprecationWarning)
            dtype = np.dtype(descr)
    except (TypeError, ValueError, SyntaxError):
        raise LoadError(f"{what} header 'descr' {descr[:40]!r} is not a numpy type", path=path) from None
    return shape, fortran, dtype, start + length


def _volume_shape(shape, what: str, path) -> tuple[int, int, int]:
    if len(shape) != 3 or min(shape) < 1:
        raise LoadError(f"{what} header 'shape' is {shape}: a volume must be a non-empty 3D array (nz, ny, nx)",
                        path=path)
    return shape


def _open_npy(path: Path) -> _Source:
    with _open_file(path) as f:
        shape, fortran, dtype, offset = _npy_header(f, path, ".npy file")
    dtype = _check_dtype(dtype, path)
    shape = _volume_shape(shape, ".npy file", path)
    needed = offset + math.prod(shape) * dtype.itemsize  # Python ints: no overflow whatever the header says
    size = path.stat().st_size
    if size < needed:
        raise LoadError(f".npy file has {size} bytes but its {shape} array of {dtype} needs {needed} "
                        "(truncated file?)", path=path)
    arr = _memmap(path, dtype, offset, shape, "F" if fortran else "C")
    return _Source(tuple(shape), dtype, np.eye(4), lambda k0, k1: arr[k0:k1], holds_all=False)


# zipfile reports a damaged archive or member in many ways; each of these is one of them.
_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, zlib.error, ValueError, struct.error,
               NotImplementedError, RuntimeError)
# The placement arrays an .npz may hold beside 'hu', and the shape each must have.
_NPZ_PLACEMENT = {"world_from_voxel": (4, 4), "spacing": (3,), "origin": (3,)}


def _npz_array(z: zipfile.ZipFile, info: zipfile.ZipInfo, path, what: str, *, header_only=False):
    """(shape, fortran_order, dtype, values or None) of one .npy member, reading only what it declares."""
    with z.open(info) as f:
        shape, fortran, dtype, offset = _npy_header(f, path, what)
        dtype = _check_dtype(dtype, path, f"{what} type")
        if not all(n >= 0 for n in shape):
            raise LoadError(f"{what} has shape {shape}, expected non-negative sizes", path=path)
        nbytes = math.prod(shape) * dtype.itemsize
        if offset + nbytes > info.file_size:
            raise LoadError(f"{what} holds {info.file_size} bytes but its {shape} array of {dtype} needs "
                            f"{offset + nbytes} (truncated or damaged archive?)", path=path)
        if header_only:
            return shape, fortran, dtype, None
        values = np.empty(math.prod(shape), dtype)
        view, got = memoryview(values).cast("B"), 0
        while got < nbytes:
            n = f.readinto(view[got: got + _STEP_BYTES])
            if not n:
                raise LoadError(f"{what} ends after {got} of {nbytes} data bytes (truncated archive?)", path=path)
            got += n
    return shape, fortran, dtype, values.reshape(shape, order="F" if fortran else "C")


def _npz_placement(z: zipfile.ZipFile, members: dict, path) -> np.ndarray:
    arrays = {}
    for key, expected in _NPZ_PLACEMENT.items():
        if key in members:
            shape, _f, _d, _v = _npz_array(z, members[key], path, f"array {key!r}", header_only=True)
            if tuple(shape) != expected:
                raise LoadError(f"array {key!r} has shape {shape}, expected {expected}", path=path)
            arrays[key] = np.asarray(_npz_array(z, members[key], path, f"array {key!r}")[3], float)
    if "world_from_voxel" in arrays:
        m = arrays["world_from_voxel"]
        _check_numbers(m[:3, :3], "array 'world_from_voxel' (columns: voxel steps)", path)
        _check_numbers(m[:3, 3], "array 'world_from_voxel' (last column: origin)", path)
        if not np.array_equal(m[3], [0, 0, 0, 1]):
            raise LoadError(f"array 'world_from_voxel' has last row {m[3].tolist()}, expected [0, 0, 0, 1]", path=path)
        return _check_world(m, path, "array 'world_from_voxel'")
    spacing = _check_numbers(arrays.get("spacing", (1, 1, 1)), "array 'spacing'", path, spacing=True)
    origin = _check_numbers(arrays.get("origin", (0, 0, 0)), "array 'origin'", path)
    return _check_world(affine_from_spacing(spacing, origin), path, "arrays 'spacing' and 'origin'")


def _open_npz(path: Path) -> _Source:
    try:
        with _open_file(path) as fh, zipfile.ZipFile(fh) as z:
            members = {(i.filename[:-4] if i.filename.endswith(".npy") else i.filename): i for i in z.infolist()}
            if "hu" not in members:
                raise LoadError(f"archive has no 'hu' array (has: {', '.join(members) or 'nothing'})", path=path)
            shape, _fortran, dtype, _ = _npz_array(z, members["hu"], path, "array 'hu'", header_only=True)
            m = _npz_placement(z, members, path)
    except LoadError:
        raise
    except _ZIP_ERRORS as e:  # the archive itself is damaged; its arrays' headers are checked above
        hint = " (truncated file?)" if isinstance(e, (zipfile.BadZipFile, EOFError)) else ""
        raise LoadError(f"not a readable .npz (zip) archive: {type(e).__name__}: {e}{hint}", path=path) from None
    shape = _volume_shape(shape, "array 'hu'", path)
    info = members["hu"]

    def precheck():
        if info.compress_type == zipfile.ZIP_DEFLATED:
            _check_deflated(math.prod(shape) * dtype.itemsize, info.compress_size, "its deflated member 'hu.npy'",
                            path, f"shape {shape} of {dtype}")

    def load():
        try:
            with _open_file(path) as fh, zipfile.ZipFile(fh) as z:
                return _npz_array(z, z.getinfo(info.filename), path, "array 'hu'")[3]
        except LoadError:
            raise
        except _ZIP_ERRORS as e:
            raise LoadError(f"cannot read the 'hu' array: {type(e).__name__}: {e}", path=path) from None
    return _Source(tuple(shape), dtype, m, _whole(load), precheck=precheck)


