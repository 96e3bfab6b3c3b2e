"""NRRD volumes (.nrrd, and .nhdr with detached data): header split and checked here, fields parsed by pynrrd.

An NRRD may instead hold a *colour volume*: four axes whose first (fastest) is a non-spatial axis of
3 samples, marked by its ``kinds`` entry (``RGB-color``, ``3-color``, ``vector``, ``3-vector``), or
without a kind but with the other three axes spatial (their ``kinds`` ``domain``/``space``, or
``space directions`` ``none`` for the first axis only). uint8/uint16 samples are scaled by the type's
maximum, floats must lie in [0, 1] (see :func:`lvox.volume.colour_to_albedo`); the spatial axes are
placed as in a scalar NRRD. Four samples (RGBA) are refused. A *pre-classified* volume is a pair of
files side by side, ``NAME.sigma_t.nrrd`` (floats, extinction in 1/mm) and ``NAME.albedo.nrrd`` (a
colour file as above, the albedo): open the first. :func:`load_nrrd_classified` reads both
(``lvox.io.load`` picks it by :func:`nrrd_volume_kind`).
"""

from __future__ import annotations

import io
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lvox.errors import LoadError, LvoxWarning
from lvox.io.formats._common import (
    block_averaged_colour,
    block_averaged_world,
    classified_options,
    _check_counts,
    _check_deflated,
    _check_numbers,
    _check_world,
    _data_file,
    _Decompressed,
    _decompressed_size,
    _matrix,
    _memmap,
    _open_file,
    _Source,
    _spatial_shape,
    _Stream,
    _whole,
)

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
        more = ("; a colour volume (a first axis of 3 RGB samples) is read by lvox.io.load"
                if extra == [0] and len(sizes) == 4 and sizes[0] == 3 else "")
        raise LoadError(f"NRRD sizes {tuple(sizes)} have non-spatial axes {extra} of size "
                        f"{[sizes[a] for a in extra]} (vectors, channels or time); lvox reads one 3D scalar "
                        f"volume{more}", path=path)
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
    return _nrrd_open(path, colour=False)


