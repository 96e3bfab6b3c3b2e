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

import bz2
import gzip
import math
import os
import re
import struct
import warnings
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from lvox.errors import LoadError, LvoxWarning
from lvox.io.raw import AIR_HU
from lvox.io.memory import STORAGE_DTYPES, check_memory, downsample_blocks, to_storage
from lvox.volume import affine_from_spacing, Volume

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
    with open(path, "rb") as f:
        head = f.read(_SNIFF_BYTES)
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    if head.startswith((b"PK\x03\x04", b"PK\x05\x06")):
        return "npz"
    if re.match(rb"NRRD000\d", head):
        return "nrrd"
    if head.startswith(b"\x1f\x8b"):
        with open(path, "rb") as f:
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


class _Stream:
    """Slices read in order from a (possibly compressed) byte stream, so only one chunk is in memory.

    ``open_data`` returns a binary file object positioned at the first voxel; a request for an
    earlier slice than the last one reopens it (the second pass of a NaN scan does that once)."""

    def __init__(self, open_data, shape, dtype: np.dtype, path, what: str):
        self.open_data, self.shape, self.dtype, self.path, self.what = open_data, shape, dtype, path, what
        self.plane = shape[1] * shape[2] * dtype.itemsize
        self.file, self.next = None, 0

    def _bytes(self, n: int) -> bytes:
        chunks, got = [], 0
        try:
            while got < n:
                chunk = self.file.read(min(n - got, 1 << 24))
                if not chunk:
                    break
                chunks.append(chunk)
                got += len(chunk)
        except (OSError, EOFError, zlib.error, ValueError) as e:
            hint = " (truncated file?)" if isinstance(e, EOFError) else ""
            raise LoadError(f"cannot read the {self.what} data: {e}{hint}", path=self.path) from None
        if got < n:
            total = self.shape[0] * self.plane
            done = self.next * self.plane + got
            raise LoadError(f"{self.what} data ends after {done} of {total} bytes (truncated file?)", path=self.path)
        return b"".join(chunks)

    def __call__(self, k0: int, k1: int) -> np.ndarray:
        k1 = min(k1, self.shape[0])
        if self.file is None or self.next > k0:
            self.close()
            self.file, self.next = self.open_data(), 0
        if k0 > self.next:
            self._bytes((k0 - self.next) * self.plane)
            self.next = k0
        data = self._bytes((k1 - k0) * self.plane)
        self.next = k1
        return np.frombuffer(data, self.dtype).reshape(k1 - k0, *self.shape[1:])

    def close(self):
        if self.file is not None:
            self.file.close()
            self.file = None


class _Decompressed:
    """A decompressing reader that also closes the file beneath it."""

    def __init__(self, path: Path, start: int, kind: str, skip: int = 0):
        self.raw = open(path, "rb")
        self.raw.seek(start)
        self.stream = gzip.GzipFile(fileobj=self.raw) if kind == "gzip" else bz2.BZ2File(self.raw)
        if skip:
            self.stream.read(skip)

    def read(self, n: int) -> bytes:
        return self.stream.read(n)

    def close(self):
        self.stream.close()
        self.raw.close()


def _check_dtype(dtype: np.dtype, path) -> np.dtype:
    dtype = np.dtype(dtype)
    if dtype.kind not in "iuf" or dtype.itemsize > 8 or dtype.fields is not None:
        raise LoadError(f"unsupported voxel type {dtype} (expected integers or floats, one value per voxel)", path=path)
    return dtype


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


def _matrix(columns, origin) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = np.asarray(columns, float)
    m[:3, 3] = np.asarray(origin, float)
    return m


# --------------------------------------------------------------------------------------------------
# numpy


