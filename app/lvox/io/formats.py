"""Volume files: numpy (.npy, .npz), NRRD (.nrrd, .nhdr), NIfTI (.nii, .nii.gz, .hdr), MetaImage
(.mha, .mhd) and VTK image data (.vti, and legacy .vtk STRUCTURED_POINTS).

The reader is chosen by extension and the file's first bytes must agree: a NIfTI file named
``.nrrd`` is refused with a message that says what it really is. Every reader turns the file's
placement into ``world_from_voxel`` in patient LPS millimetres (lvox's frame, as DICOM's):

- NRRD: columns from ``space directions``, translation from ``space origin``; a RAS space flips
  x and y, a LAS space flips y; ``space units`` other than mm are scaled to mm.
- NIfTI: nibabel's ``affine`` (sform, else qform, else pixdim), which maps to RAS+, is turned into
  LPS with ``diag(-1, -1, 1, 1) @ affine``; metres and microns are scaled to mm; scl_slope/scl_inter
  are applied.
- MetaImage: SimpleITK's origin, spacing and direction (ITK works in LPS already).
- VTK: origin, spacing and (.vti) direction matrix as stored (VTK has no anatomical frame), shifted
  by the extent's first index; cell data sits at cell centres. Read through :mod:`lvox.viz._vtk`.

All of them store x fastest, which is the (nz, ny, nx) array order of :class:`~lvox.volume.Volume`.
The bytes a load needs are estimated from the header and checked against the memory limit before any
voxel is read; ``downsample`` block-averages while reading, ``storage`` picks int16 or float32.

Headers are untrusted: each field a reader takes is checked before use, and a bad one is a
:class:`~lvox.errors.LoadError` naming the file and the field. Counts are positive (Python integers,
so no product overflows); offsets and declared sizes must fit in the file (a deflate stream expands
at most 1032-fold, so that bounds compressed data too); voxel types come from a fixed list; the
placement must be finite, with voxel steps of 1e-6 to 1e6 mm and the origin within 1e9 mm, so that it
stays usable in float32. Detached data files must be regular files (a FIFO or ``/dev/zero`` is
refused without being opened). Compressed data are read in bounded steps: a decompression bomb costs
no more memory than the voxels its header declares, which the memory check has already allowed.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     p = pathlib.Path(d, "v.npz")
...     np.savez(p, hu=np.zeros((2, 3, 4), np.int16), spacing=[0.5, 0.5, 1.0])
...     load_volume_file(p).dims
(4, 3, 2)
"""

from __future__ import annotations

import ast
import bz2
import gzip
import io
import math
import mmap
import os
import re
import struct
import warnings
import zipfile
import zlib
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from lvox.errors import LoadError, LvoxWarning
from lvox.io.files import open_regular, regular_file
from lvox.io.raw import AIR_HU
from lvox.io.memory import STORAGE_DTYPES, check_memory, downsample_blocks, to_storage
from lvox.volume import (MAX_VOXEL_MM, MAX_WORLD_MM, MIN_VOXEL_MM, affine_from_spacing, Volume,
                         world_from_voxel_problem)

#: Extension -> the content that extension promises.
VOLUME_EXTENSIONS = {
    ".npy": "npy", ".npz": "npz", ".nrrd": "nrrd", ".nhdr": "nrrd", ".nii": "nifti", ".nii.gz": "nifti.gz",
    ".hdr": "nifti-pair", ".mha": "metaimage", ".mhd": "metaimage", ".vti": "vti", ".vtk": "vtk-legacy",
}

_CONTENT_NAMES = {
    "npy": "a numpy .npy array", "npz": "a zip archive (.npz)", "nrrd": "NRRD", "nifti": "NIfTI",
    "nifti.gz": "gzip-compressed NIfTI", "nifti-pair": "the NIfTI header of a .hdr/.img pair",
    "metaimage": "MetaImage", "vti": "VTK XML image data", "dicom": "DICOM", "vtk-legacy": "legacy VTK",
    "gzip": "gzip-compressed data that is not NIfTI (or too short or damaged to tell)", "vtk-xml": "a VTK XML file",
}
_CONTENT_EXTENSION = {"npy": ".npy", "npz": ".npz", "nrrd": ".nrrd", "nifti": ".nii", "nifti.gz": ".nii.gz",
                      "nifti-pair": ".hdr", "metaimage": ".mha", "vti": ".vti", "vtk-legacy": ".vtk"}

_SNIFF_BYTES = 2048
_CHUNK_BYTES = 64 * 2**20  # float64 working set per chunk of slices


def _extension(path: Path) -> str:
    name = path.name.lower()
    return ".nii.gz" if name.endswith(".nii.gz") else path.suffix.lower()


def _nifti_kind(head: bytes) -> str | None:
    if len(head) < 348:
        return None
    for order in "<>":  # sizeof_hdr tells the byte order too
        size = struct.unpack(order + "i", head[:4])[0]
        if size == 348 and head[344:347] in (b"n+1", b"ni1"):
            return "nifti" if head[344:347] == b"n+1" else "nifti-pair"
        if size == 540 and len(head) >= 540 and head[4:7] in (b"n+2", b"ni2"):
            return "nifti" if head[4:7] == b"n+2" else "nifti-pair"
    return None


def detect_volume_format(path: str | os.PathLike) -> str | None:
    """What a file holds, judged by its first bytes alone: ``"npy"``, ``"npz"``, ``"nrrd"``,
    ``"nifti"``, ``"nifti.gz"``, ``"nifti-pair"``, ``"metaimage"``, ``"vti"``, one of the non-volume
    kinds ``"dicom"``, ``"vtk-legacy"``, ``"vtk-xml"``, ``"gzip"``, or None when unknown.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "x.bin")
    ...     _ = p.write_bytes(b"NRRD0004\\ntype: short\\n")
    ...     detect_volume_format(p)
    'nrrd'
    """
    path = regular_file(path, what="volume")  # a FIFO or device would block the read below
    with _open_file(path) as f:
        head = f.read(_SNIFF_BYTES)
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    if head.startswith((b"PK\x03\x04", b"PK\x05\x06")):
        return "npz"
    if re.match(rb"NRRD000\d", head):
        return "nrrd"
    if head.startswith(b"\x1f\x8b"):
        with _open_file(path) as f:
            compressed = f.read(1 << 16)
        try:  # a decompressor object, unlike gzip.open, gives what there is of a damaged stream
            inner = zlib.decompressobj(16 + zlib.MAX_WBITS).decompress(compressed, 544)
        except zlib.error:
            return "gzip"
        return "nifti.gz" if _nifti_kind(inner) == "nifti" else "gzip"
    kind = _nifti_kind(head)
    if kind:
        return kind
    if len(head) >= 132 and head[128:132] == b"DICM":
        return "dicom"
    if head.startswith(b"# vtk DataFile"):
        return "vtk-legacy"
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text.startswith((b"<?xml", b"<VTKFile")):
        match = re.search(rb'<VTKFile[^>]*?\btype\s*=\s*"(\w+)"', text)
        if match:
            return "vti" if match.group(1) == b"ImageData" else "vtk-xml"
        return None
    first_line = text.split(b"\n", 1)[0]
    if b"\0" not in first_line and re.search(rb"(?m)^[ \t]*(ObjectType|NDims)[ \t]*=", text):
        return "metaimage"
    return None


# --------------------------------------------------------------------------------------------------
# A source: the header's facts plus a way to read z-slices, so the memory check runs before any data.


@dataclass
class _Source:
    shape: tuple[int, int, int]                 # (nz, ny, nx)
    stored: np.dtype                            # the file's voxel type
    world_from_voxel: np.ndarray                # LPS mm
    read: Callable[[int, int], np.ndarray]      # HU values of slices [k0, k1) as (k, ny, nx)
    slope: float = 1.0
    inter: float = 0.0
    holds_all: bool = True                      # reading keeps the whole file's voxels in memory
    metadata: dict = field(default_factory=dict)
    close: Callable[[], None] = lambda: None
    # Runs after the memory check, before the output is allocated: can the file hold what its header
    # declares? (Compressed data can only be bounded, not measured, without reading it.)
    precheck: Callable[[], None] = lambda: None

    @property
    def integral(self) -> bool:
        return self.stored.kind in "iu" and float(self.slope).is_integer() and float(self.inter).is_integer()

    @property
    def fits_int16(self) -> bool:
        """HU values certainly fit int16 without scanning them."""
        small = (self.stored.kind in "iu" and self.stored.itemsize == 1) or (
            self.stored.kind == "i" and self.stored.itemsize == 2)
        return small and self.slope == 1 and self.inter == 0


