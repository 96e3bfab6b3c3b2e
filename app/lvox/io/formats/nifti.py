"""NIfTI-1/2 volumes (.nii, .nii.gz, .hdr/.img): header checked field by field, the affine from nibabel."""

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