def _open_npy(path: Path) -> _Source:
    try:
        with open(path, "rb") as f:
            version = np.lib.format.read_magic(f)
            read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else \
                np.lib.format.read_array_header_2_0
            shape, _fortran, dtype = read_header(f)
            offset = f.tell()
    except Exception as e:  # numpy's header parser can raise ValueError, EOFError, tokenize errors...
        raise LoadError(f"not a readable .npy array header: {type(e).__name__}: {e}", path=path) from None
    needed = offset + math.prod(shape) * dtype.itemsize
    if dtype.kind != "O" and path.stat().st_size < needed:
        raise LoadError(f".npy file has {path.stat().st_size} bytes but its {shape} array of {dtype} needs {needed} "
                        "(truncated file?)", path=path)
    try:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)  # read-only map: the header costs nothing
    except (ValueError, OSError, EOFError) as e:
        raise LoadError(f"not a readable .npy array: {e}", path=path) from None
    if arr.ndim != 3 or min(arr.shape) < 1:
        raise LoadError(f"volume must be a non-empty 3D array (nz, ny, nx), got shape {arr.shape}", path=path)
    dtype = _check_dtype(arr.dtype, path)
    return _Source(tuple(arr.shape), dtype, np.eye(4), lambda k0, k1: arr[k0:k1], holds_all=False)


def _npz_member_header(z: zipfile.ZipFile, name: str):
    with z.open(name) as f:
        version = np.lib.format.read_magic(f)
        reader = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, _fortran, dtype = reader(f)
    return shape, dtype


def _open_npz(path: Path) -> _Source:
    try:
        with zipfile.ZipFile(path) as z:
            members = {(n[:-4] if n.endswith(".npy") else n): n for n in z.namelist()}
            if "hu" not in members:
                raise LoadError(f"archive has no 'hu' array (has: {', '.join(members) or 'nothing'})", path=path)
            shape, dtype = _npz_member_header(z, members["hu"])
        with np.load(path, allow_pickle=False) as npz:
            if "world_from_voxel" in npz:
                m = np.asarray(npz["world_from_voxel"], float)
            else:
                m = affine_from_spacing(npz["spacing"] if "spacing" in npz else (1, 1, 1),
                                        npz["origin"] if "origin" in npz else (0, 0, 0))
    except LoadError:
        raise
    except (ValueError, OSError, KeyError, zipfile.BadZipFile, EOFError) as e:
        hint = " (truncated file?)" if isinstance(e, zipfile.BadZipFile) else ""
        raise LoadError(f"not a readable .npz volume: {e}{hint}", path=path) from None
    if len(shape) != 3 or min(shape) < 1:
        raise LoadError(f"volume must be a non-empty 3D array (nz, ny, nx), got shape {shape}", path=path)

    def load():
        try:
            with np.load(path, allow_pickle=False) as npz:
                return npz["hu"]
        except (ValueError, OSError, zipfile.BadZipFile, EOFError, zlib.error) as e:
            raise LoadError(f"cannot read the 'hu' array: {e}", path=path) from None
    return _Source(tuple(shape), _check_dtype(dtype, path), m, _whole(load))


# --------------------------------------------------------------------------------------------------
# NRRD (pynrrd)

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

# lvox's frame is LPS; these flip a space's axes into it.
_NRRD_SPACES = {
    "left-posterior-superior": (1, 1, 1), "lps": (1, 1, 1),
    "right-anterior-superior": (-1, -1, 1), "ras": (-1, -1, 1),
    "left-anterior-superior": (1, -1, 1), "las": (1, -1, 1),
    "scanner-xyz": (1, 1, 1), "3d-right-handed": (1, 1, 1), "3d-left-handed": (1, 1, 1),
}
_UNITS_TO_MM = {"mm": 1.0, "millimeter": 1.0, "millimeters": 1.0, "cm": 10.0, "m": 1000.0, "meter": 1000.0,
                "um": 1e-3, "µm": 1e-3, "micron": 1e-3, "microns": 1e-3}


