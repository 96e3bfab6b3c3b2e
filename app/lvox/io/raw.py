"""Raw volumes: headerless voxel files described by dims, dtype, byte order, header offset and
axis order, with ``stored * slope + intercept`` giving Hounsfield units.

A raw volume is one file, or a folder of slice files (the Stanford archive's format: one file per
slice of ``nx * ny`` values, sorted by the numbers in their names, so ``2`` comes before ``10``;
the notes beside them, such as ``README.txt`` or ``load.par``, are skipped: see :func:`find_slices`).

The description comes from keyword arguments, from a *sidecar* JSON file, or both (arguments win
field by field). The sidecar of a data path is that path with ``.json`` appended:
``bunny.raw`` -> ``bunny.raw.json``, a slice folder ``slices/`` -> ``slices.json`` beside it.
It holds ``"lvox_raw": 1`` and any of the fields of :data:`SPEC_FIELDS`; write it with
:func:`save_sidecar`. It is data: parsed and checked, never executed.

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

import json
import math
import operator
import os
import re
import sys
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from lvox.errors import LoadError, LvoxWarning
from lvox.io.files import open_regular, special_kind
from lvox.io.memory import check_memory, downsample_blocks, memory_limit as _limit_bytes, to_storage
from lvox.volume import affine_from_spacing, AIR_HU, MAX_VOXEL_MM, MAX_WORLD_MM, MIN_VOXEL_MM, Volume

#: dtype names accepted in raw specs, and their numpy kinds.
RAW_DTYPES = {"uint8": "u1", "int8": "i1", "uint16": "u2", "int16": "i2", "uint32": "u4", "int32": "i4",
              "float32": "f4", "float64": "f8"}
#: Voxel orders: ``x_fastest`` (x varies fastest in the file, the usual one) or ``z_fastest``.
RAW_ORDERS = ("x_fastest", "z_fastest")
#: File extensions that name raw volumes.
RAW_EXTENSIONS = (".raw", ".img", ".bin")
#: Extensions that may be raw volumes but also name other data: the loader asks for a sidecar or raw
#: options before reading them as raw, and the app offers its raw dialog for them.
MAYBE_RAW_EXTENSIONS = RAW_EXTENSIONS + (".dat", ".vol")
#: Format tag and version of sidecar files.
SIDECAR_KEY, SIDECAR_VERSION = "lvox_raw", 1
#: Fields of a raw spec, with the value used when neither an argument nor the sidecar gives one.
SPEC_DEFAULTS = {"dims": None, "dtype": "int16", "endian": "little", "offset": 0, "spacing": (1.0, 1.0, 1.0),
                 "origin": (0.0, 0.0, 0.0), "slope": 1.0, "intercept": 0.0, "order": "x_fastest",
                 "outside_value": None}
SPEC_FIELDS = tuple(SPEC_DEFAULTS)
# Spacing [mm] a raw spec may give and its largest origin coordinate: the bounds Volume places voxels within.
MIN_SPACING_MM, MAX_SPACING_MM, MAX_ORIGIN_MM = MIN_VOXEL_MM, MAX_VOXEL_MM, MAX_WORLD_MM
# Files in a slice folder that are notes, not slices.
_NOT_SLICES = (".json", ".txt", ".md")
# Working set of one block of slices while converting (bytes of float64 values).
_SLAB_BYTES = 8 * 2**20
# Bytes per value of a block while it is converted: stored values, their float64 copy, and the
# float32 data, weights and padded copies of block averaging.
_WORK_BYTES_PER_VALUE = 32
_F32_MAX = float(np.finfo(np.float32).max)


# --------------------------------------------------------------------------------- the spec


def _number(value, name: str, where: str, path, *, nonzero=False, above: float | None = None,
            at_most: float | None = None) -> float:
    """A finite float; ``above`` is an exclusive lower bound, ``at_most`` bounds the magnitude (mm)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise LoadError(f"{where}{name}: got {value!r}, expected a number", path=path)
    try:
        x = float(value)
    except OverflowError:  # an integer beyond any float
        x = math.inf
    bad = not math.isfinite(x) or (nonzero and x == 0) or (above is not None and not x > above)
    if at_most is not None and not abs(x) <= at_most:
        bad = True
    if bad:
        if above is not None:
            need = f"a number > {above:g} and <= {at_most:g} (mm)"
        elif at_most is not None:
            need = f"a number from {-at_most:g} to {at_most:g} (mm)"
        else:
            need = "a non-zero number" if nonzero else "a finite number"
        raise LoadError(f"{where}{name}: got {value!r}, expected {need}", path=path)
    return x


def _integer(value, name: str, where: str, path, *, minimum: int) -> int:
    try:
        if isinstance(value, bool):
            raise TypeError
        n = operator.index(value)
    except TypeError:
        raise LoadError(f"{where}{name}: got {value!r}, expected an integer >= {minimum}", path=path) from None
    if n < minimum:
        raise LoadError(f"{where}{name}: got {n}, expected an integer >= {minimum}", path=path)
    return n


def _triple(value, name: str, where: str, path, what: str) -> list:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise LoadError(f"{where}{name}: got {value!r}, expected three {what} (x, y, z)", path=path)
    return list(value)