def _whole(load: Callable[[], np.ndarray]) -> Callable[[int, int], np.ndarray]:
    """A slice reader over an array that is loaded (once) on first use."""
    cache = []

    def read(k0, k1):
        if not cache:
            cache.append(load())
        return cache[0][k0:k1]
    return read


_READ_ERRORS = (OSError, EOFError, zlib.error, ValueError)  # what gzip, bz2 and file reads raise on bad data
_STEP_BYTES = 1 << 24  # the most one read asks for: a damaged count never becomes one huge buffer


class _Stream:
    """Slices read in order from a (possibly compressed) byte stream, so only one chunk is in memory.

    ``open_data`` returns a binary file object; its first ``skip`` bytes (or as many as the callable
    ``skip`` returns, asked once) come before the first voxel and are read past in bounded steps. A
    request for an earlier slice than the last one reopens it (the second pass of a NaN scan does
    that once)."""

    def __init__(self, open_data, shape, dtype: np.dtype, path, what: str, skip: int | Callable[[], int] = 0):
        self.open_data, self.shape, self.dtype, self.path, self.what = open_data, shape, dtype, path, what
        self.skip = skip
        self.plane = shape[1] * shape[2] * dtype.itemsize
        self.file, self.next = None, 0

    def _bytes(self, n: int, keep: bool = True, short: str | None = None) -> bytes:
        chunks, got = [], 0
        try:
            while got < n:
                chunk = self.file.read(min(n - got, _STEP_BYTES))
                if not chunk:
                    break
                if keep:
                    chunks.append(chunk)
                got += len(chunk)
        except _READ_ERRORS as e:
            hint = " (truncated file?)" if isinstance(e, EOFError) else ""
            raise LoadError(f"cannot read the {self.what} data: {e}{hint}", path=self.path) from None
        if got < n:
            total = self.shape[0] * self.plane
            done = self.next * self.plane + got
            raise LoadError(short or f"{self.what} data ends after {done} of {total} bytes (truncated file?)",
                            path=self.path)
        return b"".join(chunks)

    def _open(self):
        if callable(self.skip):
            self.skip = self.skip()
        self.close()
        try:
            self.file = self.open_data()
        except _READ_ERRORS as e:
            raise LoadError(f"cannot read the {self.what} data: {e}", path=self.path) from None
        self.next = 0
        if self.skip:
            self._bytes(self.skip, keep=False, short=f"{self.what} data ends before its first voxel at byte "
                        f"{self.skip} (truncated file, or a wrong data offset?)")

    def __call__(self, k0: int, k1: int) -> np.ndarray:
        k1 = min(k1, self.shape[0])
        if self.file is None or self.next > k0:
            self._open()
        if k0 > self.next:
            self._bytes((k0 - self.next) * self.plane, keep=False)
            self.next = k0
        data = self._bytes((k1 - k0) * self.plane)
        self.next = k1
        return np.frombuffer(data, self.dtype).reshape(k1 - k0, *self.shape[1:])

    def close(self):
        if self.file is not None:
            self.file.close()
            self.file = None


class _Decompressed:
    """A decompressing reader of ``path`` from byte ``start`` that also closes the file beneath it."""

    def __init__(self, path: Path, start: int, kind: str):
        self.raw = _open_file(path)
        self.raw.seek(start)
        self.stream = gzip.GzipFile(fileobj=self.raw) if kind == "gzip" else bz2.BZ2File(self.raw)

    def read(self, n: int) -> bytes:
        return self.stream.read(n)

    def close(self):
        self.stream.close()
        self.raw.close()


def _decompressed_size(data_path: Path, start: int, kind: str, what: str, path: Path) -> int:
    """Bytes in the decompressed stream, counted in bounded steps (memory stays one step)."""
    total = 0
    try:
        with closing(_Decompressed(data_path, start, kind)) as stream:
            while chunk := stream.read(_STEP_BYTES):
                total += len(chunk)
    except _READ_ERRORS as e:
        raise LoadError(f"cannot read the {what} data: {e}", path=path) from None
    return total


#: Deflate (gzip, zlib) expands at most 1032-fold (258 bytes from every 2 bits), so a compressed
#: stream of n bytes can never hold more than 1032 n bytes: a header promising more is damaged.
_MAX_DEFLATE_RATIO = 1032


def _check_deflated(declared: int, compressed: int, what: str, path, fields: str) -> None:
    if declared > _MAX_DEFLATE_RATIO * max(compressed, 0):
        raise LoadError(f"{fields} declare {declared} bytes of voxel data, but {what} holds only {max(compressed, 0)} "
                        f"compressed bytes, which can expand to at most {_MAX_DEFLATE_RATIO * max(compressed, 0)} "
                        "(damaged header or truncated file?)", path=path)


def _check_dtype(dtype: np.dtype, path, field: str = "voxel type") -> np.dtype:
    dtype = np.dtype(dtype)
    if dtype.kind not in "iuf" or dtype.itemsize > 8 or dtype.fields is not None or dtype.subdtype is not None:
        raise LoadError(f"unsupported {field} {dtype} (expected integers or floats, one value per voxel)", path=path)
    return dtype


def _check_counts(dims, field: str, path, label: str = "entry {}", first: int = 0) -> list[int]:
    """``dims`` as Python ints (so products never overflow), each a positive count."""
    counts = [int(d) for d in dims]
    for axis, n in enumerate(counts):
        if n < 1:
            raise LoadError(f"{field} = {tuple(counts)}: {label.format(axis + first)} is {n}, expected a positive "
                            "voxel count (an empty or damaged header?)", path=path)
    return counts


def _spatial_shape(dims_xyz, path, what="volume") -> tuple[int, int, int]:
    """(nz, ny, nx) from file dims in x-fastest order: 2D becomes one slice, trailing 1s are dropped."""
    dims = [int(d) for d in dims_xyz]
    while len(dims) > 3 and dims[-1] == 1:
        dims.pop()
    if len(dims) > 3:
        raise LoadError(f"{what} has {len(dims)} dimensions, shape {tuple(int(d) for d in dims_xyz)} "
                        "(x fastest); lvox reads one 3D scalar volume", path=path)
    if len(dims) < 2:
        raise LoadError(f"{what} has {len(dims)} dimension(s), shape {tuple(dims)}; expected a 3D volume", path=path)
    dims += [1] * (3 - len(dims))
    if min(dims) < 1:
        raise LoadError(f"{what} is empty: shape {tuple(dims)} (x fastest)", path=path)
    nx, ny, nz = dims
    return nz, ny, nx


def _shown(values) -> str:
    return "(" + ", ".join(f"{float(v):g}" for v in values) + ")"


def _check_numbers(values, field: str, path, *, count: int | None = None, spacing: bool = False,
                   unknown_nan: bool = False) -> np.ndarray:
    """A header's list of numbers as floats, checked: ``count`` of them, each finite (NaN passes when
    ``unknown_nan``: a format's "not known"); a ``spacing`` from MIN_VOXEL_MM to MAX_VOXEL_MM, anything
    else within MAX_WORLD_MM. Beyond those, float32 positions in the renderer overflow or lose all precision."""
    with np.errstate(invalid="ignore"):  # a signalling NaN from a file raises the flag: it is refused below
        v = np.asarray(values, dtype=float).ravel()
    if count is not None and v.size != count:
        raise LoadError(f"{field} has {v.size} values, expected {count}", path=path)
    limit = MAX_VOXEL_MM if spacing else MAX_WORLD_MM
    for i, x in enumerate(v):
        if np.isnan(x) and unknown_nan:
            continue
        where = f"{field} = {_shown(v)}: entry {i} is {x:g}," if v.size > 1 else f"{field} is {x:g},"
        if not np.isfinite(x):
            raise LoadError(f"{where} not a finite number", path=path)
        if spacing and x <= 0:
            raise LoadError(f"{where} expected a positive spacing", path=path)
        if spacing and x < MIN_VOXEL_MM:
            raise LoadError(f"{where} below the {MIN_VOXEL_MM:g} mm lvox accepts (a damaged header?)", path=path)
        if abs(x) > limit:
            raise LoadError(f"{where} beyond the {limit:g} mm lvox accepts (a damaged header?)", path=path)
    return v


def _check_world(m: np.ndarray, path, fields: str) -> np.ndarray:
    """The placement assembled from ``fields`` must be finite and usable by lvox's float32 core."""
    if not np.isfinite(m).all():
        raise LoadError(f"{fields} give a non-finite placement {np.round(m[:3], 6).tolist()}", path=path)
    problem = world_from_voxel_problem(m, fields)
    if problem:
        raise LoadError(problem, path=path)
    return m