def _nrrd_world(header, axes, path):
    """world_from_voxel (LPS mm) of the spatial axes ``axes`` of an NRRD header."""
    space = str(header.get("space", "")).strip().lower()
    if space and space not in _NRRD_SPACES:
        raise LoadError(f"NRRD space {header['space']!r} is not a 3D space lvox knows "
                        f"(expected one of {', '.join(sorted(_NRRD_SPACES))})", path=path)
    flip = np.array(_NRRD_SPACES.get(space, (1, 1, 1)), float)
    columns = np.zeros((3, 3))
    if "space directions" in header and header["space directions"] is not None:
        directions = np.asarray(header["space directions"], float)
        for c, axis in enumerate(axes):
            v = directions[axis]
            columns[: min(3, len(v)), c] = v[:3]
    else:
        spacings = np.asarray(header.get("spacings", [1.0] * int(header["dimension"])), float)
        for c, axis in enumerate(axes):
            s = spacings[axis]
            columns[c, c] = s if np.isfinite(s) and s != 0 else 1.0
    if len(axes) == 2:  # one slice: a unit step along the slice normal
        n = np.cross(columns[:, 0], columns[:, 1])
        columns[:, 2] = n / (np.linalg.norm(n) or 1.0)
    origin = np.zeros(3)
    if header.get("space origin") is not None:
        o = np.asarray(header["space origin"], float)
        origin[: min(3, len(o))] = np.where(np.isfinite(o[:3]), o[:3], 0.0)
    # "space units" name the unit of each world axis; lvox works in mm.
    units = [str(u).strip().lower() for u in (header.get("space units") or [])][:3]
    unknown = sorted({u for u in units if u and u not in _UNITS_TO_MM})
    if unknown:
        warnings.warn(f"{path}: NRRD space units {unknown} are unknown; assuming millimetres", LvoxWarning,
                      stacklevel=4)
    to_mm = np.ones(3)
    to_mm[: len(units)] = [_UNITS_TO_MM.get(u, 1.0) for u in units]
    m = _matrix(to_mm[:, None] * columns, to_mm * origin)
    return np.diag([*flip, 1.0]) @ m, space or None


def _nrrd_data_file(header, path: Path) -> Path | None:
    name = header.get("data file", header.get("datafile"))
    if name is None:
        return None
    name = str(name).strip()
    if name.upper().startswith("LIST") or "%" in name:
        raise LoadError(f"NRRD data split over several files ({name!r}) is not supported", path=path)
    data = Path(name) if os.path.isabs(name) else path.parent / name
    if not data.is_file():
        raise LoadError(f"the data file {name!r} named by the header does not exist ({data})", path=path)
    return data