def check_spec(spec: dict, *, path=None, where: str = "", folder: bool = False) -> dict:
    """Checks the raw-spec fields given in ``spec`` and returns them normalised (tuples, floats).

    Unknown fields are errors (they are usually typos); ``None`` values are dropped. ``folder``
    allows ``dims`` of two values (nx, ny): a slice folder's file count is nz.

    Examples
    --------
    >>> check_spec({"dims": [256, 256, 180], "dtype": "int16", "intercept": -1024})
    {'dims': (256, 256, 180), 'dtype': 'int16', 'intercept': -1024.0}
    >>> check_spec({"endian": "middle"})
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: endian: got 'middle', expected 'little' or 'big'
    """
    unknown = sorted(set(spec) - set(SPEC_FIELDS))
    if unknown:
        raise LoadError(f"{where}unknown field(s) {', '.join(map(repr, unknown))}; raw specs have "
                        f"{', '.join(SPEC_FIELDS)}", path=path)
    out = {}
    for name, value in spec.items():
        if value is None:
            continue
        if name == "dims":
            sizes = (2, 3) if folder else (3,)
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) not in sizes:
                need = "(nx, ny, nz), or (nx, ny) for a slice folder" if folder else "(nx, ny, nz)"
                raise LoadError(f"{where}dims: got {value!r}, expected {need} positive integers", path=path)
            out[name] = tuple(_integer(v, f"dims[{i}]", where, path, minimum=1) for i, v in enumerate(value))
        elif name == "dtype":
            if not isinstance(value, str) or value not in RAW_DTYPES:
                raise LoadError(f"{where}dtype: got {value!r}, expected one of {', '.join(RAW_DTYPES)}", path=path)
            out[name] = value
        elif name == "endian":
            if not isinstance(value, str) or value not in ("little", "big"):
                raise LoadError(f"{where}endian: got {value!r}, expected 'little' or 'big'", path=path)
            out[name] = value
        elif name == "order":
            if not isinstance(value, str) or value not in RAW_ORDERS:
                raise LoadError(f"{where}order: got {value!r}, expected one of {', '.join(RAW_ORDERS)}", path=path)
            out[name] = value
        elif name == "offset":
            out[name] = _integer(value, "offset", where, path, minimum=0)
        elif name in ("spacing", "origin"):
            items = _triple(value, name, where, path, "numbers > 0" if name == "spacing" else "numbers")
            bounds = dict(above=MIN_SPACING_MM, at_most=MAX_SPACING_MM) if name == "spacing" else dict(
                at_most=MAX_ORIGIN_MM)
            out[name] = tuple(_number(v, f"{name}[{i}]", where, path, **bounds) for i, v in enumerate(items))
        elif name == "slope":
            out[name] = _number(value, name, where, path, nonzero=True)
        else:  # intercept, outside_value
            out[name] = _number(value, name, where, path)
    return out


def sidecar_path(path: str | os.PathLike) -> Path:
    """The sidecar of a raw file or slice folder: its path with ``.json`` appended.

    Examples
    --------
    >>> sidecar_path("/data/bunny.raw").name
    'bunny.raw.json'
    >>> sidecar_path("/data/slices/").name
    'slices.json'
    """
    path = Path(path)
    if not path.name:  # "." or "/": name the folder itself
        path = Path(os.path.abspath(path))
    return path.with_name(path.name + ".json") if path.name else path / "lvox_raw.json"


def read_sidecar(path: str | os.PathLike) -> dict | None:
    """The checked spec in the sidecar of the raw file or folder ``path``; None when there is none.

    Examples
    --------
    >>> read_sidecar("/nonexistent.raw") is None
    True
    """
    side = sidecar_path(path)
    if not side.exists():  # one that exists but is no regular file (a FIFO) is refused by read_json
        return None
    from lvox._validation import read_json

    try:
        data = read_json(side, LoadError, "raw sidecar")
    except ValueError as e:  # e.g. an integer of more digits than Python converts; LoadError is no ValueError
        raise LoadError(f"invalid JSON: {e}", path=side) from None
    if not isinstance(data, dict):
        raise LoadError(f"expected a JSON object with {SIDECAR_KEY!r}, got {type(data).__name__}", path=side)
    version = data.get(SIDECAR_KEY)
    if version != SIDECAR_VERSION or isinstance(version, bool):
        if SIDECAR_KEY not in data:
            raise LoadError(f"{SIDECAR_KEY}: required field is missing (is this an lvox raw sidecar?)", path=side)
        raise LoadError(f"{SIDECAR_KEY}: got {version!r}, this lvox reads version {SIDECAR_VERSION}", path=side)
    fields = {k: v for k, v in data.items() if k != SIDECAR_KEY}
    return check_spec(fields, path=side, folder=Path(path).is_dir())