def _matrix(columns, origin) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = np.asarray(columns, float)
    m[:3, 3] = np.asarray(origin, float)
    return m


def _open_file(path: Path):
    """``path`` opened for binary reading; anything but a regular file is refused (see open_regular)."""
    return open_regular(path, what="volume data")


def _memmap(path: Path, dtype, offset: int, shape, order: str = "C") -> np.memmap:
    """A read-only map of ``path``: nothing is read until a slice is used, and the file cannot change."""
    with _open_file(path) as f:
        return np.memmap(f, dtype=dtype, mode="r", offset=offset, shape=shape, order=order)


def _data_file(path: Path, name: str, field: str) -> Path:
    """The data file that ``field`` of the header ``path`` names: it must exist and be a regular file
    (a FIFO or device would block the reader or feed it without end)."""
    if "\0" in name:
        raise LoadError(f"{field} names the data file {name[:60]!r}, which holds a NUL byte (damaged header?)",
                        path=path)
    data = Path(name) if os.path.isabs(name) else path.parent / name
    try:
        regular_file(data, what="data")
    except LoadError as e:
        problem = "does not exist" if not os.path.exists(data) else e.message
        raise LoadError(f"the data file {name!r} named by {field} {problem} ({data})", path=path) from None
    return data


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


# --------------------------------------------------------------------------------------------------
# NRRD: the header's lines are split here (bounded, exact integers) and each field's value is parsed by
# pynrrd on its own, so an error names the field. The data are read here, never whole by pynrrd.

_NRRD_TYPES = {
    "i1": ("signed char", "int8", "int8_t"),
    "u1": ("uchar", "unsigned char", "uint8", "uint8_t"),
    "i2": ("short", "short int", "signed short", "signed short int", "int16", "int16_t"),
    "u2": ("ushort", "unsigned short", "unsigned short int", "uint16", "uint16_t"),
    "i4": ("int", "signed int", "int32", "int32_t"),
    "u4": ("uint", "unsigned int", "uint32", "uint32_t"),
    "i8": ("longlong", "long long", "long long int", "signed long long", "signed long long int", "int64", "int64_t"),
    "u8": ("ulonglong", "unsigned long long", "unsigned long long int", "uint64", "uint64_t"),
    "f4": ("float",),
    "f8": ("double",),
}
_NRRD_TYPE_OF = {name: code for code, names in _NRRD_TYPES.items() for name in names}
_NRRD_ENCODINGS = {"raw": "raw", "gzip": "gzip", "gz": "gzip", "bzip2": "bzip2", "bz2": "bzip2", "ascii": "ascii",
                   "text": "ascii", "txt": "ascii"}

# lvox's frame is LPS; these flip a space's axes into it.
_NRRD_SPACES = {
    "left-posterior-superior": (1, 1, 1), "lps": (1, 1, 1),
    "right-anterior-superior": (-1, -1, 1), "ras": (-1, -1, 1),
    "left-anterior-superior": (1, -1, 1), "las": (1, -1, 1),
    "scanner-xyz": (1, 1, 1), "3d-right-handed": (1, 1, 1), "3d-left-handed": (1, 1, 1),
}
_UNITS_TO_MM = {"mm": 1.0, "millimeter": 1.0, "millimeters": 1.0, "cm": 10.0, "m": 1000.0, "meter": 1000.0,
                "um": 1e-3, "µm": 1e-3, "micron": 1e-3, "microns": 1e-3}
_NRRD_MAX_HEADER = 1 << 20  # real headers are a few KiB; the bound keeps a damaged file from being read whole
_NRRD_MAX_DIMENSION = 16    # teem's NRRD_DIM_MAX
# The fields whose values pynrrd parses for lvox.
_NRRD_PARSED = ("type", "encoding", "endian", "space", "space directions", "spacings", "space origin", "space units",
                "data file", "datafile")


@dataclass
class _NrrdHeader:
    fields: dict          # pynrrd's parsed value of each field lvox reads
    raw: dict             # each field's text
    data_start: int       # byte just past the blank line that ends the header (or the file's end)
    ended: bool           # whether that blank line is there


def _nrrd_read_header(path: Path) -> _NrrdHeader:
    import nrrd

    with _open_file(path) as f:
        head = f.read(_NRRD_MAX_HEADER + 1)
    lines = io.BytesIO(head).readlines()  # split at b"\n" only, as pynrrd does
    magic = lines[0].decode("ascii", "replace").rstrip()
    if not re.fullmatch(r"NRRD000[1-5]", magic):
        raise LoadError(f"NRRD magic line {magic[:20]!r} is not NRRD0001 to NRRD0005", path=path)
    raw, offset, ended = {}, len(lines[0]), False
    for number, line in enumerate(lines[1:], 2):
        offset += len(line)
        if offset > _NRRD_MAX_HEADER:
            raise LoadError(f"NRRD header has no blank line within its first {_NRRD_MAX_HEADER >> 20} MiB (a damaged "
                            "header, or data without the blank line before it?)", path=path)
        text = line.decode("ascii", "ignore").rstrip()
        if text.startswith("#"):
            continue
        if not text:
            ended = True
            break
        match = re.match(r"([^:]*):=?(.*)", text)
        if not match or not match.group(1).strip():
            raise LoadError(f"NRRD header line {number} {text[:60]!r} is not 'field: value' (damaged header?)",
                            path=path)
        key, value = match.group(1).strip(), match.group(2).strip()
        if key in raw:
            raise LoadError(f"NRRD header line {number} repeats the field {key!r}", path=path)
        raw[key] = value
        if key in ("data file", "datafile") and value.upper().startswith("LIST"):
            break  # file names follow, one a line (refused below)
    fields = {}
    for key, value in raw.items():
        if key not in _NRRD_PARSED:
            continue  # integers are parsed exactly elsewhere (pynrrd goes through float64); the rest lvox ignores
        try:
            fields.update(nrrd.read_header([magic, f"{key}: {value}"]))
        except Exception as e:  # pynrrd's value parsers raise NRRDError, ValueError, IndexError...
            raise LoadError(f"NRRD field {key!r} = {value[:60]!r} cannot be read ({type(e).__name__}: {e})",
                            path=path) from None
    return _NrrdHeader(fields, raw, offset, ended)


def _nrrd_int(header: _NrrdHeader, names, path, default=None, low=0) -> int | None:
    key = next((n for n in names if n in header.raw), None)
    if key is None:
        return default
    value = header.raw[key]
    if not re.fullmatch(r"[+-]?\d{1,19}", value) or int(value) < low:
        raise LoadError(f"NRRD {key!r} = {value[:60]!r}: expected a whole number >= {low}", path=path)
    return int(value)


def _nrrd_sizes(header: _NrrdHeader, path) -> list[int]:
    for key in ("dimension", "type", "encoding", "sizes"):
        if key not in header.raw:
            raise LoadError(f"NRRD header has no {key!r} field", path=path)
    dimension = _nrrd_int(header, ["dimension"], path, low=1)
    if dimension > _NRRD_MAX_DIMENSION:
        raise LoadError(f"NRRD 'dimension' = {dimension}: expected at most {_NRRD_MAX_DIMENSION} axes", path=path)
    tokens = header.raw["sizes"].split()
    if not all(re.fullmatch(r"[+-]?\d{1,19}", t) for t in tokens):
        raise LoadError(f"NRRD 'sizes' = {header.raw['sizes'][:60]!r}: expected whole numbers", path=path)
    if len(tokens) != dimension:
        raise LoadError(f"NRRD 'sizes' has {len(tokens)} values but 'dimension' is {dimension}; expected one per axis",
                        path=path)
    return _check_counts(tokens, "NRRD 'sizes'", path)


def _nrrd_per_axis(header: _NrrdHeader, key: str, n: int, path) -> np.ndarray | None:
    """A per-axis field (one entry per axis, in file order), checked to have ``n`` entries."""
    value = header.fields.get(key)
    if value is None:
        return None
    value = np.asarray(value, dtype=float)
    if value.ndim == 0 or len(value) != n:
        count = 1 if value.ndim == 0 else len(value)
        raise LoadError(f"NRRD {key!r} has {count} entries but 'dimension' is {n}; expected one per axis", path=path)
    return value


