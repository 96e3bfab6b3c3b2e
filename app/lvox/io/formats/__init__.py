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
  by the extent's first index; cell data sits at cell centres. Read through :mod:`lvox.io._vtk`.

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

import math
import os
import warnings
from pathlib import Path

import numpy as np

from lvox.errors import LoadError, LvoxWarning
from lvox.io.files import regular_file
from lvox.io.formats._common import (  # noqa: F401
    _CHUNK_BYTES,
    _CONTENT_EXTENSION,
    _CONTENT_NAMES,
    VOLUME_EXTENSIONS,
    _extension,
    _Source,
    detect_volume_format,
)
from lvox.io.formats.metaimage import _open_metaimage
from lvox.io.formats.nifti import _open_nifti
from lvox.io.formats.nrrd import _open_nrrd
from lvox.io.formats.numpy_files import _open_npy, _open_npz
from lvox.io.formats.vtk_image import _open_vti
from lvox.io.memory import STORAGE_DTYPES, check_memory, downsample_blocks, to_storage
from lvox.volume import AIR_HU, Volume

#: Content kind -> the reader that opens it (one module per format).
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