def save_sidecar(raw_path: str | os.PathLike, **spec) -> Path:
    """Writes the sidecar of a raw file or slice folder (atomically) and returns its path.

    ``spec`` holds any of :data:`SPEC_FIELDS`; fields left out keep their defaults when loading.
    The data itself is never touched.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "v.raw")
    ...     _ = p.write_bytes(np.zeros(8, np.uint8).tobytes())
    ...     print(save_sidecar(p, dims=(2, 2, 2), dtype="uint8").name, load_raw(p).dims)
    v.raw.json (2, 2, 2)
    """
    raw_path = Path(raw_path)
    if not raw_path.exists():
        raise LoadError("no such raw volume file or slice folder to describe", path=raw_path)
    checked = check_spec(spec, folder=raw_path.is_dir())
    doc = {SIDECAR_KEY: SIDECAR_VERSION}
    doc.update({k: list(v) if isinstance(v, tuple) else v for k, v in checked.items()})
    from lvox.atomic import write_text

    # One field per line, lists kept on their line: easy to read and to edit by hand.
    body = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in doc.items())
    return write_text(sidecar_path(raw_path), "{\n" + body + "\n}\n")


def _resolve(path: Path, given: dict, *, folder: bool) -> tuple[dict, Path | None, dict]:
    """Defaults, overridden by the sidecar, overridden by the arguments given; also the sidecar's
    path (None without one) and, for each field the arguments or the sidecar set, the path that
    an error about it names (the data path or the sidecar)."""
    explicit = check_spec(given, path=path, folder=folder)
    side = read_sidecar(path) or {}
    spec = {**SPEC_DEFAULTS, **side, **explicit}
    side_path = sidecar_path(path) if side else None
    sources = {**{k: side_path for k in side}, **{k: path for k in explicit}}
    return spec, side_path, sources


# ------------------------------------------------------------------------- size diagnostics