def _nrrd_world(header: _NrrdHeader, sizes, axes, path):
    """world_from_voxel (LPS mm) of the spatial axes ``axes`` of an NRRD header."""
    fields = header.fields
    space = str(fields.get("space", "")).strip().lower()
    if space and space not in _NRRD_SPACES:
        raise LoadError(f"NRRD space {fields['space']!r} is not a 3D space lvox knows "
                        f"(expected one of {', '.join(sorted(_NRRD_SPACES))})", path=path)
    flip = np.array(_NRRD_SPACES.get(space, (1, 1, 1)), float)
    columns = np.zeros((3, 3))
    directions = _nrrd_per_axis(header, "space directions", len(sizes), path)
    if directions is not None:
        used = "'space directions'"
        for c, axis in enumerate(axes):
            columns[: min(3, directions.shape[1]), c] = directions[axis][:3]
    else:
        used = "'spacings'"
        spacings = _nrrd_per_axis(header, "spacings", len(sizes), path)
        # NaN is NRRD's "no spacing known" (a unit step); anything else must be a real spacing.
        spacings = _check_numbers(np.ones(len(sizes)) if spacings is None else spacings, "NRRD 'spacings'", path,
                                  spacing=True, unknown_nan=True)
        for c, axis in enumerate(axes):
            columns[c, c] = 1.0 if np.isnan(spacings[axis]) else spacings[axis]
    if len(axes) == 2:  # one slice: a unit step along the slice normal
        n = np.cross(columns[:, 0], columns[:, 1])
        columns[:, 2] = n / (np.linalg.norm(n) or 1.0)
    origin = np.zeros(3)
    if fields.get("space origin") is not None:
        o = _check_numbers(fields["space origin"], "NRRD 'space origin'", path)
        if directions is not None and len(o) != directions.shape[1]:
            raise LoadError(f"NRRD 'space origin' has {len(o)} values but 'space directions' have "
                            f"{directions.shape[1]}", path=path)
        if len(o) > 3:
            raise LoadError(f"NRRD 'space origin' has {len(o)} values; lvox reads 3D spaces", path=path)
        origin[: len(o)] = o
        used += " and 'space origin'"
    # "space units" name the unit of each world axis; lvox works in mm.
    units = [str(u).strip().lower() for u in (fields.get("space units") or [])][:3]
    unknown = sorted({u for u in units if u and u not in _UNITS_TO_MM})
    if unknown:
        warnings.warn(f"{path}: NRRD space units {unknown} are unknown; assuming millimetres", LvoxWarning,
                      stacklevel=4)
    to_mm = np.ones(3)
    to_mm[: len(units)] = [_UNITS_TO_MM.get(u, 1.0) for u in units]
    m = np.diag([*flip, 1.0]) @ _matrix(to_mm[:, None] * columns, to_mm * origin)
    return _check_world(m, path, f"NRRD {used}" + (" (in mm)" if units else "")), space or None


def _nrrd_spatial_axes(header: _NrrdHeader, sizes, path) -> list[int]:
    """The spatial axes: those with a direction (or, without directions, the first three and any
    other of size > 1). Any other ("none") axis must have size 1."""
    directions = _nrrd_per_axis(header, "space directions", len(sizes), path)
    if directions is None:
        return [a for a in range(len(sizes)) if a < 3 or sizes[a] != 1]
    if directions.ndim != 2 or directions.shape[1] > 3:
        raise LoadError(f"NRRD 'space directions' are vectors of {directions.shape[-1]} numbers; lvox reads 3D "
                        "spaces", path=path)
    # pynrrd writes a "none" axis as a row of NaN; a row with some NaN or an infinity is damaged.
    none = [bool(np.isnan(v).all()) for v in directions]
    for axis, v in enumerate(directions):
        if not none[axis]:
            _check_numbers(v, f"NRRD 'space directions' of axis {axis}", path)
    extra = [a for a in range(len(sizes)) if none[a] and sizes[a] != 1]
    if extra:
        raise LoadError(f"NRRD sizes {tuple(sizes)} have non-spatial axes {extra} of size "
                        f"{[sizes[a] for a in extra]} (vectors, channels or time); lvox reads one 3D scalar "
                        "volume", path=path)
    return [a for a in range(len(sizes)) if not none[a]]


def _skip_lines(data_path: Path, start: int, lines: int, path) -> int:
    """The byte just past ``lines`` more newlines from ``start``, found in bounded reads."""
    if not lines:
        return start
    with _open_file(data_path) as f:
        f.seek(start)
        position = start
        while chunk := f.read(1 << 20):
            at = -1
            while lines and (at := chunk.find(b"\n", at + 1)) >= 0:
                lines -= 1
            if not lines:
                return position + at + 1
            position += len(chunk)
    raise LoadError(f"NRRD 'line skip' goes past the end of {data_path.name} ({lines} more lines to skip)",
                    path=path)


def _open_nrrd(path: Path) -> _Source:
    header = _nrrd_read_header(path)
    sizes = _nrrd_sizes(header, path)
    fields = header.fields
    type_name = str(fields["type"]).strip().lower()
    if type_name not in _NRRD_TYPE_OF:
        raise LoadError(f"unsupported NRRD voxel type {fields['type']!r} (expected integers or floats)", path=path)
    encoding = str(fields["encoding"]).strip().lower()
    if encoding not in _NRRD_ENCODINGS:
        raise LoadError(f"unsupported NRRD encoding {fields['encoding']!r} (raw, gzip, bzip2 or ascii)", path=path)
    kind = _NRRD_ENCODINGS[encoding]
    code = _NRRD_TYPE_OF[type_name]
    endian = str(fields.get("endian", "little")).strip().lower()
    if endian not in ("little", "big"):
        raise LoadError(f"NRRD 'endian' = {fields['endian']!r}: expected little or big", path=path)
    dtype = np.dtype(code if code[1] == "1" else ("<" if endian == "little" else ">") + code)
    spatial = _nrrd_spatial_axes(header, sizes, path)
    shape = _spatial_shape([sizes[a] for a in spatial], path, "NRRD volume")
    world, space = _nrrd_world(header, sizes, spatial[:3], path)
    name = fields.get("data file", fields.get("datafile"))
    data_file = None
    if name is not None:
        name = str(name).strip()
        if name.upper().startswith("LIST") or "%" in name:
            raise LoadError(f"NRRD data split over several files ({name!r}) is not supported", path=path)
        data_file = _data_file(path, name, "the header")
    elif not header.ended:
        raise LoadError("NRRD header ends without the blank line that comes before the data (truncated file?)",
                        path=path)
    data_path, start = (data_file, 0) if data_file else (path, header.data_start)
    values = math.prod(sizes)  # Python ints: no overflow whatever the header says
    needed = values * dtype.itemsize
    line_skip = _nrrd_int(header, ["line skip", "lineskip"], path, default=0)
    byte_skip = _nrrd_int(header, ["byte skip", "byteskip"], path, default=0, low=-1)
    start = _skip_lines(data_path, start, line_skip, path)
    available = data_path.stat().st_size - start
    where = "" if data_path == path else f" in {data_path.name}"
    meta = {"space": space, "encoding": encoding, "data_file": str(data_file) if data_file else None}
    if kind == "raw":
        offset = _check_raw_size(data_path, start, byte_skip, needed, sizes, type_name, path)
        data = _memmap(data_path, dtype, offset, shape)
        return _Source(shape, dtype, world, lambda k0, k1: data[k0:k1], holds_all=False, metadata=meta)
    if kind in ("gzip", "bzip2"):
        def precheck():
            if kind == "gzip":
                _check_deflated(needed + max(byte_skip, 0), available, f"the gzip data{where}", path,
                                f"NRRD sizes {tuple(sizes)} of {type_name}")

        def open_data():
            return _Decompressed(data_path, start, kind)

        def data_at_end() -> int:  # byte skip -1: the data are the last bytes of the decompressed stream
            total = _decompressed_size(data_path, start, kind, "NRRD", path)
            if total < needed:
                raise LoadError(f"NRRD data{where} decompress to {total} bytes but sizes {tuple(sizes)} of "
                                f"{type_name} need {needed} (truncated file?)", path=path)
            return total - needed
        # byte skip counts decompressed bytes.
        read = _Stream(open_data, shape, dtype, path, "NRRD", byte_skip if byte_skip >= 0 else data_at_end)
        return _Source(shape, dtype, world, read, holds_all=False, metadata=meta, close=read.close,
                       precheck=precheck)
    # ascii
    if byte_skip == -1:
        raise LoadError("NRRD 'byte skip' = -1 (data at the end of the file) does not apply to ascii data", path=path)
    start += byte_skip

    def precheck():  # every value takes at least one character and one separator
        if available - byte_skip < 2 * values - 1:
            raise LoadError(f"NRRD ascii data{where} has {max(available - byte_skip, 0)} bytes, too few for the "
                            f"{values} values sizes {tuple(sizes)} need (truncated file?)", path=path)
    return _Source(shape, dtype, world, _whole(lambda: _read_ascii(data_path, start, values, dtype, shape, path)),
                   metadata=meta, precheck=precheck)