def _open_nrrd(path: Path) -> _Source:
    import nrrd

    try:
        with open(path, "rb") as fh:
            header = nrrd.read_header(fh)
            data_start = fh.tell()
    except Exception as e:  # pynrrd raises NRRDError, ValueError, StopIteration... on bad headers
        raise LoadError(f"not a readable NRRD header: {type(e).__name__}: {e} (damaged or truncated header?)",
                        path=path) from None
    for key in ("dimension", "type", "encoding", "sizes"):
        if key not in header:
            raise LoadError(f"NRRD header has no {key!r} field", path=path)
    type_name = str(header["type"]).strip().lower()
    if type_name not in _NRRD_TYPE_OF:
        raise LoadError(f"unsupported NRRD voxel type {header['type']!r} (expected integers or floats)", path=path)
    encoding = str(header["encoding"]).strip().lower()
    if encoding not in ("raw", "gzip", "gz", "bzip2", "bz2", "ascii", "text", "txt"):
        raise LoadError(f"unsupported NRRD encoding {header['encoding']!r} (raw, gzip, bzip2 or ascii)", path=path)
    code = _NRRD_TYPE_OF[type_name]
    endian = str(header.get("endian", "little")).strip().lower()
    dtype = np.dtype(code if code[1] == "1" else ("<" if endian == "little" else ">") + code)
    sizes = [int(s) for s in np.atleast_1d(header["sizes"])]
    # The spatial axes are those with a direction; any other ("none") axis must have size 1.
    directions = header.get("space directions")
    if directions is not None:
        spatial = [a for a, v in enumerate(np.asarray(directions, float)) if np.isfinite(v).all()]
        extra = [a for a in range(len(sizes)) if a not in spatial and sizes[a] != 1]
        if extra:
            raise LoadError(f"NRRD sizes {tuple(sizes)} have non-spatial axes {extra} of size "
                            f"{[sizes[a] for a in extra]} (vectors, channels or time); lvox reads one 3D scalar "
                            "volume", path=path)
    else:
        spatial = [a for a in range(len(sizes)) if a < 3 or sizes[a] != 1]
    shape = _spatial_shape([sizes[a] for a in spatial], path, "NRRD volume")
    spatial = spatial[:3]
    world, space = _nrrd_world(header, spatial, path)
    data_file = _nrrd_data_file(header, path)
    data_path, start = (data_file, 0) if data_file else (path, data_start)
    needed = math.prod(sizes) * dtype.itemsize
    line_skip = int(header.get("line skip", header.get("lineskip", 0)) or 0)
    byte_skip = int(header.get("byte skip", header.get("byteskip", 0)) or 0)
    meta = {"space": space, "encoding": encoding, "data_file": str(data_file) if data_file else None}
    if encoding == "raw" and not line_skip:
        offset = _check_raw_size(data_path, start, byte_skip, needed, sizes, type_name, path)
        # A read-only map: nothing is read until a slice is used, and the file cannot change.
        data = np.memmap(data_path, dtype=dtype, mode="r", offset=offset, shape=shape)
        return _Source(shape, dtype, world, lambda k0, k1: data[k0:k1], holds_all=False, metadata=meta)
    if encoding in ("gzip", "gz", "bzip2", "bz2") and not line_skip and byte_skip >= 0:
        kind = "gzip" if encoding.startswith("gz") else "bzip2"
        stream = _Stream(lambda: _Decompressed(data_path, start, kind, byte_skip), shape, dtype, path, "NRRD")
        return _Source(shape, dtype, world, stream, holds_all=False, metadata=meta, close=stream.close)

    def load():  # ascii data, skipped lines, data at the end of a compressed stream: pynrrd reads it whole
        try:
            with open(path, "rb") as fh:
                fh.seek(data_start)
                data = nrrd.read_data(header, fh, str(path), index_order="C")
        except (Exception,) as e:  # NRRDError, zlib.error, OSError, ValueError from a damaged data part
            reason = str(e)
            if "Size of the data does not equal" in reason:
                reason = f"the data holds fewer or more values than sizes {tuple(sizes)} need (truncated?)"
            raise LoadError(f"cannot read the NRRD data: {reason}", path=path) from None
        return data.reshape(shape)
    return _Source(shape, dtype, world, _whole(load), metadata=meta)


def _check_raw_size(data_path: Path, start: int, byte_skip: int, needed: int, sizes, type_name, path) -> int:
    """The byte offset of raw NRRD data, after checking that the file holds exactly that many bytes."""
    size = data_path.stat().st_size
    if byte_skip == -1:  # the data are the last bytes of the file
        start = size - needed
        available = size if start < 0 else needed
    else:
        start += byte_skip
        available = size - start
    if available != needed:
        where = "" if data_path == path else f" in {data_path.name}"
        raise LoadError(f"NRRD data{where} has {max(available, 0)} bytes but sizes {tuple(sizes)} of {type_name} need "
                        f"{needed}" + (" (truncated file?)" if available < needed else ""), path=path)
    return start


# --------------------------------------------------------------------------------------------------
# NIfTI (nibabel)

_NIFTI_UNITS_TO_MM = {"meter": 1000.0, "mm": 1.0, "micron": 1e-3, "unknown": 1.0}