def candidate_dims(nbytes: int, itemsize: int, limit: int = 3) -> list[tuple[int, int, int]]:
    """Plausible (nx, ny, nz) for ``nbytes`` of data: a cube, or 512/256/1024/128/64 square slices.

    The most cube-like come first.

    Examples
    --------
    >>> candidate_dims(256 * 256 * 180 * 2, 2)
    [(256, 256, 180), (512, 512, 45), (128, 128, 720)]
    >>> candidate_dims(7, 2)
    []
    """
    n, rest = divmod(int(nbytes), int(itemsize))
    if rest or n < 1:
        return []
    found = set()
    k = round(n ** (1 / 3))
    for c in (k - 1, k, k + 1):
        if c >= 1 and c ** 3 == n:
            found.add((c, c, c))
    for side in (512, 256, 1024, 128, 64):
        if n % (side * side) == 0 and n // (side * side) <= 16384:
            found.add((side, side, n // (side * side)))
    preference = (512, 256, 1024, 128, 64)

    def rank(d):  # cubes, then slabs of a plausible depth, then the common in-plane sizes first
        cube = d[0] == d[2]
        return (not cube, not 0.25 <= d[2] / d[0] <= 4, preference.index(d[0]) if d[0] in preference else 0)

    return sorted(found, key=rank)[:limit]


def _dims_text(d) -> str:
    return "x".join(str(n) for n in d)


def _candidates_text(nbytes: int, dtype: str | None) -> str:
    """'' or 'would fit e.g. ...' listing plausible dims per item size."""
    if dtype is not None:
        groups = [(np.dtype(RAW_DTYPES[dtype]).itemsize, dtype)]
    else:
        groups = [(2, "int16/uint16"), (1, "uint8/int8"), (4, "float32/int32/uint32")]
    parts = []
    for itemsize, names in groups:
        dims = candidate_dims(nbytes, itemsize)
        if dims:
            parts.append(f"{', '.join(map(_dims_text, dims))} as {names}")
    return f"; its {nbytes} bytes would fit e.g. {'; '.join(parts)}" if parts else ""


def _size_mismatch(path: Path, size: int, dims, dtype: str, offset: int, itemsize: int) -> LoadError:
    nx, ny, nz = dims
    data = nx * ny * nz * itemsize
    expected = offset + data
    hints = []
    slice_bytes = nx * ny * itemsize
    if size - offset > 0 and (size - offset) % slice_bytes == 0:
        hints.append(f"dims ({nx}, {ny}, {(size - offset) // slice_bytes}) would fit")
    # A header of a few hundred bytes or KiB is common; suggest it when it makes the size exact.
    header = size - data
    if 0 < header <= 65536 and header != offset and header < data:
        hints.append(f"offset={header} (a {header}-byte header) would fit")
    if not hints:
        others = [d for d in candidate_dims(size - offset, itemsize) if d != tuple(dims)]
        if others:
            hints.append(f"other dims that fit: {', '.join(map(_dims_text, others))}")
    hint = ("; " + "; ".join(hints)) if hints else ""
    return LoadError(f"file has {size} bytes but dims {tuple(dims)} of {dtype} with a {offset}-byte header "
                     f"need {expected}{hint}", path=path)


def _no_dims(path: Path, fits: str, *, folder: bool) -> LoadError:
    side = sidecar_path(path)
    dims = "dims=(nx, ny)" if folder else "dims=(nx, ny, nz)"
    what = "slice folder" if folder else "raw volume"
    return LoadError(f"the dims of this {what} are unknown (no sidecar {side.name}): give {dims} (with dtype, "
                     f"endian, spacing, slope, intercept as needed), or write the sidecar with "
                     f"lvox.io.raw.save_sidecar(path, dims=..., ...){fits}", path=path)


# ------------------------------------------------------------------------------- conversion


def _open_regular(path: Path):
    """``path`` opened for binary reading; anything but a regular file is refused (see open_regular)."""
    return open_regular(path, what="raw voxel data")


class _Reader:
    """Reads blocks along the file's slowest axis as stored values, shape (slow, mid, fast).

    Plain reads into fresh arrays rather than a memory map: as little memory, and a file that
    shrinks while it is read gives an error instead of a crash (SIGBUS).
    """

    def __init__(self, shape, dtype: np.dtype, path: Path, offset: int, files: list[Path] | None = None):
        self.shape, self.dtype, self.path, self.offset, self.files = shape, dtype, path, offset, files
        self._file = None

    def _read(self, f, count: int, where: Path) -> np.ndarray:
        data = np.fromfile(f, dtype=self.dtype, count=count)
        if data.size != count:
            raise LoadError(f"the file ended early (after {data.size} of {count} values); was it changed while "
                            f"being read?", path=where)
        return data

    def __call__(self, start: int, stop: int) -> np.ndarray:
        _, mid, fast = self.shape
        plane = mid * fast
        where = self.path
        try:
            if self.files is None:
                if self._file is None:
                    self._file = _open_regular(self.path)
                self._file.seek(self.offset + start * plane * self.dtype.itemsize)
                return self._read(self._file, (stop - start) * plane, self.path).reshape(stop - start, mid, fast)
            block = np.empty((stop - start, mid, fast), self.dtype)
            for i, name in enumerate(self.files[start:stop]):
                where = name
                with _open_regular(name) as f:
                    f.seek(self.offset)
                    block[i] = self._read(f, plane, name).reshape(mid, fast)
            return block
        except LoadError:  # already names its file (and LoadError is an OSError)
            raise
        except OSError as e:
            raise LoadError(f"cannot read: {e.strerror or e}", path=where) from None

    def close(self):
        if self._file is not None:
            self._file.close()
            self._file = None


def _integral(x: float, bound: float) -> bool:
    return x == int(x) and abs(x) <= bound


def _scaled_integers(block: np.ndarray, spec: dict, outside) -> np.ndarray:
    """Stored integers to integer HU; voxels where ``outside`` is set become air. Returns int16
    when that is known to hold every value, else int32 or int64 (the caller checks the range)."""
    slope, intercept = int(spec["slope"]), int(spec["intercept"])
    if slope == 1 and (block.dtype.kind == "i" and block.dtype.itemsize <= 2 or block.dtype.itemsize == 1):
        # The common CT case, done in int16 throughout (several times faster than a wider type).
        hu = block.astype(np.int16)
        if -32768 <= int(hu.min()) + intercept and int(hu.max()) + intercept <= 32767:
            if intercept:
                hu += np.int16(intercept)
            if outside is not None:
                hu[outside] = AIR_HU
            return hu
    work = np.int32 if block.dtype.itemsize <= 2 and slope == 1 and abs(intercept) <= 2**30 else np.int64
    if slope == 1:
        hu = np.add(block, work(intercept), dtype=work)  # converts and shifts in one pass
    else:
        hu = block.astype(work)
        hu *= slope
        hu += intercept
    if outside is not None:
        hu[outside] = AIR_HU
    return hu


def _scaled_floats(block: np.ndarray, spec: dict, outside, counts: dict) -> np.ndarray:
    """Stored values to float32 HU; NaN, Inf and values beyond float32 become air (counted), and
    so do voxels where ``outside`` is set."""
    slope, intercept = spec["slope"], spec["intercept"]
    with np.errstate(over="ignore", invalid="ignore"):
        hu = block.astype(np.float64)
        if slope != 1:
            hu *= slope
        if intercept:
            hu += intercept
        bad = ~(np.abs(hu) <= _F32_MAX)  # NaN compares False, so it is caught too
    n_bad = int(np.count_nonzero(bad))
    if n_bad:
        hu[bad] = AIR_HU
        counts["nonfinite"] += n_bad
    if outside is not None:
        hu[outside] = AIR_HU
    return hu.astype(np.float32)


def _read_volume(path: Path, spec: dict, read: _Reader, *, downsample, storage, memory_limit,
                 sidecar: Path | None, sources: dict, extra_metadata: dict) -> Volume:
    nx, ny, nz = spec["dims"]
    dtype = spec["dtype"]
    stored = np.dtype(RAW_DTYPES[dtype])
    factor = _integer(downsample, "downsample", "", path, minimum=1)
    if factor > max(nx, ny, nz):
        # Beyond that the output is one voxel whose spacing only grows without bound.
        raise LoadError(f"downsample: got {factor}, more than the largest of the dims {(nx, ny, nz)}", path=path)
    if max(spec["spacing"]) * factor > MAX_SPACING_MM:
        raise LoadError(f"downsample: got {factor}, which makes the spacing {max(spec['spacing']) * factor:g} mm, "
                        f"beyond {MAX_SPACING_MM:g} mm", path=path)
    if storage not in (None, "int16", "float32"):
        raise LoadError(f"storage: got {storage!r}, expected 'int16', 'float32' or None", path=path)
    z_fastest = spec["order"] == "z_fastest"
    slow = nx if z_fastest else nz
    mid, fast = ny, (nz if z_fastest else nx)
    out_shape = tuple(-(-n // factor) for n in (nz, ny, nx))
    out_voxels = math.prod(out_shape)
    slope, intercept, outside = spec["slope"], spec["intercept"], spec["outside_value"]

    # Integers that map to integers stay exact (int16 when they fit); anything averaged is float.
    exact = (factor == 1 and storage in (None, "int16") and stored.kind in "iu"
             and _integral(slope, 2**16) and _integral(intercept, 2**31))
    itemsize = 2 if (exact or storage == "int16") else 4
    check_memory(out_voxels * itemsize, shape=(nz, ny, nx), itemsize=itemsize, path=path, limit=memory_limit,
                 downsample=factor)
    # Blocks of whole downsampling slabs; their float64 working copy stays small beside the output.
    budget = min(_SLAB_BYTES, max(2**20, out_voxels * itemsize // 8))
    step = max(1, budget // (mid * fast * 8) // factor) * factor
    # A block holds at least one whole downsampling slab of the file's planes, whatever the
    # output's size: an enormous plane read at a large factor must be refused here, not end in a
    # MemoryError. The usual working set (a few slab budgets) is allowed beside any output.
    block_bytes = min(step, slow) * mid * fast * _WORK_BYTES_PER_VALUE
    cap = _limit_bytes(memory_limit)
    if block_bytes > max(cap, _WORK_BYTES_PER_VALUE // 8 * _SLAB_BYTES):
        raise LoadError(f"reading works on blocks of {min(step, slow)} plane(s) of {fast}x{mid} values, which need "
                        f"{block_bytes / 2**20:.1f} MiB, above the limit of {cap / 2**20:.1f} MiB (raise it with "
                        f"memory_limit= or LVOX_MEMORY_LIMIT)", path=path)
    out = np.empty(out_shape, np.int16 if itemsize == 2 else np.float32)
    counts = {"nonfinite": 0, "outside": 0}
    try:
        for start in range(0, slow, step):
            stop = min(slow, start + step)
            block = read(start, stop)
            mask = None
            if outside is not None:
                mask = block == outside
                counts["outside"] += int(np.count_nonzero(mask))
            if exact:
                hu = _scaled_integers(block, spec, mask)
                if hu.dtype != np.int16 and (hu.min() < -32768 or hu.max() > 32767):
                    if storage == "int16":
                        hu = np.clip(hu, -32768, 32767)
                    else:
                        # Beyond int16: the rest is read as float32, and what was read so far converted.
                        check_memory(out_voxels * 6, shape=(nz, ny, nx), itemsize=4, path=path,
                                     limit=memory_limit, downsample=factor)
                        out = out.astype(np.float32)
                        exact = False
                if out.dtype == np.int16:
                    hu = hu.astype(np.int16)
            else:
                hu = _scaled_floats(block, spec, mask, counts)
            del block, mask
            if z_fastest:
                hu = hu.transpose(2, 1, 0)  # (x, y, z) -> (z, y, x)
            if factor > 1:
                hu = downsample_blocks(hu, factor)[0]
            hu = to_storage(hu, storage)
            k0, k1 = start // factor, -(-stop // factor)
            if z_fastest:
                out[:, :, k0:k1] = hu
            else:
                out[k0:k1] = hu
    finally:
        read.close()
    if counts["nonfinite"]:
        warnings.warn(f"{path}: {counts['nonfinite']} voxel(s) are NaN, infinite or beyond float32 after scaling; "
                      f"set to {AIR_HU} HU (air)", LvoxWarning, stacklevel=3)
    spacing = tuple(s * factor for s in spec["spacing"])
    # A block's centre is the mean of the voxel centres it averages, so the scan keeps its place in
    # the world; an axis shorter than the factor is one block of what it has.
    origin = tuple(o + (min(factor, n) - 1) / 2 * s for o, s, n in zip(spec["origin"], spec["spacing"], (nx, ny, nz)))
    metadata = {
        "source": str(path), "format": "raw", "stored_dims": (nx, ny, nz), "dtype": dtype,
        "endian": spec["endian"], "offset": spec["offset"], "order": spec["order"], "slope": slope,
        "intercept": intercept, "outside_value": outside, "outside_voxels": counts["outside"],
        "nonfinite_voxels": counts["nonfinite"], "downsample": factor, "spacing": spacing,
        "sidecar": None if sidecar is None else str(sidecar),
    }
    metadata.update(extra_metadata)
    try:
        return Volume(out, affine_from_spacing(spacing, origin), metadata)
    except LoadError as e:
        if e.path is not None:
            raise
        # Volume knows no file: name the one that gave the placement (the sidecar or the data).
        where = sources.get("spacing") or sources.get("origin") or path
        raise LoadError(e.message, path=where) from None


# ---------------------------------------------------------------------------------- loaders


def load_raw(path: str | os.PathLike, *, dims=None, dtype: str | None = None, endian: str | None = None,
             offset: int | None = None, spacing=None, origin=None, slope: float | None = None,
             intercept: float | None = None, order: str | None = None, outside_value: float | None = None,
             downsample: int = 1, storage: str | None = None, memory_limit: int | None = None) -> Volume:
    """Reads a raw volume file (or, when ``path`` is a folder, its slice files: see
    :func:`load_raw_folder`).

    Parameters
    ----------
    path : path
        The file. Its sidecar (``path + ".json"``) is read when present.
    dims : (nx, ny, nz)
        Voxels along x, y, z. Needed here or in the sidecar.
    dtype : str
        One of :data:`RAW_DTYPES` (default int16).
    endian : {"little", "big"}
        Byte order (default little).
    offset : int
        Bytes of header to skip (default 0).
    spacing, origin : 3 floats
        Voxel size [mm] (default 1; above 1e-6 and at most 1e6) and the world position of voxel
        (0, 0, 0)'s centre (default 0; within +-1e9 mm).
    slope, intercept : float
        ``HU = stored * slope + intercept`` (default 1 and 0).
    order : {"x_fastest", "z_fastest"}
        Which axis varies fastest in the file (default x_fastest).
    outside_value : float, optional
        A stored value that marks voxels outside the scanner's field of view; they become air
        (-1000 HU).
    downsample : int
        Block-average by this factor per axis while reading (spacing grows by it); peak memory
        stays near the output's size.
    storage : {None, "int16", "float32"}
        None: int16 when every scaled value is an integer in int16's range and nothing is
        averaged, else float32.
    memory_limit : int, optional
        Bytes the volume may take (default: see :func:`lvox.io.memory.memory_limit`); above it,
        an error proposes a ``downsample`` factor.

    Arguments given override the sidecar field by field; fields given by neither take the
    defaults above. The file size must equal ``offset + nx*ny*nz*itemsize``; a mismatch is an
    error stating both byte counts and dims or a header offset that would fit. NaN and infinite
    values become air, with an :class:`~lvox.errors.LvoxWarning` giving their count.

    Examples
    --------
    >>> load_raw("/nonexistent.raw", dims=(1, 1, 1))
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: /nonexistent.raw: no such raw volume file
    >>> import numpy as np, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "v.raw")
    ...     _ = p.write_bytes(np.arange(64, dtype="<u2").tobytes())
    ...     v = load_raw(p, dims=(4, 4, 4), dtype="uint16", spacing=(0.5, 0.5, 1), downsample=2)
    ...     v.dims, v.spacing.tolist(), v.metadata["downsample"]
    ((2, 2, 2), [1.0, 1.0, 2.0], 2)
    """
    path = Path(path)
    given = dict(dims=dims, dtype=dtype, endian=endian, offset=offset, spacing=spacing, origin=origin, slope=slope,
                 intercept=intercept, order=order, outside_value=outside_value)
    if path.is_dir():
        return load_raw_folder(path, **given, downsample=downsample, storage=storage, memory_limit=memory_limit)
    try:
        st = os.stat(path)  # does not block on a FIFO
    except FileNotFoundError:
        raise LoadError("no such raw volume file", path=path) from None
    except OSError as e:
        raise LoadError(f"cannot read: {e.strerror}", path=path) from None
    kind = special_kind(st.st_mode)
    if kind is not None:
        raise LoadError(f"is {kind}, not a regular file; expected a raw volume file", path=path)
    size = st.st_size
    spec, side, sources = _resolve(path, given, folder=False)
    if spec["offset"] > size:
        raise LoadError(f"offset: got {spec['offset']}, beyond the end of the file ({size} bytes)",
                        path=sources.get("offset", path))
    if spec["dims"] is None:
        fits = _candidates_text(size - spec["offset"], spec["dtype"] if "dtype" in sources else None)
        raise _no_dims(path, fits, folder=False)
    stored = np.dtype(("<" if spec["endian"] == "little" else ">") + RAW_DTYPES[spec["dtype"]])
    nx, ny, nz = spec["dims"]
    # Python integers: any dims compare exactly, and nothing is allocated before this holds.
    if size != spec["offset"] + nx * ny * nz * stored.itemsize:
        raise _size_mismatch(path, size, spec["dims"], spec["dtype"], spec["offset"], stored.itemsize)
    shape = (nx, ny, nz) if spec["order"] == "z_fastest" else (nz, ny, nx)
    read = _Reader(shape, stored, path, spec["offset"])
    return _read_volume(path, spec, read, downsample=downsample, storage=storage, memory_limit=memory_limit,
                        sidecar=side, sources=sources, extra_metadata={})


class Skipped(NamedTuple):
    """An entry of a slice folder that is not a slice: its ``name``, ``why``, and whether it is
    ``suspicious`` (it looks like data: warned about, not only noted).

    Examples
    --------
    >>> Skipped("README.txt", "a note (.txt)", False).why
    'a note (.txt)'
    """

    name: str
    why: str
    suspicious: bool


class SliceSet(NamedTuple):
    """What :func:`find_slices` found: the slice ``files`` in slice order with their ``sizes``,
    their name ``pattern`` (each number as ``#``), their common ``size`` in bytes, and the
    entries ``skipped``.

    Examples
    --------
    >>> SliceSet([], (), "#", 8, []).pattern
    '#'
    """

    files: list[Path]
    sizes: tuple[int, ...]
    pattern: str
    size: int
    skipped: list[Skipped]


_NUMBER = re.compile(r"[0-9]+")  # ASCII only: int() of other digit characters is not a file order


def _natural_key(name: str):
    # Numbers compare as numbers ('2' < '10'), the rest case-insensitively.
    parts = _NUMBER.split(name)
    numbers = _NUMBER.findall(name)
    key = []
    for i, text in enumerate(parts):
        if text:
            key.append((1, 0, text.lower()))
        if i < len(numbers):
            key.append((0, int(numbers[i]), ""))
    return key, name


def _name_pattern(name: str) -> str | None:
    """The name with each number as '#' ('slice007.raw' -> 'slice#.raw'); None without a number."""
    return _NUMBER.sub("#", name) if _NUMBER.search(name) else None


def _names_text(names: list[str], limit: int = 20) -> str:
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more


def find_slices(folder: str | os.PathLike, slice_bytes: int | None = None) -> SliceSet:
    """The slice files of a folder and the entries that are not slices.

    Slices are regular files with a number in their name that share the folder's most common
    (name pattern, size) pair: ``1``, ``2``, ... ``361``, or ``slice001.raw``, ...; numbers are
    ``#`` in the pattern. They are sorted by those numbers (``2`` before ``10``). Every other
    entry is skipped: notes (``README.txt``, ``load.par``), files named otherwise, folders, and
    anything that is not a regular file (a FIFO, a socket), which is never opened. Hidden files
    are ignored. ``slice_bytes``, when known, decides between equally common patterns. Files
    named like the slices keep their place even when their size differs: a slice of the wrong
    size is the caller's error to report, not a note to skip.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     for n in ("10", "2", "1", "load.par", ".DS_Store"):
    ...         _ = pathlib.Path(d, n).write_bytes(b"12345678" if n.isdigit() else b"x")
    ...     found = find_slices(d)
    ...     [p.name for p in found.files], found.pattern, found.size, [s.name for s in found.skipped]
    (['1', '2', '10'], '#', 8, ['load.par'])
    """
    folder = Path(folder)
    try:
        names = sorted(os.listdir(folder), key=_natural_key)
    except OSError as e:
        raise LoadError(f"cannot list the folder: {e.strerror}", path=folder) from None
    skipped: list[Skipped] = []
    candidates: list[tuple[str, int, str]] = []  # (name, size, pattern)
    for name in names:
        if name.startswith("."):
            continue  # .DS_Store, AppleDouble files: not worth a note
        pattern = _name_pattern(name)
        try:
            st = os.stat(folder / name)  # never open: a FIFO would block
        except OSError as e:
            skipped.append(Skipped(name, f"cannot read its status ({e.strerror})", pattern is not None))
            continue
        kind = special_kind(st.st_mode)
        if kind == "a directory":
            skipped.append(Skipped(name, "a folder", False))
        elif kind is not None:
            skipped.append(Skipped(name, f"{kind}, not a regular file, so never opened", True))
        elif Path(name).suffix.lower() in _NOT_SLICES:
            skipped.append(Skipped(name, f"a note ({Path(name).suffix})", False))
        elif pattern is None:
            skipped.append(Skipped(name, "no number in its name", False))
        else:
            candidates.append((name, st.st_size, pattern))
    counts: dict[tuple[str, int], int] = {}
    for _, size, pattern in candidates:
        counts[pattern, size] = counts.get((pattern, size), 0) + 1
    if not counts:
        seen = f"; skipped {_names_text([s.name for s in skipped])}" if skipped else ""
        raise LoadError(f"the folder holds no slice files (regular files with a number in their name, such as "
                        f"1, 2, ... or slice001.raw){seen}", path=folder)
    best = max(counts.values())
    top = [key for key, n in counts.items() if n == best]
    if slice_bytes is not None and len({p for p, _ in top}) > 1:
        top = [key for key in top if key[1] == slice_bytes] or top
    patterns = sorted({p for p, _ in top})
    if len(patterns) > 1:
        groups = "; ".join(f"{p!r} ({best} files of {s} bytes)" for p, s in sorted(top))
        raise LoadError(f"no one series of slice files: equally many files follow the name patterns {groups} "
                        f"(# is a number); move all but one series out of the folder", path=folder)
    pattern = patterns[0]
    sizes_of_pattern = sorted(s for p, s in top if p == pattern)
    size = slice_bytes if slice_bytes in sizes_of_pattern else sizes_of_pattern[0]
    files, sizes = [], []
    for name, n, p in candidates:
        if p == pattern:
            files.append(folder / name)
            sizes.append(n)
        else:  # a file of the slices' size is likely a misnamed slice: worth a warning
            skipped.append(Skipped(name, f"named unlike the slices ({pattern!r}, # a number)", n == size))
    skipped.sort(key=lambda s: _natural_key(s.name))
    return SliceSet(files, tuple(sizes), pattern, size, skipped)


def slice_files(folder: str | os.PathLike) -> list[Path]:
    """The slice files of a folder in slice order (see :func:`find_slices`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     for n in ("10", "2", "1", ".DS_Store", "notes.txt"):
    ...         _ = pathlib.Path(d, n).write_bytes(b"")
    ...     [p.name for p in slice_files(d)]
    ['1', '2', '10']
    """
    return find_slices(folder).files


def _warn(message: str) -> None:
    # Point the warning at the caller's code, however deep in this module it was raised.
    frame, level = sys._getframe(1), 2
    while frame is not None and frame.f_globals.get("__name__") == __name__:
        frame, level = frame.f_back, level + 1
    warnings.warn(message, LvoxWarning, stacklevel=level)


def load_raw_folder(folder: str | os.PathLike, *, dims=None, dtype: str | None = None, endian: str | None = None,
                    offset: int | None = None, spacing=None, origin=None, slope: float | None = None,
                    intercept: float | None = None, order: str | None = None, outside_value: float | None = None,
                    downsample: int = 1, storage: str | None = None, memory_limit: int | None = None) -> Volume:
    """Reads a folder of raw slice files, one slice of ``nx * ny`` values per file.

    The slices (see :func:`find_slices`: numbered files sharing a name pattern and a size)
    sorted by the numbers in their names are z = 0, 1, ...; their count is nz, so ``dims`` may be
    (nx, ny). Other entries (notes such as ``README.txt``, folders, FIFOs) are skipped: they are
    listed in ``metadata["skipped_files"]`` and ``metadata["notes"]``, and those that look like
    data (a file of the slices' size named otherwise, a FIFO, a dangling link) give an
    :class:`~lvox.errors.LvoxWarning`. ``offset`` is skipped in each file. The other options and
    the sidecar (``folder + ".json"``, beside the folder) are as in :func:`load_raw`; ``order``
    must be x_fastest.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     for z in (1, 2, 10):
    ...         _ = pathlib.Path(d, str(z)).write_bytes(np.full(6, z, ">i2").tobytes())
    ...     _ = pathlib.Path(d, "README.txt").write_text("a scan")
    ...     v = load_raw_folder(d, dims=(3, 2), endian="big")
    ...     v.dims, v.hu[:, 0, 0].tolist(), v.metadata["skipped_files"]
    ((3, 2, 3), [1, 2, 10], ['README.txt'])
    """
    folder = Path(folder)
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "no such slice folder"
        raise LoadError(what, path=folder)
    given = dict(dims=dims, dtype=dtype, endian=endian, offset=offset, spacing=spacing, origin=origin, slope=slope,
                 intercept=intercept, order=order, outside_value=outside_value)
    spec, side, sources = _resolve(folder, given, folder=True)
    stored = np.dtype(("<" if spec["endian"] == "little" else ">") + RAW_DTYPES[spec["dtype"]])
    need = None if spec["dims"] is None else spec["offset"] + spec["dims"][0] * spec["dims"][1] * stored.itemsize
    found = find_slices(folder, need)
    files = found.files
    warned = [f"{folder}: skipped {s.name}: {s.why}" for s in found.skipped if s.suspicious]
    for message in warned:
        _warn(message)
    notes = []
    if found.skipped:
        shown = _names_text([f"{s.name} ({s.why})" for s in found.skipped])
        notes.append(f"skipped {len(found.skipped)} entr{'y' if len(found.skipped) == 1 else 'ies'} that are not "
                     f"slices (the slices are {files[0].name} .. {files[-1].name}): {shown}")
    if spec["dims"] is None:
        n = found.size - spec["offset"]
        groups = ([(stored.itemsize, spec["dtype"])] if "dtype" in sources else
                  [(2, "16-bit"), (1, "8-bit"), (4, "32-bit")])
        squares = [f"{math.isqrt(n // k)}x{math.isqrt(n // k)} as {names}" for k, names in groups
                   if n > 0 and n % k == 0 and math.isqrt(n // k) ** 2 == n // k]
        fits = f"; slices of {n} bytes would fit in-plane {', '.join(squares)}" if squares else ""
        raise _no_dims(folder, fits, folder=True)
    if spec["order"] != "x_fastest":
        raise LoadError(f"order: got {spec['order']!r}; a slice folder holds x-fastest slices (order 'x_fastest')",
                        path=sources.get("order", folder))
    nx, ny = spec["dims"][:2]
    if len(spec["dims"]) == 3 and spec["dims"][2] != len(files):
        raise LoadError(f"dims give nz={spec['dims'][2]} but the folder holds {len(files)} slice files "
                        f"(first {files[0].name}, last {files[-1].name})", path=folder)
    for f, size in zip(files, found.sizes):
        if size != need:
            hint = ""
            data = size - spec["offset"]
            if data > 0 and data % (nx * stored.itemsize) == 0:
                hint = f"; in-plane dims ({nx}, {data // (nx * stored.itemsize)}) would fit"
            raise LoadError(f"slice file has {size} bytes but a {nx}x{ny} slice of {spec['dtype']} with a "
                            f"{spec['offset']}-byte header needs {need}{hint}", path=f)
    spec["dims"] = (nx, ny, len(files))
    read = _Reader((len(files), ny, nx), stored, folder, spec["offset"], files=files)
    extra = {"format": "raw slices", "files": len(files), "slice_pattern": found.pattern,
             "skipped_files": [s.name for s in found.skipped], "notes": notes, "warnings": warned}
    return _read_volume(folder, spec, read, downsample=downsample, storage=storage, memory_limit=memory_limit,
                        sidecar=side, sources=sources, extra_metadata=extra)