def _read_ascii(data_path: Path, start: int, count: int, dtype: np.dtype, shape, path) -> np.ndarray:
    """``count`` whitespace-separated numbers from ``start``, parsed a bounded chunk at a time."""
    out = np.empty(count, dtype)
    parse = np.float64 if dtype.kind == "f" else np.int64 if dtype.kind == "i" else np.uint64
    got, tail = 0, b""
    with _open_file(data_path) as f:
        f.seek(start)
        while True:
            chunk = f.read(1 << 20)
            text = tail + chunk
            cut = len(text) if not chunk else max(text.rfind(c) for c in (b" ", b"\n", b"\t", b"\r")) + 1
            if chunk and cut == 0 and len(text) > 4096:
                raise LoadError(f"NRRD ascii data has a {len(text)}-byte run without a separator (not ascii "
                                "numbers?)", path=path)
            tokens, tail = text[:cut].split(), text[cut:]
            if got + len(tokens) > count:
                raise LoadError(f"NRRD ascii data hold more than the {count} values sizes need", path=path)
            if tokens:
                try:
                    with np.errstate(over="ignore", invalid="ignore"):  # float overflow is an inf, found later
                        values = np.array(tokens).astype(parse)
                except (ValueError, OverflowError):
                    bad = next((t for t in tokens if not _parses(t, parse)), tokens[0])
                    raise LoadError(f"NRRD ascii data near value {got}: {bad[:30]!r} ... is not a list of "
                                    f"{dtype} numbers", path=path) from None
                if dtype.kind in "iu":
                    info = np.iinfo(dtype)
                    if values.min() < info.min or values.max() > info.max:
                        raise LoadError(f"NRRD ascii data near value {got} hold numbers outside the {dtype} range "
                                        f"[{info.min}, {info.max}]", path=path)
                with np.errstate(over="ignore"):
                    out[got: got + len(tokens)] = values
                got += len(tokens)
            if not chunk:
                break
    if got < count:
        raise LoadError(f"NRRD ascii data hold {got} values but sizes need {count} (truncated file?)", path=path)
    return out.reshape(shape)


def _parses(token: bytes, parse) -> bool:
    try:
        np.array([token]).astype(parse)
    except (ValueError, OverflowError):
        return False
    return True


def _check_raw_size(data_path: Path, start: int, byte_skip: int, needed: int, sizes, type_name, path) -> int:
    """The byte offset of raw NRRD data, after checking that the file holds exactly that many bytes."""
    size = data_path.stat().st_size
    if byte_skip == -1:  # the data are the last bytes of the file
        available = size - start
        start = size - needed
    else:
        start += byte_skip
        available = size - start
    # With -1 the data are the file's last bytes: they need only fit after the header.
    if available < needed or (byte_skip != -1 and available != needed):
        where = "" if data_path == path else f" in {data_path.name}"
        raise LoadError(f"NRRD data{where} has {max(available, 0)} bytes but sizes {tuple(sizes)} of {type_name} need "
                        f"{needed}" + (" (truncated file?)" if available < needed else ""), path=path)
    return start


# --------------------------------------------------------------------------------------------------
# NIfTI: the header is read and checked here, field by field; nibabel turns the checked header into
# its affine. The extensions between header and data are skipped, never parsed (their sizes are
# 32-bit counts that nibabel would allocate).

_NIFTI_UNITS_TO_MM = {"meter": 1000.0, "mm": 1.0, "micron": 1e-3, "unknown": 1.0}
_NIFTI_SPACE_UNITS = {0: "unknown", 1: "meter", 2: "mm", 3: "micron"}
_NIFTI_TYPES = {2: "u1", 4: "i2", 8: "i4", 16: "f4", 64: "f8", 256: "i1", 512: "u2", 768: "u4", 1024: "i8",
                1280: "u8"}
_NIFTI_OTHER_TYPES = {1: "binary", 32: "complex64", 128: "RGB24", 1536: "float128", 1792: "complex128",
                      2048: "complex256", 2304: "RGBA32"}
_NIFTI_XFORM_CODES = range(6)  # unknown, scanner, aligned, Talairach, MNI, template
_NIFTI_VERSIONS = {348: (1, 352), 540: (2, 544)}  # sizeof_hdr -> (version, first byte a single file's data may use)


def _nifti_header_block(path: Path, compressed: bool) -> bytes:
    """The first 540 bytes (at most) of the header, read without decompressing more than that."""
    with _open_file(path) as f:
        head = f.read(1 << 16)
    if not compressed:
        return head[:540]
    try:  # a decompressor object gives what there is of a damaged stream, and no more than asked
        return zlib.decompressobj(16 + zlib.MAX_WBITS).decompress(head, 540)
    except zlib.error as e:
        raise LoadError(f"not a readable gzip stream: {e}", path=path) from None


def _nifti_fields(block: bytes, path: Path):
    """(nibabel header class, the header's fields in its byte order, NIfTI version, single file or pair)."""
    import nibabel as nib

    for order in "<>":  # sizeof_hdr tells the byte order
        size = struct.unpack(order + "i", block[:4])[0] if len(block) >= 4 else 0
        if size in _NIFTI_VERSIONS:
            break
    else:
        raise LoadError(f"NIfTI sizeof_hdr is not 348 or 540 (first bytes {block[:4]!r})", path=path)
    version = _NIFTI_VERSIONS[size][0]
    if len(block) < size:
        raise LoadError(f"NIfTI-{version} header is truncated: {len(block)} of {size} bytes", path=path)
    module = nib.nifti1 if version == 1 else nib.nifti2
    fields = np.frombuffer(block[:size], dtype=module.header_dtype.newbyteorder(order)).copy()[0]
    magic = bytes(fields["magic"])[:3]
    single = magic in (b"n+1", b"n+2")
    cls = getattr(module, f"Nifti{version}{'' if single else 'Pair'}Header")
    return cls, fields, version, single


def _nifti_check(fields, version: int, single: bool, path: Path):
    """Each field lvox reads, checked: (dims, dtype, data offset, slope, inter, space units, affine source)."""
    ndim = int(fields["dim"][0])
    if not 1 <= ndim <= 7:
        raise LoadError(f"NIfTI dim[0] = {ndim}: expected a dimension count in 1..7", path=path)
    dims = _check_counts(fields["dim"][1: ndim + 1], f"NIfTI dim[1..{ndim}]", path, "dim[{}]", first=1)
    code = int(fields["datatype"])
    if code not in _NIFTI_TYPES:
        name = _NIFTI_OTHER_TYPES.get(code)
        what = f"({name}) is not a type lvox reads" if name else "is not a NIfTI type code (damaged header?)"
        raise LoadError(f"NIfTI datatype {code} {what}; lvox reads 8- to 64-bit integers, float32 and float64",
                        path=path)
    order = fields.dtype["sizeof_hdr"].byteorder
    dtype = np.dtype(_NIFTI_TYPES[code]).newbyteorder(order)
    offset = float(fields["vox_offset"])
    least = _NIFTI_VERSIONS[348 if version == 1 else 540][1] if single else 0
    if not (np.isfinite(offset) and offset.is_integer() and offset >= least):
        raise LoadError(f"NIfTI vox_offset = {offset:g}: expected a whole byte offset of at least {least}", path=path)
    slope, inter = float(fields["scl_slope"]), float(fields["scl_inter"])
    if np.isinf(slope):
        raise LoadError(f"NIfTI scl_slope = {slope}: expected a finite number (0 or NaN for no scaling)", path=path)
    if slope == 0 or np.isnan(slope):  # NIfTI's "no scaling"
        slope, inter = 1.0, 0.0
    elif not np.isfinite(inter):
        raise LoadError(f"NIfTI scl_inter = {inter} with scl_slope = {slope:g}: expected a finite number", path=path)
    if dtype.kind in "iu":  # integers scaled past float32's range would be infinite HU
        info = np.iinfo(dtype)
        if abs(slope) * max(-float(info.min), float(info.max)) + abs(inter) > float(np.finfo(np.float32).max):
            raise LoadError(f"NIfTI scl_slope = {slope:g}, scl_inter = {inter:g} scale {dtype} values beyond float32",
                            path=path)
    units_code = int(fields["xyzt_units"]) & 0x07
    if units_code not in _NIFTI_SPACE_UNITS:
        raise LoadError(f"NIfTI xyzt_units = {int(fields['xyzt_units'])} gives space unit code {units_code}, expected "
                        "0 (unknown), 1 (m), 2 (mm) or 3 (micron)", path=path)
    for key in ("sform_code", "qform_code"):
        if int(fields[key]) not in _NIFTI_XFORM_CODES:
            raise LoadError(f"NIfTI {key} = {int(fields[key])}: expected 0..5", path=path)
    # The fields behind the affine nibabel will choose (sform, else qform, else pixdim).
    source = "sform" if int(fields["sform_code"]) else "qform" if int(fields["qform_code"]) else "pixdim"
    if source == "sform":
        for row in ("srow_x", "srow_y", "srow_z"):
            _check_numbers(fields[row], f"NIfTI {row}", path)
    else:
        for axis in range(1, 4):  # a missing axis (2D) may leave its pixdim 0, as nibabel reads it: a unit step
            pixdim = float(fields["pixdim"][axis])
            if not (axis > ndim and pixdim == 0):
                _check_numbers([pixdim], f"NIfTI pixdim[{axis}]", path, spacing=True)
        if source == "qform":
            _check_numbers([fields[k] for k in ("quatern_b", "quatern_c", "quatern_d")], "NIfTI quatern_b/c/d", path)
            _check_numbers([fields[k] for k in ("qoffset_x", "qoffset_y", "qoffset_z")], "NIfTI qoffset_x/y/z", path)
            bcd = np.array([fields[k] for k in ("quatern_b", "quatern_c", "quatern_d")], float)
            if bcd @ bcd > 1 + 1e-6:
                raise LoadError(f"NIfTI quatern_b/c/d = {_shown(bcd)} are no rotation (their squares add up to "
                                f"{bcd @ bcd:g}, more than 1)", path=path)
    return dims, dtype, int(offset), slope, inter, _NIFTI_SPACE_UNITS[units_code], source