def _open_nifti(path: Path, compressed: bool) -> _Source:
    import nibabel as nib

    try:
        img = nib.load(path)
        header = img.header
        dims = header.get_data_shape()
        stored = _check_dtype(header.get_data_dtype(), path)
        affine = np.asarray(img.affine, float)
        units = header.get_xyzt_units()[0] or "unknown"
        slope, inter = img.dataobj.slope, img.dataobj.inter
        offset = int(img.dataobj.offset)
        image_file = Path(img.file_map["image"].filename)
        sform, qform = int(header["sform_code"]), int(header["qform_code"])
    except LoadError:
        raise
    except Exception as e:  # nibabel's ImageFileError, HeaderDataError, OSError...
        hint = " (truncated or damaged gzip stream?)" if compressed else ""
        raise LoadError(f"not a readable NIfTI file: {type(e).__name__}: {e}{hint}", path=path) from None
    shape = _spatial_shape(dims, path, "NIfTI volume")
    nz, ny, nx = shape
    slope = 1.0 if slope is None or not np.isfinite(slope) or slope == 0 else float(slope)
    inter = 0.0 if inter is None or not np.isfinite(inter) else float(inter)
    if not compressed:
        if not image_file.is_file():
            raise LoadError(f"the NIfTI image file {image_file.name} does not exist", path=path)
        needed = offset + nx * ny * nz * stored.itemsize
        size = image_file.stat().st_size
        if size < needed:
            where = "" if image_file == path else f" {image_file.name}"
            raise LoadError(f"NIfTI file{where} has {size} bytes but a {dims} volume of {stored} at offset {offset} "
                            f"needs {needed} (truncated file?)", path=path)
    scale = _NIFTI_UNITS_TO_MM.get(units, 1.0)
    affine[:3, :] *= scale
    world = np.diag([-1.0, -1.0, 1.0, 1.0]) @ affine  # RAS+ -> LPS

    meta = {"affine_from": "sform" if sform > 0 else "qform" if qform > 0 else "pixdim",
            "space_units": units, "scl_slope": slope, "scl_inter": inter}
    if compressed:
        # The voxels follow the header at ``offset``, x fastest: slices stream out of the gzip in order.
        stream = _Stream(lambda: _Decompressed(path, 0, "gzip", offset), shape, stored, path, "NIfTI")
        return _Source(shape, stored, world, stream, slope=slope, inter=inter, holds_all=False, metadata=meta,
                       close=stream.close)
    try:
        raw = np.asanyarray(img.dataobj.get_unscaled())  # a read-only memory map
    except Exception as e:
        raise LoadError(f"cannot read the NIfTI data: {type(e).__name__}: {e}", path=path) from None
    # nibabel gives (i, j, k) = x fastest in file order; lvox wants (k, j, i).
    volume = raw.reshape((nx, ny, nz), order="A").transpose(2, 1, 0)
    return _Source(shape, stored, world, lambda k0, k1: volume[k0:k1], slope=slope, inter=inter, holds_all=False,
                   metadata=meta)


# --------------------------------------------------------------------------------------------------
# MetaImage (header checked here, data read by SimpleITK)

_MET_TYPES = {"MET_CHAR": 1, "MET_UCHAR": 1, "MET_SHORT": 2, "MET_USHORT": 2, "MET_INT": 4, "MET_UINT": 4,
              "MET_LONG": 4, "MET_ULONG": 4, "MET_LONG_LONG": 8, "MET_ULONG_LONG": 8, "MET_FLOAT": 4, "MET_DOUBLE": 8}


def _metaimage_header(path: Path) -> tuple[dict, int]:
    """The MetaImage fields and the byte length of the header (ElementDataFile is its last line)."""
    fields: dict[str, str] = {}
    length = 0
    with open(path, "rb") as f:
        head = f.read(1 << 16)  # headers are short; the binary data may follow at once
    for raw in head.splitlines(keepends=True):
        length += len(raw)
        line = raw.decode("latin-1").strip()
        if not line:
            continue
        key, sep, value = line.partition("=")
        if not sep:
            if length == len(head) and len(head) < 1 << 16:  # the file ends inside this line
                break
            raise LoadError(f"MetaImage header line {line[:60]!r} is not 'Key = Value'", path=path)
        fields[key.strip()] = value.strip()
        if key.strip() == "ElementDataFile":
            break
    if "ElementDataFile" not in fields:
        raise LoadError("MetaImage header ends without its ElementDataFile line (truncated file?)", path=path)
    return fields, length


