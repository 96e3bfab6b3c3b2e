"""MetaImage volumes (.mha, .mhd): header checked here, data read by SimpleITK."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Callable

import numpy as np

from lvox.errors import LoadError
from lvox.io.formats._common import (
    _check_counts,
    _check_deflated,
    _check_numbers,
    _check_world,
    _data_file,
    _matrix,
    _open_file,
    _Source,
    _spatial_shape,
    _whole,
)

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