def _nrrd_open(path: Path, colour: bool) -> _Source:
    """The source of a scalar NRRD, or (``colour``) of a colour NRRD: then its ``shape`` is the
    spatial (nz, ny, nx) and ``read`` gives slices as (k, ny, 3 nx), the samples of a voxel adjacent."""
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
    if colour:
        spatial = _nrrd_colour_axes(header, sizes, path)
        shape = _spatial_shape([sizes[a] for a in spatial], path, "NRRD colour volume")
        read_shape = (shape[0], shape[1], shape[2] * sizes[0])
    else:
        spatial = _nrrd_spatial_axes(header, sizes, path)
        try:
            shape = read_shape = _spatial_shape([sizes[a] for a in spatial], path, "NRRD volume")
        except LoadError as e:
            if len(sizes) != 4 or sizes[0] != 3:
                raise
            raise LoadError(f"{e.message}; if axis 0 holds RGB samples (a colour volume), mark it with 'kinds: "
                            "RGB-color domain domain domain'", path=path) from None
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
        data = _memmap(data_path, dtype, offset, read_shape)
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
        read = _Stream(open_data, read_shape, dtype, path, "NRRD", byte_skip if byte_skip >= 0 else data_at_end)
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
    return _Source(shape, dtype, world, _whole(lambda: _read_ascii(data_path, start, values, dtype, read_shape, path)),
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
# Colour volumes (a first axis of 3 RGB samples) and pre-classified pairs (NAME.sigma_t + NAME.albedo).
# These helpers are shared with the NIfTI reader.

#: ``kinds`` of a first axis that make a colour volume, and the sample count each implies (None: any).
_NRRD_COLOUR_KINDS = {"rgb-color": 3, "3-color": 3, "vector": None, "3-vector": 3, "rgba-color": 4, "4-color": 4,
                      "4-vector": 4, "hsv-color": 3, "xyz-color": 3}
_NRRD_NO_KIND = ("none", "???", "")
_NRRD_SPATIAL_KINDS = ("domain", "space")
#: Name parts that mark the two files of a pre-classified pair.
_SIGMA_PART, _ALBEDO_PART = ".sigma_t", ".albedo"
_NRRD_SUFFIXES = (".nrrd", ".nhdr")


def _nrrd_kinds(header: _NrrdHeader, n: int) -> list[str] | None:
    """The ``kinds`` field, lower case, one per axis (None when absent or not one per axis)."""
    text = header.raw.get("kinds")
    if text is None:
        return None
    kinds = text.lower().split()
    return kinds if len(kinds) == n else None


def _nrrd_first_axis_colour(header: _NrrdHeader, sizes, path) -> bool:
    """Whether a four-axis NRRD header marks its first axis as colour (or vector) samples."""
    if len(sizes) != 4:
        return False
    kinds = _nrrd_kinds(header, 4)
    first = kinds[0] if kinds else ""
    if first in _NRRD_COLOUR_KINDS:
        return _NRRD_COLOUR_KINDS[first] is not None or sizes[0] in (3, 4)
    if first not in _NRRD_NO_KIND or sizes[0] not in (3, 4):
        return False
    # No kind: the other three axes must be spatial, and the first not.
    if kinds and all(k in _NRRD_SPATIAL_KINDS for k in kinds[1:]):
        return True
    try:
        directions = _nrrd_per_axis(header, "space directions", 4, path)
        spacings = _nrrd_per_axis(header, "spacings", 4, path)
    except LoadError:
        return False
    if directions is not None and directions.ndim == 2:
        none = [bool(np.isnan(v).all()) for v in directions]
        return none == [True, False, False, False]
    if spacings is not None:
        return bool(np.isnan(spacings[0])) and not np.isnan(spacings[1:]).any()
    return False


def _nrrd_colour_axes(header: _NrrdHeader, sizes, path) -> list[int]:
    """The spatial axes (1, 2, 3) of a colour NRRD, after checking its first axis holds 3 samples."""
    if len(sizes) != 4:
        raise LoadError(f"NRRD sizes {tuple(sizes)}: a colour volume has 4 axes (3 RGB samples, x, y, z)", path=path)
    kinds = _nrrd_kinds(header, 4)
    first = kinds[0] if kinds else ""
    if first in ("hsv-color", "xyz-color"):
        raise LoadError(f"NRRD first axis is {header.raw['kinds'].split()[0]!r}: lvox reads RGB colours only "
                        "(convert the samples to RGB)", path=path)
    if sizes[0] == 4 or _NRRD_COLOUR_KINDS.get(first) == 4:
        raise LoadError(f"NRRD first axis has {sizes[0]} samples per voxel (kind {first or 'none'!r}): 4-component "
                        "(RGBA) colour volumes are not supported; lvox reads 3 RGB samples, so drop the alpha "
                        "channel (data[:3]) and save again", path=path)
    if sizes[0] != 3:
        raise LoadError(f"NRRD first axis has {sizes[0]} samples per voxel (kind {first or 'none'!r}); a colour "
                        "volume needs 3 (RGB)", path=path)
    if kinds and any(k not in _NRRD_SPATIAL_KINDS + _NRRD_NO_KIND for k in kinds[1:]):
        raise LoadError(f"NRRD kinds {header.raw['kinds']!r}: a colour volume's axes 1 to 3 must be spatial "
                        "(domain or space)", path=path)
    directions = _nrrd_per_axis(header, "space directions", 4, path)
    if directions is not None:
        if directions.ndim != 2 or directions.shape[1] > 3:
            raise LoadError(f"NRRD 'space directions' are vectors of {directions.shape[-1]} numbers; lvox reads 3D "
                            "spaces", path=path)
        if not np.isnan(directions[0]).all():
            raise LoadError("NRRD 'space directions' give the colour axis 0 a direction; it must be 'none'",
                            path=path)
        for axis in (1, 2, 3):
            _check_numbers(directions[axis], f"NRRD 'space directions' of axis {axis}", path)
    return [1, 2, 3]


def _read_colour(src: _Source, what: str, path, memory_limit, f: int) -> np.ndarray:
    """A colour source's voxels as float32 albedo (nz, ny, nx, 3), after the memory check."""
    from lvox.io.memory import check_memory
    from lvox.volume import colour_to_albedo

    nz, ny, nx = src.shape
    voxels = nz * ny * nx
    out = math.prod(-(-n // f) for n in src.shape)
    try:
        check_memory(voxels * (3 * src.stored.itemsize + 12 + (12 if f > 1 else 0)) + out * 16, shape=src.shape,
                     itemsize=16, path=path, limit=memory_limit, downsample=f)
        src.precheck()
        raw = np.asarray(src.read(0, nz)).reshape(nz, ny, nx, 3)
        if src.slope != 1 or src.inter != 0:
            raw = raw.astype(np.float64) * src.slope + src.inter
        try:
            return colour_to_albedo(raw, what)
        except LoadError as e:
            raise LoadError(e.message, path=path) from None
    finally:
        src.close()


def _colour_volume(rgb: np.ndarray, m, metadata: dict, f: int, path):
    """A colour Volume from float albedo in [0, 1], block-averaged by ``f``."""
    from lvox.volume import Volume

    m = block_averaged_world(m, metadata, f)
    rgb = block_averaged_colour(rgb, f)
    try:
        return Volume.from_colour(rgb, m, metadata)
    except LoadError as e:
        raise LoadError(e.message, path=path) from None


def _pair_albedo(path: Path, suffixes) -> Path | None:
    """For ``NAME.sigma_t<suffix>`` the path of ``NAME.albedo<suffix>`` (any of ``suffixes``) beside it
    (the first that exists, else the one of the same suffix); None when the name is no sigma_t name."""
    name = path.name
    lower = name.lower()
    for suffix in suffixes:
        part = _SIGMA_PART + suffix
        if lower.endswith(part) and len(name) > len(part):
            stem = name[: -len(part)]
            candidates = [path.with_name(stem + _ALBEDO_PART + suffix)]
            candidates += [path.with_name(stem + _ALBEDO_PART + s) for s in suffixes if s != suffix]
            return next((c for c in candidates if c.is_file()), candidates[0])
    return None


def _load_pair(path: Path, albedo_path: Path, open_scalar, load_colour, fmt: str, f: int, memory_limit):
    """A pre-classified Volume from ``NAME.sigma_t.*`` (scalar floats) and ``NAME.albedo.*`` (a colour file)."""
    from lvox.io.formats.numpy_files import classified_volume
    from lvox.io.memory import check_memory

    if not albedo_path.is_file():
        raise LoadError(f"a pre-classified {fmt} volume is a pair: {albedo_path.name} (the albedo, 3 samples a voxel) "
                        "is missing beside it", path=path)
    src = _open_scalar_checked(path, open_scalar)
    try:
        if src.stored.kind != "f":
            raise LoadError(f"sigma_t has type {src.stored}; expected floats (extinction in 1/mm)", path=path)
        nz, ny, nx = src.shape
        check_memory(nz * ny * nx * (src.stored.itemsize + 4 + 12), shape=src.shape, itemsize=16, path=path,
                     limit=memory_limit, downsample=f)
        src.precheck()
        sigma = np.asarray(src.read(0, nz), np.float64) * src.slope + src.inter
    finally:
        src.close()
    sigma = sigma.astype(np.float32)
    colour = load_colour(albedo_path, memory_limit)  # errors name the albedo file
    albedo = colour.albedo
    if albedo.shape[:3] != sigma.shape:
        raise LoadError(f"the albedo {albedo_path.name} has (nz, ny, nx) = {albedo.shape[:3]} but sigma_t has "
                        f"{sigma.shape}: the pair must have the same dims", path=path)
    if not np.allclose(colour.world_from_voxel, src.world_from_voxel, rtol=1e-6, atol=1e-6):
        raise LoadError(f"the albedo {albedo_path.name} is placed differently from sigma_t (world_from_voxel "
                        f"{np.round(colour.world_from_voxel[:3], 6).tolist()} vs "
                        f"{np.round(src.world_from_voxel[:3], 6).tolist()}): the pair must share its header's "
                        "placement", path=path)
    metadata = {"source": str(path), "format": fmt.lower(), "kind": "classified", "file_shape": src.shape,
                "stored_dtype": src.stored.name, "albedo_file": str(albedo_path),
                **{k: v for k, v in src.metadata.items() if v is not None}}
    m = block_averaged_world(src.world_from_voxel, metadata, f)
    try:
        return classified_volume(sigma, albedo, "sigma_t", f"{fmt} volume", m, metadata, f, path)
    except LoadError as e:
        if e.path:
            raise
        raise LoadError(e.message, path=path) from None


def _open_scalar_checked(path: Path, open_scalar) -> _Source:
    try:
        return open_scalar(path)
    except LoadError as e:
        raise LoadError(f"sigma_t: {e.message}", path=path) from None


def _is_nrrd(path: Path) -> bool:
    from lvox.io.formats._common import _extension, detect_volume_format

    try:
        return _extension(path) in _NRRD_SUFFIXES and detect_volume_format(path) == "nrrd"
    except (LoadError, OSError):
        return False


def nrrd_volume_kind(path) -> str:
    """What an NRRD file holds, judged by its name and header: ``"classified"`` (a file named
    ``NAME.sigma_t.nrrd``, the sigma_t half of a pre-classified pair), ``"colour"`` (a first axis
    marked as 3 or 4 colour or vector samples; 4 are refused on reading) or ``"hu"`` (anything else,
    a damaged header included: the HU reader reports it).

    Examples
    --------
    >>> import tempfile, pathlib, nrrd
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "c.nrrd")
    ...     kinds = ["RGB-color", "domain", "domain", "domain"]
    ...     nrrd.write(str(p), np.zeros((3, 2, 2, 2), np.uint8), {"kinds": kinds})
    ...     nrrd_volume_kind(p), nrrd_volume_kind(pathlib.Path(d, "head.sigma_t.nrrd"))
    ('colour', 'classified')
    """
    path = Path(path)
    if _pair_albedo(path, _NRRD_SUFFIXES) is not None:
        return "classified"
    if not path.is_file() or not _is_nrrd(path):
        return "hu"
    try:
        header = _nrrd_read_header(path)
        sizes = _nrrd_sizes(header, path)
    except LoadError:
        return "hu"
    return "colour" if _nrrd_first_axis_colour(header, sizes, path) else "hu"


def _load_nrrd_colour(path: Path, memory_limit=None, f: int = 1):
    src = _nrrd_open(path, colour=True)
    rgb = _read_colour(src, f"NRRD {src.stored} samples", path, memory_limit, f)
    metadata = {"source": str(path), "format": "nrrd", "kind": "colour", "file_shape": src.shape,
                "stored_dtype": src.stored.name, **{k: v for k, v in src.metadata.items() if v is not None}}
    return _colour_volume(rgb, src.world_from_voxel, metadata, f, path)


def load_nrrd_classified(path, *, downsample: int = 1, storage: str | None = None,
                         memory_limit: int | None = None):
    """Reads a colour NRRD (a first axis of 3 RGB samples) or a pre-classified pair
    (``NAME.sigma_t.nrrd`` with ``NAME.albedo.nrrd`` beside it) into a :class:`~lvox.volume.Volume`
    (see the module notes); placement as for a scalar NRRD. ``downsample`` block-averages (colours
    averaged; sigma_t averaged, albedo weighted by sigma_t); ``storage`` may only be None or
    ``"float32"``. Errors are LoadErrors naming the file and the problem.

    Examples
    --------
    >>> import tempfile, pathlib, nrrd
    >>> rgb = np.zeros((3, 2, 2, 2), np.uint8); rgb[0] = 255  # red, samples first (x fastest after them)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "c.nrrd")
    ...     kinds = ["RGB-color", "domain", "domain", "domain"]
    ...     nrrd.write(str(p), rgb, {"kinds": kinds, "spacings": [np.nan, 2, 2, 2]})
    ...     v = load_nrrd_classified(p)
    >>> v.albedo[0, 0, 0].tolist(), round(float(v.hu[0, 0, 0]), 4), v.spacing.tolist()
    ([1.0, 0.0, 0.0], 0.2126, [2.0, 2.0, 2.0])
    """
    path = Path(path)
    kind = nrrd_volume_kind(path)
    if kind == "hu":
        raise LoadError("NRRD holds one scalar per voxel (HU), not a colour volume or the sigma_t of a "
                        "pre-classified pair", path=path)
    f = classified_options(downsample, storage, kind, path)
    if kind == "colour":
        return _load_nrrd_colour(path, memory_limit, f)
    return _load_pair(path, _pair_albedo(path, _NRRD_SUFFIXES), _open_nrrd, _load_nrrd_colour, "NRRD", f,
                      memory_limit)
