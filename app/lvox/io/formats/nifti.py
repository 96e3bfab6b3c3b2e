"""NIfTI-1/2 volumes (.nii, .nii.gz, .hdr/.img): header checked field by field, the affine from nibabel.

A NIfTI may instead hold a *colour volume*: datatype RGB24 (three uint8 samples a voxel, interleaved),
or a 5-D image with dim[5] = 3 (intent vector, RGB vector or none; dim[4] = 1), the three
components stored one volume after another. uint8/uint16 samples are scaled by the type's maximum,
floats must lie in [0, 1] (see :func:`lvox.volume.colour_to_albedo`); the affine is a scalar
volume's. RGBA32 and 4-component vectors are refused. A *pre-classified* volume is a pair of files
side by side, ``NAME.sigma_t.nii`` (floats, extinction in 1/mm) and ``NAME.albedo.nii`` (a colour
file as above; ``.nii.gz`` too): open the first. :func:`load_nifti_classified` reads both
(``lvox.io.load`` picks it by :func:`nifti_volume_kind`).
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from pathlib import Path

import numpy as np

from lvox.errors import LoadError
from lvox.io.formats._common import (
    _check_counts,
    _check_deflated,
    _check_numbers,
    _check_world,
    _data_file,
    _Decompressed,
    _memmap,
    _open_file,
    _shown,
    _Source,
    _spatial_shape,
    _Stream,
)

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
_NIFTI_RGB24, _NIFTI_RGBA32 = 128, 2304
#: intent_code values a 5-D colour image may have: none, vector, RGB vector (RGBA vector is refused).
_NIFTI_COLOUR_INTENTS = {0: "none", 1007: "vector", 2003: "RGB vector", 2004: "RGBA vector"}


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


def _nifti_check(fields, version: int, single: bool, path: Path, colour: bool = False):
    """Each field lvox reads, checked: (dims, dtype, data offset, slope, inter, space units, affine source).
    With ``colour``, RGB24 is read too (as uint8 samples, never scaled)."""
    ndim = int(fields["dim"][0])
    if not 1 <= ndim <= 7:
        raise LoadError(f"NIfTI dim[0] = {ndim}: expected a dimension count in 1..7", path=path)
    dims = _check_counts(fields["dim"][1: ndim + 1], f"NIfTI dim[1..{ndim}]", path, "dim[{}]", first=1)
    code = int(fields["datatype"])
    rgb24 = colour and code == _NIFTI_RGB24
    if code not in _NIFTI_TYPES and not rgb24:
        name = _NIFTI_OTHER_TYPES.get(code)
        what = f"({name}) is not a type lvox reads" if name else "is not a NIfTI type code (damaged header?)"
        more = ("; RGB24 (a colour volume) is read by lvox.io.load" if code == _NIFTI_RGB24 and not colour else
                "; 4-component (RGBA) colour volumes are not supported: lvox reads RGB24 or 3-component vectors"
                if code == _NIFTI_RGBA32 else "")
        raise LoadError(f"NIfTI datatype {code} {what}; lvox reads 8- to 64-bit integers, float32 and float64"
                        f"{more}", path=path)
    order = fields.dtype["sizeof_hdr"].byteorder
    dtype = np.dtype("u1" if rgb24 else _NIFTI_TYPES[code]).newbyteorder(order)
    offset = float(fields["vox_offset"])
    least = _NIFTI_VERSIONS[348 if version == 1 else 540][1] if single else 0
    if not (np.isfinite(offset) and offset.is_integer() and offset >= least):
        raise LoadError(f"NIfTI vox_offset = {offset:g}: expected a whole byte offset of at least {least}", path=path)
    slope, inter = float(fields["scl_slope"]), float(fields["scl_inter"])
    if np.isinf(slope):
        raise LoadError(f"NIfTI scl_slope = {slope}: expected a finite number (0 or NaN for no scaling)", path=path)
    if slope == 0 or np.isnan(slope) or rgb24:  # NIfTI's "no scaling" (RGB24 is never scaled)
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


def _open_nifti(path: Path, compressed: bool, colour: bool = False) -> _Source:
    """The source of a scalar NIfTI, or (``colour``) of a colour NIfTI: then its ``shape`` is the
    spatial (nz, ny, nx) and ``read`` gives its samples as (3 nz, ny, nx) for a 5-D vector image (the
    components one after another) or (nz, ny, 3 nx) for RGB24 (a voxel's samples adjacent); the
    metadata's ``layout`` says which."""
    cls, fields, version, single = _nifti_fields(_nifti_header_block(path, compressed), path)
    dims, stored, offset, slope, inter, units, source = _nifti_check(fields, version, single, path, colour)
    layout = None
    if colour:
        layout, shape = _nifti_colour_layout(fields, dims, path)
        nz, ny, nx = shape
        read_shape = (3 * nz, ny, nx) if layout == "planar" else (nz, ny, 3 * nx)
    else:
        try:
            shape = read_shape = _spatial_shape(dims, path, "NIfTI volume")
        except LoadError as e:
            if _nifti_colour_like(fields) is None:
                raise
            raise LoadError(f"{e.message}; this is a colour volume, which lvox.io.load reads", path=path) from None
    needed = math.prod(read_shape) * stored.itemsize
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
    meta = {"affine_from": source, "space_units": units, "scl_slope": slope, "scl_inter": inter, "layout": layout}
    if compressed:
        # The voxels follow the header at ``offset``, x fastest: slices stream out of the gzip in order.
        def precheck():
            _check_deflated(offset + needed, path.stat().st_size, "the gzip file", path,
                            f"NIfTI vox_offset {offset} and dims {tuple(dims)} of {stored}")
        stream = _Stream(lambda: _Decompressed(path, 0, "gzip"), read_shape, stored, path, "NIfTI", offset)
        return _Source(shape, stored, world, stream, slope=slope, inter=inter, holds_all=False, metadata=meta,
                       close=stream.close, precheck=precheck)
    # A read-only map in file order (x fastest), which is lvox's (k, j, i) in C order.
    volume = _memmap(image_file, stored, offset, read_shape)
    return _Source(shape, stored, world, lambda k0, k1: volume[k0:k1], slope=slope, inter=inter, holds_all=False,
                   metadata=meta)




# --------------------------------------------------------------------------------------------------
# Colour volumes (RGB24, or 5-D with dim[5] = 3) and pre-classified pairs (NAME.sigma_t + NAME.albedo).

_NIFTI_SUFFIXES = (".nii", ".nii.gz")


def _nifti_colour_like(fields) -> str | None:
    """What makes a header a colour volume ("rgb24", "rgba32", "vector"), or None."""
    code = int(fields["datatype"])
    if code == _NIFTI_RGB24:
        return "rgb24"
    if code == _NIFTI_RGBA32:
        return "rgba32"
    ndim = int(fields["dim"][0])
    if ndim == 5 and int(fields["dim"][5]) in (3, 4) and int(fields["intent_code"]) in _NIFTI_COLOUR_INTENTS:
        return "vector"
    return None


def _nifti_colour_layout(fields, dims, path) -> tuple[str, tuple[int, int, int]]:
    """("interleaved" for RGB24 or "planar" for a 5-D vector image, the spatial (nz, ny, nx))."""
    like = _nifti_colour_like(fields)
    intent = int(fields["intent_code"])
    if like == "rgba32" or intent == 2004 or (like == "vector" and dims[4] == 4):
        raise LoadError(f"NIfTI dims {tuple(dims)} (datatype {int(fields['datatype'])}, intent {intent}) hold 4 "
                        "components per voxel: 4-component (RGBA) colour volumes are not supported; lvox reads "
                        "RGB24 or 3-component vectors, so drop the alpha channel and save again", path=path)
    if like == "rgb24":
        return "interleaved", _spatial_shape(dims, path, "NIfTI RGB24 volume")
    if len(dims) != 5 or dims[4] != 3:
        raise LoadError(f"NIfTI dims {tuple(dims)}: a colour volume is RGB24, or 5-D (x, y, z, 1, 3) with "
                        "3 components in dim[5]", path=path)
    if intent not in _NIFTI_COLOUR_INTENTS:
        raise LoadError(f"NIfTI intent_code {intent}: a 5-D colour volume has intent vector (1007), RGB vector "
                        "(2003) or none", path=path)
    if dims[3] != 1:
        raise LoadError(f"NIfTI dims {tuple(dims)}: a colour volume has one time point (dim[4] = 1), not "
                        f"{dims[3]}", path=path)
    return "planar", _spatial_shape(dims[:3], path, "NIfTI colour volume")


def _is_nifti(path: Path) -> str | None:
    """The content kind ("nifti", "nifti.gz", "nifti-pair") when name and content agree, else None."""
    from lvox.io.formats._common import VOLUME_EXTENSIONS, _extension, detect_volume_format

    try:
        expected = VOLUME_EXTENSIONS.get(_extension(path))
        found = detect_volume_format(path)
    except (LoadError, OSError):
        return None
    return found if found == expected and found in ("nifti", "nifti.gz", "nifti-pair") else None


def nifti_volume_kind(path) -> str:
    """What a NIfTI file holds, judged by its name and header: ``"classified"`` (a file named
    ``NAME.sigma_t.nii`` or ``.nii.gz``, the sigma_t half of a pre-classified pair), ``"colour"``
    (datatype RGB24 or RGBA32, or 5-D with 3 or 4 components in dim[5]; 4 are refused on reading) or
    ``"hu"`` (anything else, a damaged header included: the HU reader reports it).

    Examples
    --------
    >>> import tempfile, pathlib, nibabel as nib
    >>> rgb = np.zeros((2, 2, 2), dtype=[("R", "u1"), ("G", "u1"), ("B", "u1")])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "c.nii")
    ...     nib.save(nib.Nifti1Image(rgb, np.eye(4)), p)
    ...     nifti_volume_kind(p), nifti_volume_kind(pathlib.Path(d, "head.sigma_t.nii.gz"))
    ('colour', 'classified')
    """
    from lvox.io.formats.nrrd import _pair_albedo

    path = Path(path)
    if _pair_albedo(path, _NIFTI_SUFFIXES) is not None:
        return "classified"
    if not path.is_file():
        return "hu"
    found = _is_nifti(path)
    if found is None:
        return "hu"
    try:
        _cls, fields, _version, _single = _nifti_fields(_nifti_header_block(path, found == "nifti.gz"), path)
    except LoadError:
        return "hu"
    return "hu" if _nifti_colour_like(fields) is None else "colour"


def _load_nifti_colour(path: Path, memory_limit=None, f: int = 1):
    from lvox.io.formats.nrrd import _colour_volume, _read_colour

    found = _is_nifti(path)
    if found is None:
        raise LoadError("not a NIfTI file whose name and content agree (.nii, .nii.gz or .hdr)", path=path)
    src = _open_nifti(path, found == "nifti.gz", colour=True)
    nz, ny, nx = src.shape
    planar = src.metadata["layout"] == "planar"
    if planar:  # the components one volume after another: (3, nz, ny, nx) -> (nz, ny, nx, 3) when read
        read = src.read
        src.read = lambda k0, k1: np.moveaxis(np.asarray(read(0, 3 * nz)).reshape(3, nz, ny, nx), 0, -1)
    what = "NIfTI RGB24 samples" if not planar else f"NIfTI {src.stored} components"
    rgb = _read_colour(src, what, path, memory_limit, f)
    metadata = {"source": str(path), "format": found, "kind": "colour", "file_shape": src.shape,
                "stored_dtype": "RGB24" if not planar else src.stored.name,
                **{k: v for k, v in src.metadata.items() if v is not None}}
    return _colour_volume(rgb, src.world_from_voxel, metadata, f, path)


def _open_nifti_scalar(path: Path) -> _Source:
    found = _is_nifti(path)
    if found is None:
        raise LoadError("not a NIfTI file whose name and content agree (.nii, .nii.gz or .hdr)", path=path)
    return _open_nifti(path, found == "nifti.gz")


def load_nifti_classified(path, *, downsample: int = 1, storage: str | None = None,
                          memory_limit: int | None = None):
    """Reads a colour NIfTI (RGB24, or 5-D with 3 components in dim[5]) or a pre-classified pair
    (``NAME.sigma_t.nii`` with ``NAME.albedo.nii`` beside it; ``.nii.gz`` too) into a
    :class:`~lvox.volume.Volume` (see the module notes); the affine as for a scalar NIfTI.
    ``downsample`` block-averages (colours averaged; sigma_t averaged, albedo weighted by sigma_t);
    ``storage`` may only be None or ``"float32"``. Errors are LoadErrors naming the file and the problem.

    Examples
    --------
    >>> import tempfile, pathlib, nibabel as nib
    >>> rgb = np.zeros((2, 2, 2, 1, 3), np.float32); rgb[..., 0] = 1.0  # red: x, y, z, t, component
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "c.nii.gz")
    ...     nib.save(nib.Nifti1Image(rgb, np.diag([2.0, 2.0, 2.0, 1.0])), p)
    ...     v = load_nifti_classified(p)
    >>> v.albedo[0, 0, 0].tolist(), round(float(v.hu[0, 0, 0]), 4), v.spacing.tolist()
    ([1.0, 0.0, 0.0], 0.2126, [2.0, 2.0, 2.0])
    """
    from lvox.io.formats._common import classified_options
    from lvox.io.formats.nrrd import _load_pair, _pair_albedo

    path = Path(path)
    kind = nifti_volume_kind(path)
    if kind == "hu":
        raise LoadError("NIfTI holds one scalar per voxel (HU), not a colour volume or the sigma_t of a "
                        "pre-classified pair", path=path)
    f = classified_options(downsample, storage, kind, path)
    if kind == "colour":
        return _load_nifti_colour(path, memory_limit, f)
    return _load_pair(path, _pair_albedo(path, _NIFTI_SUFFIXES), _open_nifti_scalar, _load_nifti_colour, "NIfTI",
                      f, memory_limit)
