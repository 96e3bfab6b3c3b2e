"""NumPy volumes (.npy, and .npz with 'hu' and optional placement arrays), headers parsed in bounded reads.

An .npz may instead hold a *pre-classified* volume: ``sigma_t`` (or ``density``, the same quantity:
extinction in 1/mm, >= 0) of shape (nz, ny, nx) with ``albedo`` (nz, ny, nx, 3) floats in [0, 1];
or a *colour volume*: ``rgb`` (nz, ny, nx, 3), uint8/uint16 (scaled by the type's maximum) or floats
in [0, 1], whose luminance the transfer function classifies. Both take the same placement arrays
(``world_from_voxel``, or ``spacing`` and ``origin``); :func:`load_npz_classified` reads them
(``lvox.io.load`` picks it by the arrays' names).
"""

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
    block_averaged_colour,
    block_averaged_world,
    classified_options,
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
            if "hu" not in members and set(members) & set(_NPZ_CLASSIFIED):
                raise LoadError("archive holds a pre-classified or colour volume (no 'hu' array, but "
                                f"{', '.join(sorted(set(members) & set(_NPZ_CLASSIFIED)))}): read it with lvox.io.load "
                                "or lvox.io.formats.numpy_files.load_npz_classified", path=path)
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




# --------------------------------------------------------------------------------------------------
# Pre-classified and colour volumes in an .npz (read whole: they are float grids of 16 bytes a voxel).

#: The arrays that make an .npz pre-classified (sigma_t or density, with albedo) or a colour volume (rgb).
_NPZ_CLASSIFIED = ("sigma_t", "density", "albedo", "rgb")


def npz_volume_kind(path) -> str:
    """What an .npz volume holds, judged by its arrays' names alone: ``"hu"``, ``"classified"``
    (``sigma_t`` or ``density`` with ``albedo``) or ``"colour"`` (``rgb``). Any other mix is a
    LoadError naming the file and what is missing.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "c.npz")
    ...     np.savez(p, sigma_t=np.zeros((1, 1, 1), np.float32), albedo=np.ones((1, 1, 1, 3), np.float32))
    ...     npz_volume_kind(p)
    'classified'
    """
    path = Path(path)
    try:
        with _open_file(path) as fh, zipfile.ZipFile(fh) as z:
            names = {i.filename[:-4] if i.filename.endswith(".npy") else i.filename for i in z.infolist()}
    except LoadError:
        raise
    except _ZIP_ERRORS as e:
        raise LoadError(f"not a readable .npz (zip) archive: {type(e).__name__}: {e}", path=path) from None
    found = names & set(_NPZ_CLASSIFIED)
    if not found or "hu" in names:
        return "hu"  # an 'hu' archive reads as it always did, whatever else it holds
    if "rgb" in found:
        if found != {"rgb"}:
            raise LoadError(f"archive has 'rgb' (a colour volume) and {', '.join(map(repr, sorted(found - {'rgb'})))}: "
                            "give either 'rgb' or 'sigma_t' (or 'density') with 'albedo'", path=path)
        return "colour"
    if {"sigma_t", "density"} <= found:
        raise LoadError("archive has both 'sigma_t' and 'density' (the same quantity): give one", path=path)
    if "albedo" not in found:
        raise LoadError(f"archive has {', '.join(map(repr, sorted(found)))} but no 'albedo' array: a pre-classified "
                        "volume needs its (nz, ny, nx, 3) albedo", path=path)
    if not found & {"sigma_t", "density"}:
        raise LoadError("archive has 'albedo' but no 'sigma_t' (or 'density') array: a pre-classified volume needs "
                        "its extinction [1/mm]", path=path)
    return "classified"