def _nifti_affine(cls, fields, source: str, path) -> np.ndarray:
    """nibabel's affine (RAS+) of the checked header: sform, qform or the pixdim fallback."""
    from nibabel.spatialimages import HeaderDataError

    fixed = np.array([fields])  # a copy, so the fixes below stay here
    pixdim = fixed["pixdim"][0]
    if pixdim[0] not in (-1, 1):  # qfac: the standard reads anything else as 1
        pixdim[0] = 1
    pixdim[1:4] = np.where(pixdim[1:4] == 0, 1, pixdim[1:4])  # only a missing axis's pixdim can be 0 here
    fixed["pixdim"][0] = pixdim
    try:
        header = cls(binaryblock=fixed.tobytes(), check=False)
        return np.asarray(header.get_best_affine(), float)
    except (HeaderDataError, ValueError) as e:
        raise LoadError(f"NIfTI {source} does not give an affine: {e}", path=path) from None


def _nifti_image_file(path: Path, single: bool) -> Path:
    if single:
        return path
    for suffix in (".img", ".IMG"):  # the pair's data: same name, .img
        image = path.with_suffix(suffix)
        if os.path.lexists(image):
            return _data_file(path, image.name, "the .hdr/.img pair")
    raise LoadError(f"the NIfTI image file {path.with_suffix('.img').name} does not exist", path=path)


def _open_nifti(path: Path, compressed: bool) -> _Source:
    cls, fields, version, single = _nifti_fields(_nifti_header_block(path, compressed), path)
    dims, stored, offset, slope, inter, units, source = _nifti_check(fields, version, single, path)
    shape = _spatial_shape(dims, path, "NIfTI volume")
    nz, ny, nx = shape
    needed = math.prod(dims) * stored.itemsize
    image_file = path if compressed else _nifti_image_file(path, single)
    if not compressed:
        size = image_file.stat().st_size
        if size < offset + needed:
            where = "" if image_file == path else f" {image_file.name}"
            raise LoadError(f"NIfTI file{where} has {size} bytes but a {tuple(dims)} volume of {stored} at offset "
                            f"{offset} needs {offset + needed} (truncated file?)", path=path)
    affine = _nifti_affine(cls, fields, source, path)
    affine[:3, :] *= _NIFTI_UNITS_TO_MM[units]
    fields_used = {"sform": "srow_x/y/z", "qform": "quatern_b/c/d, qoffset_x/y/z and pixdim",
                   "pixdim": "pixdim"}[source]
    # RAS+ -> LPS
    world = _check_world(np.diag([-1.0, -1.0, 1.0, 1.0]) @ affine, path, f"NIfTI {source} ({fields_used})")
    meta = {"affine_from": source, "space_units": units, "scl_slope": slope, "scl_inter": inter}
    if compressed:
        # The voxels follow the header at ``offset``, x fastest: slices stream out of the gzip in order.
        def precheck():
            _check_deflated(offset + needed, path.stat().st_size, "the gzip file", path,
                            f"NIfTI vox_offset {offset} and dims {tuple(dims)} of {stored}")
        stream = _Stream(lambda: _Decompressed(path, 0, "gzip"), shape, stored, path, "NIfTI", offset)
        return _Source(shape, stored, world, stream, slope=slope, inter=inter, holds_all=False, metadata=meta,
                       close=stream.close, precheck=precheck)
    # A read-only map in file order (x fastest), which is lvox's (k, j, i) in C order.
    volume = _memmap(image_file, stored, offset, shape)
    return _Source(shape, stored, world, lambda k0, k1: volume[k0:k1], slope=slope, inter=inter, holds_all=False,
                   metadata=meta)


# --------------------------------------------------------------------------------------------------
# MetaImage (header checked here, data read by SimpleITK)

_MET_TYPES = {"MET_CHAR": 1, "MET_UCHAR": 1, "MET_SHORT": 2, "MET_USHORT": 2, "MET_INT": 4, "MET_UINT": 4,
              "MET_LONG": 4, "MET_ULONG": 4, "MET_LONG_LONG": 8, "MET_ULONG_LONG": 8, "MET_FLOAT": 4, "MET_DOUBLE": 8}
_MET_MAX_HEADER = 1 << 16


def _metaimage_header(path: Path) -> tuple[dict, int, bytes]:
    """The MetaImage fields, the byte length of the header (ElementDataFile is its last line) and
    the header's bytes (a file list may follow that line)."""
    fields: dict[str, str] = {}
    length = 0
    with _open_file(path) as f:
        head = f.read(_MET_MAX_HEADER)  # headers are short; the binary data may follow at once
    for raw in head.splitlines(keepends=True):
        length += len(raw)
        line = raw.decode("latin-1").strip()
        if not line:
            continue
        key, sep, value = line.partition("=")
        if not sep:
            if length == len(head) and len(head) < _MET_MAX_HEADER:  # the file ends inside this line
                break
            raise LoadError(f"MetaImage header line {line[:60]!r} is not 'Key = Value'", path=path)
        fields[key.strip()] = value.strip()
        if key.strip() == "ElementDataFile":
            break
    if "ElementDataFile" not in fields:
        raise LoadError("MetaImage header ends without its ElementDataFile line (truncated file?)", path=path)
    return fields, length, head


def _metaimage_int(fields: dict, key: str, default: str, path, low: int) -> int:
    value = fields.get(key, default).strip()
    if not re.fullmatch(r"[+-]?\d{1,19}", value) or int(value) < low:
        raise LoadError(f"MetaImage {key} = {value[:60]!r}: expected a whole number >= {low}", path=path)
    return int(value)


def _metaimage_files(fields: dict, head: bytes, length: int, dims: list[int], path: Path) -> list[Path]:
    """The data files of a MetaImage split over several files (``LIST`` or a ``%d`` pattern), each a
    regular file, so that ITK opens no FIFO or device."""
    name = fields["ElementDataFile"]
    words = name.split()
    slices = math.prod(dims[-1:])  # files hold one slice or more: there are never more files than slices
    if words[0].upper() == "LIST":
        names = head[length:].decode("latin-1").split()
        if len(head) >= _MET_MAX_HEADER and len(names) < slices:
            raise LoadError(f"MetaImage file list goes past the first {_MET_MAX_HEADER >> 10} KiB of the header",
                            path=path)
    else:
        if len(words) != 4 or not all(re.fullmatch(r"[+-]?\d{1,9}", w) for w in words[1:]):
            raise LoadError(f"MetaImage ElementDataFile = {name[:60]!r}: a file pattern needs 'name%d.raw first "
                            "last step'", path=path)
        first, last, step = (int(w) for w in words[1:])
        count = len(range(first, last + 1, step)) if step else -1
        if not 1 <= count <= slices:
            raise LoadError(f"MetaImage ElementDataFile = {name[:60]!r} names {count if count >= 0 else 'endless'} "
                            f"files, expected 1 to {slices} (one per slice at most)", path=path)
        try:
            names = [words[0] % i for i in range(first, last + 1, step)]
        except (TypeError, ValueError, OverflowError):
            raise LoadError(f"MetaImage ElementDataFile = {name[:60]!r}: {words[0]!r} is not a %d file pattern",
                            path=path) from None
    if not 1 <= len(names) <= slices:
        raise LoadError(f"MetaImage ElementDataFile = LIST names {len(names)} files, expected 1 to {slices}",
                        path=path)
    return [_data_file(path, n, "ElementDataFile") for n in names]


