"""What every volume-format reader shares: format detection by extension and magic, the source a
reader returns (header facts plus a slice reader), bounded streams of compressed data, and the checks
of untrusted header fields."""

from __future__ import annotations

import bz2
import gzip
import os
import re
import struct
import zlib
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from lvox.errors import LoadError
from lvox.io.files import open_regular, regular_file
from lvox.volume import MAX_VOXEL_MM, MAX_WORLD_MM, MIN_VOXEL_MM, world_from_voxel_problem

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




def classified_options(downsample, storage, kind: str, path) -> int:
    """The block size of a pre-classified or colour volume's ``downsample``, after checking it and that
    ``storage`` asks for nothing but float32 (such volumes are float32); errors name the file.

    Examples
    --------
    >>> classified_options(2, None, "colour", "c.npz")
    2
    """
    if isinstance(downsample, bool) or not isinstance(downsample, (int, np.integer)) or downsample < 1:
        raise LoadError(f"downsample must be a positive integer, got {downsample!r}", path=path)
    if storage not in (None, "float32"):
        raise LoadError(f"storage {storage!r} does not apply: a {kind} volume is float32", path=path)
    return int(downsample)


def block_averaged_world(m, metadata: dict, f: int) -> np.ndarray:
    """world_from_voxel after block-averaging by ``f`` (voxel 0 at the first block's centre); records
    the factor in ``metadata``.

    Examples
    --------
    >>> block_averaged_world(np.eye(4), {}, 2)[:3, 3].tolist()
    [0.5, 0.5, 0.5]
    """
    m = np.array(m, float)
    if f > 1:
        metadata["downsample"] = f
        centre = m @ np.array([(f - 1) / 2] * 3 + [1.0])
        m[:3, :3] *= f
        m[:3, 3] = centre[:3]
    return m


def block_averaged_colour(rgb: np.ndarray, f: int) -> np.ndarray:
    """An (nz, ny, nx, 3) colour grid averaged over f x f x f blocks, channel by channel.

    Examples
    --------
    >>> block_averaged_colour(np.ones((2, 2, 2, 3), np.float32), 2).shape
    (1, 1, 1, 3)
    """
    from lvox.io.memory import downsample_blocks

    if f <= 1:
        return rgb
    return np.stack([downsample_blocks(np.ascontiguousarray(rgb[..., c]), f)[0] for c in range(3)], axis=-1)