def _check_metaimage(path: Path) -> dict:
    fields, header_length = _metaimage_header(path)
    for key in ("NDims", "DimSize", "ElementType", "ElementDataFile"):
        if key not in fields:
            raise LoadError(f"MetaImage header has no {key} field", path=path)
    try:
        ndims = int(fields["NDims"])
        dims = [int(v) for v in fields["DimSize"].split()]
        channels = int(fields.get("ElementNumberOfChannels", "1"))
        header_size = int(fields.get("HeaderSize", "0"))
    except ValueError as e:
        raise LoadError(f"MetaImage header has a malformed number: {e}", path=path) from None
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
        return fields  # data over several files: ITK checks those
    else:
        data_path = Path(data_name) if os.path.isabs(data_name) else path.parent / data_name
        if not data_path.is_file():
            raise LoadError(f"the data file {data_name!r} named by ElementDataFile does not exist ({data_path})",
                            path=path)
        start = 0
    available = data_path.stat().st_size - (start if header_size == -1 else start + max(header_size, 0))
    where = "" if data_path == path else f" in {data_path.name}"
    if not compressed:
        needed = math.prod(dims) * _MET_TYPES[element]
        if available < needed:
            raise LoadError(f"MetaImage data{where} has {max(available, 0)} bytes but DimSize {tuple(dims)} of "
                            f"{element} needs {needed} (truncated file?)", path=path)
    elif fields.get("CompressedDataSize", "").strip().isdigit():
        needed = int(fields["CompressedDataSize"])
        if available < needed:
            raise LoadError(f"MetaImage compressed data{where} has {max(available, 0)} bytes but CompressedDataSize "
                            f"is {needed} (truncated file?)", path=path)
    return fields


_SITK_DTYPES = {"8-bit signed integer": "i1", "8-bit unsigned integer": "u1", "16-bit signed integer": "i2",
                "16-bit unsigned integer": "u2", "32-bit signed integer": "i4", "32-bit unsigned integer": "u4",
                "64-bit signed integer": "i8", "64-bit unsigned integer": "u8", "32-bit float": "f4",
                "64-bit float": "f8"}


def _open_metaimage(path: Path) -> _Source:
    _check_metaimage(path)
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
    world = _matrix(d * sp, o)

    def load():
        try:
            image = reader.Execute()
        except RuntimeError as e:
            raise LoadError(f"cannot read the MetaImage data (damaged file?); ITK says: {_first_line(e)}",
                            path=path) from None
        return sitk.GetArrayFromImage(image).reshape(shape)
    return _Source(shape, np.dtype(_SITK_DTYPES[pixel]), world, _whole(load), metadata={"space": "LPS"})


def _first_line(e: Exception) -> str:
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    errors = [ln for ln in lines if "ERROR" in ln or "Reason" in ln]
    return (errors[-1] if errors else lines[-1] if lines else type(e).__name__)[:300]


# --------------------------------------------------------------------------------------------------
# VTK image data (through lvox.viz._vtk, the only door to VTK)


def _open_vti(path: Path) -> _Source:
    try:
        from lvox.viz import _vtk
    except ImportError:
        raise LoadError(f"reading {path.suffix} volumes needs PyVista/VTK (pip install pyvista, or lvox[formats])",
                        path=path) from None
    header = _vtk.image_header(path)
    if header.components != 1:
        raise LoadError(f"VTK image array {header.array!r} has {header.components} components per voxel; lvox reads "
                        "one scalar per voxel", path=path)
    _check_dtype(header.dtype, path)
    return _Source(header.shape, header.dtype, header.world_from_voxel, _whole(lambda: _vtk.read_image(path)[0]),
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
    exists = path.is_file()
    if expected is None:
        hint = ""
        if exists:
            found = _safe_detect(path)
            if found in _CONTENT_EXTENSION:
                hint = f"; its content is {_CONTENT_NAMES[found]}: rename it to {_CONTENT_EXTENSION[found]}"
        raise LoadError(f"unsupported volume format {ext!r}; supported: {', '.join(VOLUME_EXTENSIONS)} "
                        f"(or a raw spec){hint}", path=path)
    if not exists:
        raise LoadError("is a directory, not a volume file" if path.is_dir() else "no such volume file", path=path)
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
    except (OSError, ValueError, EOFError, zlib.error) as e:  # a damaged file that got past the header checks
        raise LoadError(f"cannot read {_CONTENT_NAMES[found]} data: {type(e).__name__}: {e}", path=path) from None


def _safe_detect(path: Path) -> str | None:
    try:
        return detect_volume_format(path)
    except OSError as e:
        raise LoadError(f"cannot read: {e.strerror or e}", path=path) from None