def _check_metaimage(path: Path) -> Callable[[], None]:
    """Checks the header before ITK sees it; returns the check of the data's size to run after the
    memory check (a compressed size bounds what the file can hold)."""
    fields, header_length, head = _metaimage_header(path)
    for key in ("NDims", "DimSize", "ElementType", "ElementDataFile"):
        if key not in fields:
            raise LoadError(f"MetaImage header has no {key} field", path=path)
    ndims = _metaimage_int(fields, "NDims", "", path, low=1)
    channels = _metaimage_int(fields, "ElementNumberOfChannels", "1", path, low=1)
    header_size = _metaimage_int(fields, "HeaderSize", "0", path, low=-1)
    # MetaIO sizes its buffers by NDims and trusts the counts below (a mismatch corrupts its memory).
    if not 1 <= ndims <= 8:
        raise LoadError(f"MetaImage NDims = {ndims} is not a dimension count in 1..8", path=path)
    counts = {"DimSize": ndims, "ElementSpacing": ndims, "ElementSize": ndims, "Offset": ndims, "Origin": ndims,
              "Position": ndims, "CenterOfRotation": ndims, "TransformMatrix": ndims * ndims,
              "Rotation": ndims * ndims, "Orientation": ndims * ndims}
    for key, count in counts.items():
        if key in fields:
            values = fields[key].split()
            try:
                [float(v) for v in values]
            except ValueError:
                raise LoadError(f"MetaImage {key} = {fields[key][:60]!r} is not a list of numbers", path=path) from None
            if len(values) != count:
                raise LoadError(f"MetaImage {key} has {len(values)} values, NDims = {ndims} needs {count}", path=path)
            # Placement: finite, spacings positive, all within what float32 positions can hold.
            if key in ("ElementSpacing", "ElementSize"):
                _check_numbers(values, f"MetaImage {key}", path, spacing=True)
            elif key != "DimSize":
                _check_numbers(values, f"MetaImage {key}", path)
    if not all(re.fullmatch(r"[+-]?\d{1,19}", v) for v in fields["DimSize"].split()):
        raise LoadError(f"MetaImage DimSize = {fields['DimSize'][:60]!r}: expected whole numbers", path=path)
    dims = _check_counts(fields["DimSize"].split(), "MetaImage DimSize", path)
    element = fields["ElementType"].upper()
    if element not in _MET_TYPES:
        raise LoadError(f"unsupported MetaImage ElementType {fields['ElementType']!r}", path=path)
    if channels != 1:
        raise LoadError(f"MetaImage has {channels} channels per voxel; lvox reads one scalar per voxel", path=path)
    _spatial_shape(dims, path, "MetaImage volume")
    data_name = fields["ElementDataFile"]
    compressed = fields.get("CompressedData", "False").strip().lower() == "true"
    if data_name.upper() == "LOCAL":
        data_path, start = path, header_length
    elif data_name.upper().startswith("LIST") or "%" in data_name:
        _metaimage_files(fields, head, header_length, dims, path)
        return lambda: None  # data over several files: ITK checks their sizes
    else:
        data_path, start = _data_file(path, data_name, "ElementDataFile"), 0
    available = data_path.stat().st_size - (start if header_size == -1 else start + header_size)
    where = "" if data_path == path else f" in {data_path.name}"
    needed = math.prod(dims) * _MET_TYPES[element]  # Python ints: no overflow whatever the header says
    if not compressed:
        if available < needed:
            raise LoadError(f"MetaImage data{where} has {max(available, 0)} bytes but DimSize {tuple(dims)} of "
                            f"{element} needs {needed} (truncated file?)", path=path)
        return lambda: None
    if "CompressedDataSize" in fields:
        declared = _metaimage_int(fields, "CompressedDataSize", "", path, low=1)
        if available < declared:
            raise LoadError(f"MetaImage compressed data{where} has {max(available, 0)} bytes but CompressedDataSize "
                            f"is {declared} (truncated file?)", path=path)
        available = declared
    # MetaIO compresses with zlib: check that the compressed bytes can hold DimSize's voxels.
    return lambda: _check_deflated(needed, available, f"the compressed data{where}", path,
                                   f"MetaImage DimSize {tuple(dims)} of {element}")


_SITK_DTYPES = {"8-bit signed integer": "i1", "8-bit unsigned integer": "u1", "16-bit signed integer": "i2",
                "16-bit unsigned integer": "u2", "32-bit signed integer": "i4", "32-bit unsigned integer": "u4",
                "64-bit signed integer": "i8", "64-bit unsigned integer": "u8", "32-bit float": "f4",
                "64-bit float": "f8"}


def _open_metaimage(path: Path) -> _Source:
    precheck = _check_metaimage(path)
    try:
        import SimpleITK as sitk
    except ImportError:
        raise LoadError("reading MetaImage needs SimpleITK (pip install SimpleITK, or lvox[formats])",
                        path=path) from None
    reader = sitk.ImageFileReader()
    reader.SetFileName(str(path))
    try:
        reader.ReadImageInformation()
        size, dim = reader.GetSize(), reader.GetDimension()
        components = reader.GetNumberOfComponents()
        pixel = sitk.GetPixelIDValueAsString(reader.GetPixelID())
        spacing, origin, direction = reader.GetSpacing(), reader.GetOrigin(), reader.GetDirection()
    except RuntimeError as e:
        raise LoadError(f"not a readable MetaImage: {_first_line(e)}", path=path) from None
    if components != 1 or pixel not in _SITK_DTYPES:
        raise LoadError(f"MetaImage voxels are {pixel} with {components} component(s); lvox reads one integer or "
                        "float per voxel", path=path)
    shape = _spatial_shape(size, path, "MetaImage volume")
    # ITK: point = origin + D @ (spacing * index), D row-major, in LPS.
    k = min(dim, 3)
    d, sp, o = np.eye(3), np.ones(3), np.zeros(3)
    d[:k, :k] = np.asarray(direction, float).reshape(dim, dim)[:k, :k]
    sp[:k], o[:k] = spacing[:k], origin[:k]
    world = _check_world(_matrix(d * sp, o), path, "MetaImage ElementSpacing, Offset and TransformMatrix")

    def load():
        try:
            image = reader.Execute()
        except RuntimeError as e:
            raise LoadError(f"cannot read the MetaImage data (damaged file?); ITK says: {_first_line(e)}",
                            path=path) from None
        values = sitk.GetArrayFromImage(image)
        if values.size != math.prod(shape):
            raise LoadError(f"ITK read {values.size} voxels where the header promised {math.prod(shape)}", path=path)
        return values.reshape(shape)
    return _Source(shape, np.dtype(_SITK_DTYPES[pixel]), world, _whole(load), metadata={"space": "LPS"},
                   precheck=precheck)


def _first_line(e: Exception) -> str:
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    errors = [ln for ln in lines if "ERROR" in ln or "Reason" in ln]
    return (errors[-1] if errors else lines[-1] if lines else type(e).__name__)[:300]


# --------------------------------------------------------------------------------------------------
# VTK image data (through lvox.viz._vtk, the only door to VTK)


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
        from lvox.viz import _vtk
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


_OPENERS = {
    "npy": _open_npy, "npz": _open_npz, "nrrd": _open_nrrd, "nifti": lambda p: _open_nifti(p, False),
    "nifti.gz": lambda p: _open_nifti(p, True), "nifti-pair": lambda p: _open_nifti(p, False),
    "metaimage": _open_metaimage, "vti": _open_vti, "vtk-legacy": _open_vti,
}


# --------------------------------------------------------------------------------------------------
# From a source to a Volume: memory check, non-finite values, downsampling, storage type.