def load_npz_classified(path, *, downsample: int = 1, storage: str | None = None,
                        memory_limit: int | None = None):
    """Reads a pre-classified (``sigma_t`` or ``density`` with ``albedo``) or colour (``rgb``) .npz
    volume into a :class:`~lvox.volume.Volume` (see the module notes). ``downsample`` block-averages
    (sigma_t averaged, albedo weighted by sigma_t; colours averaged); ``storage`` may only be None or
    ``"float32"``. Errors are LoadErrors naming the file and the array.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "c.npz")
    ...     np.savez(p, density=np.full((2, 2, 2), 0.1, np.float32), albedo=np.full((2, 2, 2, 3), 0.5),
    ...              spacing=[2.0, 2.0, 2.0])
    ...     v = load_npz_classified(p)
    >>> v.classified, v.hu.dtype.name, v.albedo.shape, v.spacing.tolist()
    (True, 'float32', (2, 2, 2, 3), [2.0, 2.0, 2.0])
    """
    from lvox.io.memory import check_memory
    from lvox.volume import Volume, colour_to_albedo

    path = Path(path)
    kind = npz_volume_kind(path)
    if kind == "hu":
        raise LoadError("archive holds a HU volume ('hu'), not a pre-classified or colour one", path=path)
    f = classified_options(downsample, storage, kind, path)
    scalar = "rgb" if kind == "colour" else None
    try:
        with _open_file(path) as fh, zipfile.ZipFile(fh) as z:
            members = {(i.filename[:-4] if i.filename.endswith(".npy") else i.filename): i for i in z.infolist()}
            m = _npz_placement(z, members, path)
            names = ["rgb"] if kind == "colour" else [next(n for n in ("sigma_t", "density") if n in members), "albedo"]
            scalar = names[0]
            headers = {n: _npz_array(z, members[n], path, f"array {n!r}", header_only=True) for n in names}
            grid = tuple(headers[names[0]][0][:3])
            for n, (shape, _f, dtype, _v) in headers.items():
                expected = "(nz, ny, nx)" if n in ("sigma_t", "density") else "(nz, ny, nx, 3)"
                ndim = 3 if n in ("sigma_t", "density") else 4
                if len(shape) != ndim or min(shape, default=0) < 1 or (ndim == 4 and shape[3] != 3):
                    raise LoadError(f"array {n!r} has shape {shape}, expected a non-empty {expected}", path=path)
                if tuple(shape[:3]) != grid:
                    raise LoadError(f"array {n!r} has shape {shape}, which does not match {names[0]!r}'s "
                                    f"{headers[names[0]][0]} (the same (nz, ny, nx) is needed)", path=path)
                if dtype.kind not in "fu" or (n != "rgb" and dtype.kind != "f"):
                    raise LoadError(f"array {n!r} has type {dtype}; expected floats"
                                    + (" or uint8/uint16" if n == "rgb" else ""), path=path)
            out_shape = tuple(-(-n // f) for n in grid)
            needed = sum(math.prod(h[0]) * max(h[2].itemsize, 4) for h in headers.values()) + \
                math.prod(out_shape) * 16
            check_memory(needed, shape=grid, itemsize=16, path=path, limit=memory_limit, downsample=f)
            for n in names:
                info = members[n]
                if info.compress_type == zipfile.ZIP_DEFLATED:
                    shape, _f, dtype, _v = headers[n]
                    _check_deflated(math.prod(shape) * dtype.itemsize, info.compress_size,
                                    f"its deflated member '{n}.npy'", path, f"shape {shape} of {dtype}")
            arrays = {n: _npz_array(z, members[n], path, f"array {n!r}")[3] for n in names}
    except LoadError:
        raise
    except _ZIP_ERRORS as e:
        raise LoadError(f"cannot read the {scalar!r} array: {type(e).__name__}: {e}", path=path) from None
    metadata = {"source": str(path), "format": "npz", "kind": kind, "file_shape": grid,
                "arrays": ", ".join(names)}
    m = block_averaged_world(m, metadata, f)
    try:
        if kind == "colour":
            rgb = colour_to_albedo(arrays["rgb"], "array 'rgb'")
            rgb = block_averaged_colour(rgb, f)
            return Volume.from_colour(rgb, m, metadata)
        return classified_volume(arrays[names[0]], arrays["albedo"], names[0], "array", m, metadata, f, path)
    except LoadError as e:
        if e.path:
            raise
        raise LoadError(e.message, path=path) from None


def classified_volume(sigma, albedo, name: str, what: str, world_from_voxel, metadata: dict, f: int, path):
    """A pre-classified Volume from its sigma_t and albedo grids as read (``name``: the sigma_t array's,
    ``what``: how the reader calls arrays, for errors), checked, then block-averaged by ``f``.

    Examples
    --------
    >>> v = classified_volume(np.ones((2, 2, 2)), np.full((2, 2, 2, 3), 0.5), "sigma_t", "array", np.eye(4), {}, 2, "x")
    >>> v.classified, v.hu.shape, v.albedo.shape
    (True, (1, 1, 1), (1, 1, 1, 3))
    """
    from lvox.volume import Volume, downsample_classified

    sigma, albedo = np.asarray(sigma, np.float32), np.asarray(albedo, np.float32)
    _check_classified(sigma, albedo, name, what, path)
    if f > 1:
        sigma, albedo = downsample_classified(sigma, albedo, f)
    return Volume(sigma, world_from_voxel, metadata, albedo=albedo, classified=True)


def _check_classified(sigma: np.ndarray, albedo: np.ndarray, name: str, what: str, path) -> None:
    """sigma_t finite and >= 0, albedo finite and in [0, 1]: each failure a LoadError naming the array."""
    if not np.isfinite(sigma).all():
        raise LoadError(f"{what} {name!r} has NaN or infinite values", path=path)
    if sigma.size and float(sigma.min()) < 0.0:
        raise LoadError(f"{what} {name!r} has negative values (down to {float(sigma.min()):g}); sigma_t is an "
                        "extinction in 1/mm, >= 0", path=path)
    if not np.isfinite(albedo).all():
        raise LoadError(f"{what} 'albedo' has NaN or infinite values", path=path)
    if albedo.size and (float(albedo.min()) < 0.0 or float(albedo.max()) > 1.0):
        raise LoadError(f"{what} 'albedo' has values outside [0, 1] ({float(albedo.min()):g} to "
                        f"{float(albedo.max()):g})", path=path)