def _slab_step(shape, factor: int) -> int:
    """Slices per chunk: a multiple of the factor, working set at most 64 MiB and a sixteenth of the volume."""
    nz, ny, nx = shape
    plane = ny * nx * 8
    budget = min(_CHUNK_BYTES, max(plane, nz * plane // 16))
    return max(factor, budget // plane // factor * factor)


def _hu(block: np.ndarray, src: _Source) -> np.ndarray:
    if not block.dtype.isnative:
        block = block.astype(block.dtype.newbyteorder("="))
    if src.slope == 1 and src.inter == 0:
        return block
    return block.astype(np.float64) * src.slope + src.inter


def _scan(src: _Source, step: int):
    """(non-finite count, min finite, max finite) over the whole volume."""
    bad, lo, hi = 0, math.inf, -math.inf
    for k0 in range(0, src.shape[0], step):
        block = _hu(src.read(k0, k0 + step), src)
        if block.dtype.kind == "f":
            finite = np.isfinite(block)
            bad += int(block.size - np.count_nonzero(finite))
            block = block[finite]
        if block.size:
            lo, hi = min(lo, float(block.min())), max(hi, float(block.max()))
    return bad, lo, hi


def _build(src: _Source, path: Path, fmt: str, downsample: int, storage: str | None, limit: int | None) -> Volume:
    nz, ny, nx = src.shape
    f = downsample
    out_shape = tuple(-(-n // f) for n in src.shape)
    maybe_int16 = storage == "int16" or (storage is None and f == 1 and src.integral)
    out_itemsize = 2 if (storage == "int16" or (maybe_int16 and src.fits_int16)) else 4
    step = _slab_step(src.shape, f)
    whole = nz * ny * nx * src.stored.itemsize if src.holds_all else 0
    chunk = min(step, nz) * ny * nx * 8
    try:
        # The factor check_memory proposes yields float32 voxels unless int16 storage was asked for.
        check_memory(math.prod(out_shape) * out_itemsize + whole + chunk, shape=src.shape,
                     itemsize=2 if storage == "int16" else 4, path=path, limit=limit, downsample=f)
    except LoadError as e:
        if not whole:
            raise
        raise LoadError(f"{e.message}; note that this format is read whole, which takes another {whole / 2**30:.1f} "
                        "GiB whatever the downsample factor", path=path) from None
    try:
        src.precheck()
        return _convert(src, path, fmt, f, storage, out_shape, maybe_int16, step)
    finally:
        src.close()


def _convert(src: _Source, path: Path, fmt: str, f: int, storage, out_shape, maybe_int16: bool, step: int) -> Volume:
    nz, ny, nx = src.shape
    bad, fill = 0, 0.0
    out_kind = storage
    needs_scan = src.stored.kind == "f" or (storage is None and maybe_int16 and not src.fits_int16)
    if needs_scan:
        bad, lo, hi = _scan(src, step)
        total = nz * ny * nx
        if bad == total:
            raise LoadError(f"all {total} voxels are NaN or infinite", path=path)
        # Like the raw and DICOM loaders: a voxel without a value shows nothing, i.e. air.
        fill = float(AIR_HU)
        if bad:
            warnings.warn(f"{path}: {bad} of {total} voxels are NaN or infinite; replaced by {AIR_HU} HU (air)",
                          LvoxWarning, stacklevel=4)
            lo = min(lo, fill)
        if out_kind is None and maybe_int16:
            out_kind = "int16" if (-32768 <= lo and hi <= 32767) else "float32"
    if out_kind is None:
        out_kind = "int16" if (maybe_int16 and src.fits_int16) else "float32"

    out = np.empty(out_shape, STORAGE_DTYPES[out_kind])
    for k0 in range(0, nz, step):
        block = _hu(src.read(k0, k0 + step), src)
        if bad:
            block = np.where(np.isfinite(block), block, fill)
        if f > 1:
            block = downsample_blocks(block, f)[0]
        out[k0 // f: k0 // f + len(block)] = to_storage(np.asarray(block), out_kind)

    m = np.array(src.world_from_voxel, float)
    if f > 1:
        # Each new voxel averages an f*f*f block: steps grow by f, voxel 0 sits at the first block's centre.
        centre = m @ np.array([(f - 1) / 2] * 3 + [1.0])
        m[:3, :3] *= f
        m[:3, 3] = centre[:3]
    metadata = {"source": str(path), "format": fmt, "stored_dtype": src.stored.name, "file_shape": src.shape,
                **{k: v for k, v in src.metadata.items() if v is not None}}
    if f > 1:
        metadata["downsample"] = f
    if bad:
        metadata["nonfinite_replaced"] = bad
    try:
        return Volume(out, m, metadata)
    except LoadError as e:
        raise LoadError(e.message, path=path) from None


def load_volume_file(path: str | os.PathLike, *, downsample: int = 1, storage: str | None = None,
                     memory_limit: int | None = None) -> Volume:
    """Reads a volume file (.npy, .npz, .nrrd, .nhdr, .nii, .nii.gz, .hdr, .mha, .mhd, .vti, legacy
    .vtk image data) into HU with ``world_from_voxel`` in LPS millimetres.

    The extension picks the reader and the file's content must agree with it. ``downsample`` (an
    integer factor) block-averages while reading; ``storage`` is ``"int16"``, ``"float32"`` or None
    (int16 when the file's values are whole numbers that fit, else float32). Before any voxel is read,
    the bytes needed are checked against ``memory_limit`` (see :func:`lvox.io.memory.check_memory`).
    NaN and infinite voxels become air (-1000 HU), with an LvoxWarning giving the count.
    ``metadata`` records the source, the format, the file's voxel type and (nz, ny, nx) shape, and
    what the format said about placement (NRRD ``space``, NIfTI ``affine_from`` and scaling, ...).
    Every failure is a :class:`~lvox.errors.LoadError` naming the file; the file is never modified.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "v.npy")
    ...     np.save(p, np.arange(64, dtype=np.int16).reshape(4, 4, 4))
    ...     v = load_volume_file(p, downsample=2)
    >>> v.hu.shape, v.hu.dtype.name, v.world_from_voxel[0].tolist()
    ((2, 2, 2), 'float32', [2.0, 0.0, 0.0, 0.5])
    >>> load_volume_file("scan.xyz")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: scan.xyz: unsupported volume format '.xyz'; supported: .npy, .npz, .nrrd, ... (or a raw spec)
    """
    path = Path(path)
    ext = _extension(path)
    if isinstance(downsample, bool) or not isinstance(downsample, (int, np.integer)) or downsample < 1:
        raise LoadError(f"downsample must be a positive integer, got {downsample!r}", path=path)
    if storage is not None and storage not in STORAGE_DTYPES:
        raise LoadError(f"storage {storage!r} must be one of {', '.join(STORAGE_DTYPES)} or None", path=path)
    expected = VOLUME_EXTENSIONS.get(ext)
    if expected is None:
        hint = ""
        if path.is_file():
            found = _safe_detect(path)
            if found in _CONTENT_EXTENSION:
                hint = f"; its content is {_CONTENT_NAMES[found]}: rename it to {_CONTENT_EXTENSION[found]}"
        raise LoadError(f"unsupported volume format {ext!r}; supported: {', '.join(VOLUME_EXTENSIONS)} "
                        f"(or a raw spec){hint}", path=path)
    regular_file(path, what="volume")  # missing, a folder, a FIFO or a device: refused without opening it
    if path.stat().st_size == 0:
        raise LoadError("file is empty (0 bytes)", path=path)
    found = _safe_detect(path)
    if found != expected:
        what = _CONTENT_NAMES.get(found, "not a format lvox recognises")
        fix = f"; rename it to {_CONTENT_EXTENSION[found]}" if found in _CONTENT_EXTENSION else ""
        raise LoadError(f"the extension {ext!r} promises {_CONTENT_NAMES[expected]} but the content is {what}"
                        f"{fix}", path=path)
    try:
        source = _OPENERS[found](path)
        return _build(source, path, found, int(downsample), storage, memory_limit)
    except LoadError:
        raise
    except MemoryError:
        raise LoadError("ran out of memory while reading (try downsample= or storage='int16')", path=path) from None
    except OSError as e:  # the disk or the file system failed, not the file's content
        raise LoadError(f"cannot read {_CONTENT_NAMES[found]} file: {e.strerror or e}", path=path) from None
    except Exception as e:  # a backstop only: every failure the checks above foresee is a LoadError already
        raise LoadError(f"unexpected failure reading {_CONTENT_NAMES[found]} ({type(e).__name__}: {e})",
                        path=path) from None


def _safe_detect(path: Path) -> str | None:
    try:
        return detect_volume_format(path)
    except LoadError:
        raise
    except OSError as e:
        raise LoadError(f"cannot read: {e.strerror or e}", path=path) from None
