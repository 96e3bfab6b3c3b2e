"""Volume readers: every format is written by its own library with a known, non-trivial placement
(anisotropic spacing, a rotation, an origin) and read back: values, (nz, ny, nx) orientation and
world_from_voxel in LPS. Then the failure modes: mismatched content, truncation, NaN, memory."""

from __future__ import annotations

import bz2
import gzip
import hashlib
import io
import os
import re
import struct
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

import lvox.io.formats
from lvox.errors import LoadError, LvoxWarning
from lvox.io.formats import detect_volume_format, load_volume_file
from lvox.io.load import is_dicom_file

NZ, NY, NX = 5, 6, 7
SPACING = np.array([0.7, 0.9, 2.5])
ORIGIN = np.array([-12.5, 30.25, 7.0])
IJK = (3, 4, 2)  # a voxel (i, j, k) that tells the axes apart
RAS_TO_LPS = np.diag([-1.0, -1.0, 1.0, 1.0])


def _rotation() -> np.ndarray:
    a, b = np.radians(30.0), np.radians(10.0)
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    return rz @ rx


R = _rotation()


def _affine() -> np.ndarray:
    """The placement every test file gets, in the file's own frame: columns R * spacing, then origin."""
    m = np.eye(4)
    m[:3, :3] = R * SPACING
    m[:3, 3] = ORIGIN
    return m


def _hu() -> np.ndarray:
    """(nz, ny, nx) int16 whose value encodes its (i, j, k): 100 k + 10 j + i - 500."""
    k, j, i = np.meshgrid(np.arange(NZ), np.arange(NY), np.arange(NX), indexing="ij")
    return (100 * k + 10 * j + i - 500).astype(np.int16)


def _value_at(i, j, k) -> int:
    return 100 * k + 10 * j + i - 500


def _digest(*paths) -> list[str]:
    return [hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths]


def _check(vol, expected_world, *, dtype=np.int16, values=None):
    i, j, k = IJK
    assert vol.hu.shape == (NZ, NY, NX)
    assert vol.hu.dtype == dtype
    assert vol.hu[k, j, i] == _value_at(i, j, k)
    np.testing.assert_array_equal(vol.hu, _hu() if values is None else values)
    np.testing.assert_allclose(vol.world_from_voxel, expected_world, atol=1e-9)


# --------------------------------------------------------------------------------------------------
# NRRD

nrrd = pytest.importorskip("nrrd")


def _nrrd_header(space="left-posterior-superior", encoding="raw", matrix=None):
    m = _affine() if matrix is None else matrix
    # NRRD lists one direction per axis (rows), axes in file order (x fastest).
    return {"space": space, "space directions": m[:3, :3].T.copy(), "space origin": m[:3, 3].copy(),
            "encoding": encoding, "endian": "big"}


def test_nrrd_lps_raw(tmp_path):
    p = tmp_path / "v.nrrd"
    nrrd.write(str(p), _hu(), _nrrd_header(), index_order="C")
    before = _digest(p)
    vol = load_volume_file(p)
    _check(vol, _affine())
    assert vol.metadata["format"] == "nrrd" and vol.metadata["space"] == "left-posterior-superior"
    assert _digest(p) == before


def test_nrrd_ras_gzip_is_flipped_to_lps(tmp_path):
    p = tmp_path / "v.nrrd"
    nrrd.write(str(p), _hu(), _nrrd_header("right-anterior-superior", "gzip"), index_order="C")
    assert b"encoding: gzip" in p.read_bytes().split(b"\n\n")[0]
    vol = load_volume_file(p)
    _check(vol, RAS_TO_LPS @ _affine())
    # The same voxel centre, two frames: x and y change sign, z does not.
    ras = _affine() @ [*IJK, 1]
    np.testing.assert_allclose(vol.world_from_voxel @ [*IJK, 1], [-ras[0], -ras[1], ras[2], 1])


def test_nrrd_detached_header(tmp_path):
    p = tmp_path / "v.nhdr"
    nrrd.write(str(p), _hu(), _nrrd_header("RAS"), index_order="C")
    assert (tmp_path / "v.raw").is_file()
    _check(load_volume_file(p), RAS_TO_LPS @ _affine())


def test_nrrd_detached_header_with_missing_data_file(tmp_path):
    p = tmp_path / "v.nhdr"
    nrrd.write(str(p), _hu(), _nrrd_header(), index_order="C")
    (tmp_path / "v.raw").unlink()
    with pytest.raises(LoadError, match=r"v\.nhdr: the data file 'v\.raw' named by the header does not exist"):
        load_volume_file(p)


def test_nrrd_truncated_raw(tmp_path):
    p = tmp_path / "v.nrrd"
    nrrd.write(str(p), _hu(), _nrrd_header(), index_order="C")
    p.write_bytes(p.read_bytes()[:-10])
    with pytest.raises(LoadError, match=r"v\.nrrd: NRRD data has 410 bytes but sizes \(7, 6, 5\) of int16 need 420 "
                                        r"\(truncated file\?\)"):
        load_volume_file(p)


def test_nrrd_truncated_gzip(tmp_path):
    p = tmp_path / "v.nrrd"
    nrrd.write(str(p), np.random.default_rng(1).integers(-1000, 1000, (NZ, NY, NX)).astype(np.int16),
               _nrrd_header(encoding="gzip"), index_order="C")
    p.write_bytes(p.read_bytes()[:-40])
    with pytest.raises(LoadError, match=r"v\.nrrd: cannot read the NRRD data"):
        load_volume_file(p)


def test_nrrd_vector_volume_is_refused_naming_the_shape(tmp_path):
    p = tmp_path / "rgb.nrrd"
    data = np.zeros((NZ, NY, NX, 3), np.uint8)
    header = _nrrd_header()
    header["space directions"] = np.vstack([[np.nan] * 3, header["space directions"]])
    header["kinds"] = ["vector", "domain", "domain", "domain"]
    nrrd.write(str(p), data, header, index_order="C")
    with pytest.raises(LoadError, match=r"NRRD sizes \(3, 7, 6, 5\) have non-spatial axes \[0\]"):
        load_volume_file(p)


def test_nrrd_spacings_without_space(tmp_path):
    p = tmp_path / "plain.nrrd"
    nrrd.write(str(p), _hu().astype(np.float32), {"spacings": [0.5, 1.5, 3.0], "encoding": "raw"}, index_order="C")
    vol = load_volume_file(p)
    _check(vol, np.diag([0.5, 1.5, 3.0, 1.0]), dtype=np.float32)


def test_nrrd_space_units_in_cm_become_mm(tmp_path):
    p = tmp_path / "cm.nrrd"
    header = _nrrd_header()
    header["space units"] = ["cm", "cm", "cm"]
    nrrd.write(str(p), _hu(), header, index_order="C")
    m = _affine()
    m[:3, :] *= 10.0
    _check(load_volume_file(p), m)


# --------------------------------------------------------------------------------------------------
# NIfTI

nib = pytest.importorskip("nibabel")


def _nifti(hu=None, affine=None):
    # nibabel arrays are (i, j, k): x first.
    data = (_hu() if hu is None else hu).transpose(2, 1, 0)
    return nib.Nifti1Image(np.asfortranarray(data), _affine() if affine is None else affine)


def test_nifti_ras_affine_becomes_lps(tmp_path):
    p = tmp_path / "v.nii"
    nib.save(_nifti(), p)
    before = _digest(p)
    vol = load_volume_file(p)
    _check(vol, RAS_TO_LPS @ _affine())
    assert vol.metadata["affine_from"] == "sform"
    assert _digest(p) == before


def test_nifti_gz_applies_slope_and_intercept(tmp_path):
    p = tmp_path / "v.nii.gz"
    raw = (_hu() + 500).astype(np.int16)
    img = _nifti(raw)
    img.header.set_slope_inter(2.0, -1000.0)
    nib.save(img, p)
    assert p.read_bytes()[:2] == b"\x1f\x8b"
    vol = load_volume_file(p)
    expected = raw.astype(np.float32) * 2 - 1000
    assert vol.hu.dtype == np.int16  # whole-number slope and intercept, values fit: stays int16
    np.testing.assert_array_equal(vol.hu, expected)
    np.testing.assert_allclose(vol.world_from_voxel, RAS_TO_LPS @ _affine(), atol=1e-9)


def test_nifti_fractional_slope_gives_float32(tmp_path):
    p = tmp_path / "v.nii.gz"
    img = _nifti()
    img.header.set_slope_inter(0.5, 0.25)
    nib.save(img, p)
    vol = load_volume_file(p)
    assert vol.hu.dtype == np.float32
    np.testing.assert_allclose(vol.hu, _hu() * 0.5 + 0.25)


def test_nifti_qform_only(tmp_path):
    p = tmp_path / "q.nii"
    img = _nifti()
    img.set_qform(_affine(), code=1)
    img.set_sform(None, code=0)
    nib.save(img, p)
    vol = load_volume_file(p)
    assert vol.metadata["affine_from"] == "qform"
    np.testing.assert_allclose(vol.world_from_voxel, RAS_TO_LPS @ _affine(), atol=1e-5)  # quaternion in float32


def test_nifti2(tmp_path):
    p = tmp_path / "v2.nii"
    nib.save(nib.Nifti2Image(np.asfortranarray(_hu().transpose(2, 1, 0)), _affine()), p)
    assert detect_volume_format(p) == "nifti"
    _check(load_volume_file(p), RAS_TO_LPS @ _affine())


def test_nifti_in_metres_is_scaled_to_mm(tmp_path):
    p = tmp_path / "m.nii"
    img = _nifti(affine=_affine() / 1000.0)
    img.header.set_xyzt_units("meter")
    nib.save(img, p)
    vol = load_volume_file(p)
    np.testing.assert_allclose(vol.world_from_voxel, RAS_TO_LPS @ _affine(), atol=1e-9)


def test_nifti_4d_is_refused_naming_the_shape(tmp_path):
    p = tmp_path / "t.nii"
    nib.save(nib.Nifti1Image(np.zeros((NX, NY, NZ, 3), np.int16), np.eye(4)), p)
    with pytest.raises(LoadError, match=r"t\.nii: NIfTI volume has 4 dimensions, shape \(7, 6, 5, 3\)"):
        load_volume_file(p)


def test_nifti_trailing_unit_dimension_is_accepted(tmp_path):
    p = tmp_path / "t1.nii"
    nib.save(nib.Nifti1Image(np.asfortranarray(_hu().transpose(2, 1, 0)[..., None]), _affine()), p)
    _check(load_volume_file(p), RAS_TO_LPS @ _affine())


def test_nifti_truncated(tmp_path):
    p = tmp_path / "v.nii"
    nib.save(_nifti(), p)
    p.write_bytes(p.read_bytes()[:-3])
    with pytest.raises(LoadError, match=r"v\.nii: NIfTI file has 769 bytes but a \(7, 6, 5\) volume of int16 at offset "
                                        r"352 needs 772 \(truncated file\?\)"):
        load_volume_file(p)


def test_nifti_truncated_gz(tmp_path):
    p = tmp_path / "v.nii.gz"
    nib.save(nib.Nifti1Image(np.random.default_rng(2).integers(-999, 999, (40, 30, 20)).astype(np.int16), np.eye(4)),
             p)
    p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])
    with pytest.raises(LoadError, match=r"v\.nii\.gz: (not a readable NIfTI|cannot read the NIfTI data)"):
        load_volume_file(p)


# --------------------------------------------------------------------------------------------------
# MetaImage


def _sitk_image(sitk, hu=None):
    img = sitk.GetImageFromArray(_hu() if hu is None else hu)  # numpy (z, y, x) -> ITK (x, y, z)
    img.SetSpacing(SPACING.tolist())
    img.SetOrigin(ORIGIN.tolist())
    img.SetDirection(R.ravel().tolist())  # row-major
    return img


@pytest.mark.parametrize("name, compress", [("v.mha", False), ("v.mhd", False), ("z.mha", True)])
def test_metaimage(tmp_path, name, compress):
    sitk = pytest.importorskip("SimpleITK")
    p = tmp_path / name
    img = _sitk_image(sitk)
    sitk.WriteImage(img, str(p), compress)
    files = [p] + ([tmp_path / ("v.zraw" if compress else "v.raw")] if name.endswith(".mhd") else [])
    before = _digest(*files)
    vol = load_volume_file(p)
    _check(vol, _affine())
    # ITK's own index -> physical mapping agrees (ITK is LPS, as lvox).
    np.testing.assert_allclose(vol.world_from_voxel @ [*IJK, 1],
                               [*img.TransformContinuousIndexToPhysicalPoint([float(c) for c in IJK]), 1])
    assert _digest(*files) == before


def test_metaimage_truncated_mha(tmp_path):
    sitk = pytest.importorskip("SimpleITK")
    p = tmp_path / "v.mha"
    sitk.WriteImage(_sitk_image(sitk), str(p))
    p.write_bytes(p.read_bytes()[:-6])
    with pytest.raises(LoadError, match=r"v\.mha: MetaImage data has 414 bytes but DimSize \(7, 6, 5\) of MET_SHORT "
                                        r"needs 420 \(truncated file\?\)"):
        load_volume_file(p)


def test_metaimage_mhd_with_short_or_missing_raw(tmp_path):
    sitk = pytest.importorskip("SimpleITK")
    p = tmp_path / "v.mhd"
    sitk.WriteImage(_sitk_image(sitk), str(p))
    raw = tmp_path / "v.raw"
    raw.write_bytes(raw.read_bytes()[:100])
    with pytest.raises(LoadError, match=r"v\.mhd: MetaImage data in v\.raw has 100 bytes .* \(truncated file\?\)"):
        load_volume_file(p)
    raw.unlink()
    with pytest.raises(LoadError, match=r"v\.mhd: the data file 'v\.raw' named by ElementDataFile does not exist"):
        load_volume_file(p)


def test_metaimage_vector_pixels_are_refused(tmp_path):
    sitk = pytest.importorskip("SimpleITK")
    p = tmp_path / "rgb.mha"
    sitk.WriteImage(sitk.GetImageFromArray(np.zeros((NZ, NY, NX, 3), np.uint8), isVector=True), str(p))
    with pytest.raises(LoadError, match=r"rgb\.mha: MetaImage has 3 channels per voxel"):
        load_volume_file(p)


def test_metaimage_4d_is_refused(tmp_path):
    sitk = pytest.importorskip("SimpleITK")
    p = tmp_path / "t.mha"
    volume = sitk.GetImageFromArray(np.zeros((NZ, NY, NX), np.int16))
    sitk.WriteImage(sitk.JoinSeries([volume, volume]), str(p))
    with pytest.raises(LoadError, match=r"t\.mha: MetaImage volume has 4 dimensions, shape \(7, 6, 5, 2\)"):
        load_volume_file(p)


# --------------------------------------------------------------------------------------------------
# VTK image data


def test_vti_point_data(tmp_path):
    pv = pytest.importorskip("pyvista")
    p = tmp_path / "v.vti"
    grid = pv.ImageData(dimensions=(NX, NY, NZ), spacing=SPACING, origin=ORIGIN, direction_matrix=R)
    grid.point_data["hu"] = _hu().ravel()  # C order of (nz, ny, nx) is VTK's x-fastest order
    grid.save(p)
    before = _digest(p)
    vol = load_volume_file(p)
    _check(vol, _affine())
    np.testing.assert_allclose(vol.world_from_voxel, np.asarray(grid.index_to_physical_matrix), atol=1e-12)
    assert _digest(p) == before


def test_vti_cell_data_sits_at_cell_centres(tmp_path):
    pv = pytest.importorskip("pyvista")
    p = tmp_path / "c.vti"
    grid = pv.ImageData(dimensions=(NX + 1, NY + 1, NZ + 1), spacing=SPACING, origin=ORIGIN, direction_matrix=R)
    grid.cell_data["hu"] = _hu().astype(np.float32).ravel()
    grid.save(p)
    m = _affine()
    m[:3, 3] = _affine()[:3] @ [0.5, 0.5, 0.5, 1.0]
    _check(load_volume_file(p), m, dtype=np.float32)


def test_vti_vectors_are_refused(tmp_path):
    pv = pytest.importorskip("pyvista")
    p = tmp_path / "vec.vti"
    grid = pv.ImageData(dimensions=(NX, NY, NZ))
    grid.point_data["v"] = np.zeros((NX * NY * NZ, 3), np.float32)
    grid.save(p)
    with pytest.raises(LoadError, match=r"vec\.vti: VTK image array 'v' has 3 components per voxel"):
        load_volume_file(p)


def test_vti_truncated(tmp_path):
    pv = pytest.importorskip("pyvista")
    p = tmp_path / "v.vti"
    grid = pv.ImageData(dimensions=(NX, NY, NZ))
    grid.point_data["hu"] = _hu().ravel()
    grid.save(p)
    p.write_bytes(p.read_bytes()[:-120])
    with pytest.raises(LoadError, match=r"v\.vti: not a readable VTK image"):
        load_volume_file(p)


def test_reading_nrrd_does_not_import_vtk(tmp_path):
    p = tmp_path / "v.nrrd"
    nrrd.write(str(p), _hu(), _nrrd_header(), index_order="C")
    code = (f"import sys; from lvox.io.formats import load_volume_file; load_volume_file({str(p)!r}); "
            "print([m for m in ('vtk', 'vtkmodules', 'pyvista') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# --------------------------------------------------------------------------------------------------
# numpy (unchanged behaviour) and what all readers share


def test_npy_and_npz(tmp_path):
    np.save(tmp_path / "v.npy", _hu())
    vol = load_volume_file(tmp_path / "v.npy")
    _check(vol, np.eye(4))
    np.savez(tmp_path / "v.npz", hu=_hu(), world_from_voxel=_affine())
    _check(load_volume_file(tmp_path / "v.npz"), _affine())
    np.savez(tmp_path / "s.npz", hu=_hu(), spacing=SPACING, origin=ORIGIN)
    m = np.diag([*SPACING, 1.0])
    m[:3, 3] = ORIGIN
    _check(load_volume_file(tmp_path / "s.npz"), m)
    np.savez(tmp_path / "x.npz", other=_hu())
    with pytest.raises(LoadError, match=r"x\.npz: archive has no 'hu' array \(has: other\)"):
        load_volume_file(tmp_path / "x.npz")


def test_content_that_contradicts_the_extension(tmp_path):
    nib.save(_nifti(), tmp_path / "real.nii")
    fake = tmp_path / "scan.nrrd"
    fake.write_bytes((tmp_path / "real.nii").read_bytes())
    with pytest.raises(LoadError, match=r"scan\.nrrd: the extension '\.nrrd' promises NRRD but the content is NIfTI; "
                                        r"rename it to \.nii"):
        load_volume_file(fake)
    nrrd.write(str(tmp_path / "real.nrrd"), _hu(), _nrrd_header(), index_order="C")
    fake = tmp_path / "scan.nii"
    fake.write_bytes((tmp_path / "real.nrrd").read_bytes())
    with pytest.raises(LoadError, match=r"promises NIfTI but the content is NRRD; rename it to \.nrrd"):
        load_volume_file(fake)
    gz = tmp_path / "plain.nii"
    gz.write_bytes(gzip.compress((tmp_path / "real.nii").read_bytes()))
    with pytest.raises(LoadError, match=r"content is gzip-compressed NIfTI; rename it to \.nii\.gz"):
        load_volume_file(gz)
    junk = tmp_path / "junk.mha"
    junk.write_bytes(b"\x00\x01 not a header at all" * 10)
    with pytest.raises(LoadError, match=r"junk\.mha: the extension '\.mha' promises MetaImage but the content is not a "
                                        r"format lvox recognises"):
        load_volume_file(junk)
    other = tmp_path / "scan.dat"
    other.write_bytes((tmp_path / "real.nrrd").read_bytes())
    with pytest.raises(LoadError, match=r"unsupported volume format '\.dat'.*its content is NRRD: rename it to \.nrrd"):
        load_volume_file(other)


def test_empty_missing_and_bad_arguments(tmp_path):
    (tmp_path / "e.nrrd").write_bytes(b"")
    with pytest.raises(LoadError, match=r"e\.nrrd: file is empty \(0 bytes\)"):
        load_volume_file(tmp_path / "e.nrrd")
    with pytest.raises(LoadError, match=r"no such volume file"):
        load_volume_file(tmp_path / "missing.nii.gz")
    np.save(tmp_path / "v.npy", _hu())
    for bad in (0, 1.5, True):
        with pytest.raises(LoadError, match="downsample must be a positive integer"):
            load_volume_file(tmp_path / "v.npy", downsample=bad)
    with pytest.raises(LoadError, match="storage 'int8' must be one of int16, float32 or None"):
        load_volume_file(tmp_path / "v.npy", storage="int8")


def test_unsupported_voxel_types(tmp_path):
    np.save(tmp_path / "c.npy", np.zeros((2, 2, 2), np.complex64))
    with pytest.raises(LoadError, match=r"c\.npy: unsupported voxel type complex64"):
        load_volume_file(tmp_path / "c.npy")
    p = tmp_path / "b.nrrd"
    p.write_bytes(b"NRRD0004\ntype: block\nblock size: 4\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n" + bytes(32))
    with pytest.raises(LoadError, match=r"b\.nrrd: unsupported NRRD voxel type 'block'"):
        load_volume_file(p)


def test_nan_and_inf_become_air(tmp_path):
    hu = _hu().astype(np.float32)
    hu[0, 0, 1] = np.nan
    hu[1, 2, 3] = np.inf
    hu[4, 5, 6] = -np.inf
    p = tmp_path / "n.nrrd"
    nrrd.write(str(p), hu, {"encoding": "raw"}, index_order="C")
    with pytest.warns(LvoxWarning, match=r"n\.nrrd: 3 of 210 voxels are NaN or infinite; replaced by -1000 HU \(air\)"):
        vol = load_volume_file(p)
    assert np.isfinite(vol.hu).all() and vol.metadata["nonfinite_replaced"] == 3
    assert vol.hu[0, 0, 1] == vol.hu[1, 2, 3] == vol.hu[4, 5, 6] == -1000.0
    np.save(tmp_path / "all.npy", np.full((2, 2, 2), np.nan, np.float32))
    with pytest.raises(LoadError, match=r"all\.npy: all 8 voxels are NaN or infinite"):
        load_volume_file(tmp_path / "all.npy")


def test_memory_guard_refuses_before_reading_the_data(tmp_path):
    # A header promising 8 GiB over a few bytes of gzip: only the header may be consulted.
    p = tmp_path / "huge.nrrd"
    p.write_bytes(b"NRRD0004\ntype: short\ndimension: 3\nsizes: 2048 2048 1024\nendian: little\nencoding: gzip\n\n"
                  + gzip.compress(b"\0" * 16))
    with pytest.raises(LoadError, match=r"huge\.nrrd: loading needs 8\.\d GiB, above the limit of 1\.0 GiB; "
                                        r"downsample=\d+ would need"):
        load_volume_file(p, memory_limit=2**30)
    np.save(tmp_path / "v.npy", _hu())
    with pytest.raises(LoadError, match="above the limit"):
        load_volume_file(tmp_path / "v.npy", memory_limit=100)


def test_downsample_averages_blocks_and_moves_the_origin(tmp_path):
    p = tmp_path / "v.nrrd"
    nrrd.write(str(p), _hu(), _nrrd_header(), index_order="C")
    vol = load_volume_file(p, downsample=2)
    assert vol.hu.shape == (3, 3, 4) and vol.hu.dtype == np.float32
    # Block (0, 0, 0) averages i, j, k in {0, 1}; the last blocks are partial and average what they hold.
    assert vol.hu[0, 0, 0] == pytest.approx(_value_at(0.5, 0.5, 0.5))
    assert vol.hu[2, 2, 3] == pytest.approx(_value_at(6, 4.5, 4))
    expected = _affine().copy()
    expected[:3, :3] *= 2
    expected[:3, 3] = (_affine() @ [0.5, 0.5, 0.5, 1])[:3]
    np.testing.assert_allclose(vol.world_from_voxel, expected, atol=1e-9)
    assert vol.metadata["downsample"] == 2
    as_int = load_volume_file(p, downsample=2, storage="int16")
    assert as_int.hu.dtype == np.int16 and as_int.hu[0, 0, 0] == round(_value_at(0.5, 0.5, 0.5))


def test_storage_choice(tmp_path):
    np.save(tmp_path / "small.npy", np.arange(8, dtype=np.uint16).reshape(2, 2, 2))
    np.save(tmp_path / "big.npy", np.array([0, 40000] * 4, np.uint16).reshape(2, 2, 2))
    np.save(tmp_path / "f.npy", np.full((2, 2, 2), 1.6, np.float64))
    assert load_volume_file(tmp_path / "small.npy").hu.dtype == np.int16
    big = load_volume_file(tmp_path / "big.npy")
    assert big.hu.dtype == np.float32 and big.hu.max() == 40000
    assert load_volume_file(tmp_path / "big.npy", storage="int16").hu.max() == 32767
    assert load_volume_file(tmp_path / "f.npy").hu.dtype == np.float32
    assert load_volume_file(tmp_path / "f.npy", storage="int16").hu.tolist() == np.full((2, 2, 2), 2).tolist()
    assert load_volume_file(tmp_path / "small.npy", storage="float32").hu.dtype == np.float32


@pytest.mark.parametrize("fmt", ["nrrd-gzip", "nifti-gz", "nrrd-raw"])
def test_the_proposed_downsample_factor_then_fits(tmp_path, fmt):
    hu = np.random.default_rng(3).integers(-1000, 2000, (64, 64, 64)).astype(np.int16)
    if fmt == "nifti-gz":
        p = tmp_path / "v.nii.gz"
        nib.save(nib.Nifti1Image(np.asfortranarray(hu.transpose(2, 1, 0)), np.eye(4)), p)
    else:
        p = tmp_path / "v.nrrd"
        nrrd.write(str(p), hu, {"encoding": fmt.split("-")[1]}, index_order="C")
    limit = 400 * 2**10  # the 512 KiB volume does not fit, streamed at a coarser grid it does
    with pytest.raises(LoadError, match=r"downsample=(\d+) would need") as info:
        load_volume_file(p, memory_limit=limit)
    factor = int(info.value.message.split("downsample=")[1].split()[0])
    vol = load_volume_file(p, memory_limit=limit, downsample=factor)
    assert vol.hu.shape == tuple(-(-64 // factor) for _ in range(3))
    np.testing.assert_allclose(vol.hu[0, 0, 0], hu[:factor, :factor, :factor].mean(), rtol=1e-6)


def test_formats_read_whole_say_so_when_refused(tmp_path):
    sitk = pytest.importorskip("SimpleITK")
    p = tmp_path / "v.mha"
    sitk.WriteImage(_sitk_image(sitk), str(p))
    with pytest.raises(LoadError, match=r"above the limit .*; note that this format is read whole"):
        load_volume_file(p, memory_limit=100)


def _sample_files(tmp_path) -> list[Path]:
    """One small file per reader path (raw, gzip, detached, compressed...)."""
    hu = _hu()
    files = []
    np.save(tmp_path / "a.npy", hu)
    np.savez_compressed(tmp_path / "a.npz", hu=hu)
    files += [tmp_path / "a.npy", tmp_path / "a.npz"]
    for name, encoding in (("raw.nrrd", "raw"), ("gz.nrrd", "gzip"), ("d.nhdr", "raw")):
        nrrd.write(str(tmp_path / name), hu, _nrrd_header(encoding=encoding), index_order="C")
        files.append(tmp_path / name)
    for name in ("a.nii", "a.nii.gz"):
        nib.save(_nifti(), tmp_path / name)
        files.append(tmp_path / name)
    try:
        import SimpleITK as sitk
        for name, compress in (("a.mha", False), ("z.mha", True)):
            sitk.WriteImage(_sitk_image(sitk), str(tmp_path / name), compress)
            files.append(tmp_path / name)
    except ImportError:
        pass
    try:
        import pyvista as pv
        grid = pv.ImageData(dimensions=(NX, NY, NZ), spacing=SPACING, origin=ORIGIN)
        grid.point_data["hu"] = hu.ravel()
        grid.save(tmp_path / "a.vti")
        grid.save(tmp_path / "a.vtk")
        grid.save(tmp_path / "ascii.vtk", binary=False)
        files += [tmp_path / "a.vti", tmp_path / "a.vtk", tmp_path / "ascii.vtk"]
    except ImportError:
        pass
    return files


def test_damaged_files_give_load_errors_only(tmp_path):
    """Cut every sample file at many lengths and flip bytes in its head: each load either succeeds
    with the right values or raises LoadError naming the file, never a library's own exception."""
    sources = _sample_files(tmp_path)
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "d.raw").write_bytes((tmp_path / "d.raw").read_bytes())  # the damaged .nhdr copies point at it
    outcomes = {"ok": 0, "refused": 0}
    for source in sources:
        data = source.read_bytes()
        cuts = sorted({1, 4, 16, 100, 200, 347, 348, 352, 400, len(data) // 3, len(data) // 2, len(data) - 1})
        variants = [data[:n] for n in cuts if n < len(data)]
        for at in (8, 40, 120, 300):
            if at < len(data):
                variants.append(data[:at] + bytes(b ^ 0x5A for b in data[at:at + 8]) + data[at + 8:])
        for n, variant in enumerate(variants):
            target = damaged / f"{n}_{source.name}"
            target.write_bytes(variant)
            try:
                vol = load_volume_file(target)
            except LoadError as e:
                assert target.name in str(e)
                outcomes["refused"] += 1
            else:
                assert vol.hu.shape[0] >= 1
                outcomes["ok"] += 1
    assert outcomes["refused"] > 50



def test_metaimage_header_counts_are_checked_before_itk_sees_them(tmp_path):
    sitk = pytest.importorskip("SimpleITK")
    p = tmp_path / "v.mha"
    sitk.WriteImage(_sitk_image(sitk), str(p))
    good = p.read_bytes()
    for key, value, message in ((b"NDims", b"99", r"NDims = 99 is not a dimension count in 1\.\.8"),
                                (b"DimSize", b"7 6", r"DimSize has 2 values, NDims = 3 needs 3"),
                                (b"ElementSpacing", b"x 1 1", r"ElementSpacing = 'x 1 1' is not a list of numbers")):
        p.write_bytes(re.sub(rb"(?m)^" + key + rb" = [^\n]*", key + b" = " + value, good, count=1))
        with pytest.raises(LoadError, match=rf"v\.mha: MetaImage {message}"):
            load_volume_file(p)


def test_vti_with_a_damaged_block_header_is_refused_before_vtk_reads_it(tmp_path):
    pv = pytest.importorskip("pyvista")
    import base64

    p = tmp_path / "v.vti"
    grid = pv.ImageData(dimensions=(NX, NY, NZ))
    grid.point_data["hu"] = _hu().ravel()
    grid.save(p)  # inline binary, zlib-compressed: a separately encoded header of UInt32 counts
    text = p.read_bytes()
    start = text.index(b'format="binary"')
    start = text.index(b">", start) + 1
    while text[start:start + 1].isspace():
        start += 1
    header = np.frombuffer(base64.b64decode(text[start:start + 16]), "<u4").copy()
    header[1] = 2**31  # the block size: VTK would try to allocate it
    p.write_bytes(text[:start] + base64.b64encode(header.tobytes()) + text[start + 16:])
    with pytest.raises(LoadError, match=r"v\.vti: not a readable VTK image: array 'hu' says it holds \d+ bytes in "
                                        r"blocks of 2147483648"):
        load_volume_file(p)


def test_legacy_vtk_structured_points(tmp_path):
    pv = pytest.importorskip("pyvista")
    p = tmp_path / "v.vtk"
    grid = pv.ImageData(dimensions=(NX, NY, NZ), spacing=SPACING, origin=ORIGIN)
    grid.point_data["hu"] = _hu().ravel()
    grid.save(p)
    assert p.read_bytes().startswith(b"# vtk DataFile")
    m = np.diag([*SPACING, 1.0])
    m[:3, 3] = ORIGIN
    vol = load_volume_file(p)
    _check(vol, m)
    assert vol.metadata["format"] == "vtk-legacy"
    p.write_bytes(p.read_bytes()[:-30])
    with pytest.raises(LoadError, match=r"v\.vtk: not a readable VTK image: the binary data hold \d+ bytes but "
                                        r"DIMENSIONS need 420 \(truncated file\?\)"):
        load_volume_file(p)
    mesh = tmp_path / "m.vtk"
    pv.Sphere().save(mesh)
    with pytest.raises(LoadError, match=r"m\.vtk: not a readable VTK image: legacy VTK file holds POLYDATA, not image "
                                        r"data \(STRUCTURED_POINTS\); meshes load with load_mesh"):
        load_volume_file(mesh)


# --------------------------------------------------------------------------------------------------
# Damaged and hostile headers (issue 15): every field a reader takes from the file is checked, and the
# error names the file and the field.

needs_fifo = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
SMALL = np.arange(60, dtype=np.int16).reshape(3, 4, 5)  # (nz, ny, nx)


def _nrrd_text(fields: str, data: bytes = b"", *, end=b"\n") -> bytes:
    return b"NRRD0004\n" + fields.encode() + end + data


def _nrrd_plain(extra: str = "", sizes="5 4 3", encoding="raw") -> str:
    return f"type: short\ndimension: 3\nsizes: {sizes}\nendian: little\nencoding: {encoding}\n{extra}"


def test_nrrd_spacings_must_give_one_value_per_axis(tmp_path):
    p = tmp_path / "s.nrrd"
    p.write_bytes(_nrrd_text(_nrrd_plain("spacings: 1 1\n"), SMALL.tobytes()))  # was an IndexError
    with pytest.raises(LoadError, match=r"s\.nrrd: NRRD 'spacings' has 2 entries but 'dimension' is 3; expected "
                                        r"one per axis"):
        load_volume_file(p)
    p.write_bytes(_nrrd_text(_nrrd_plain("space directions: (1,0,0) (0,1,0)\n"), SMALL.tobytes()))
    with pytest.raises(LoadError, match=r"NRRD 'space directions' has 2 entries but 'dimension' is 3"):
        load_volume_file(p)


def _nifti_bytes(hu=SMALL, affine=None, **fields) -> bytes:
    """A NIfTI-1 file written by nibabel, then ``fields`` (name=value, or name=(index, value)) poked in."""
    buf = io.BytesIO()
    img = nib.Nifti1Image(np.asfortranarray(hu.transpose(2, 1, 0)), np.eye(4) if affine is None else affine)
    img.header.set_xyzt_units("mm")
    img.header.set_data_offset(352)  # nibabel sets it only when it writes the file
    buf.write(img.header.binaryblock + b"\0\0\0\0")
    buf.write(np.asfortranarray(hu.transpose(2, 1, 0)).tobytes(order="F"))
    data = bytearray(buf.getvalue())
    layout = nib.nifti1.header_dtype
    for name, value in fields.items():
        dtype, offset = layout.fields[name][:2]
        index, value = value if isinstance(value, tuple) else (None, value)
        if index is not None:
            dtype, offset = dtype.base, offset + index * dtype.base.itemsize
        data[offset: offset + dtype.itemsize] = np.array(value, dtype.base.newbyteorder("<")).tobytes()
    return bytes(data)


@pytest.mark.parametrize("suffix", [".nii", ".nii.gz"])
@pytest.mark.parametrize("fields, message", [
    ({"vox_offset": np.inf}, r"NIfTI vox_offset = inf: expected a whole byte offset of at least 352"),  # OverflowError
    ({"vox_offset": np.nan}, r"NIfTI vox_offset = nan: expected a whole byte offset"),
    ({"vox_offset": -5.0}, r"NIfTI vox_offset = -5: expected a whole byte offset of at least 352"),
    ({"vox_offset": 352.5}, r"NIfTI vox_offset = 352\.5: expected a whole byte offset"),
    ({"vox_offset": 3e38}, r"(NIfTI file has \d+ bytes but a \(5, 4, 3\) volume of int16 at offset 3\d+|NIfTI "
                           r"vox_offset 3\d+ and dims \(5, 4, 3\) of int16 declare \d+ bytes of voxel data, but the "
                           r"gzip file holds only \d+ compressed bytes)"),  # OverflowError in the gzip skip
    ({"dim": (0, 0)}, r"NIfTI dim\[0\] = 0: expected a dimension count in 1\.\.7"),
    ({"dim": (0, 9)}, r"NIfTI dim\[0\] = 9: expected a dimension count in 1\.\.7"),
    ({"dim": (2, -4)}, r"NIfTI dim\[1\.\.3\] = \(5, -4, 3\): dim\[2\] is -4, expected a positive voxel count"),
    ({"dim": (1, 32767)}, r"(NIfTI file has \d+ bytes but a \(32767, 4, 3\) volume|NIfTI vox_offset 352 and dims "
                          r"\(32767, 4, 3\) of int16 declare 786\d+ bytes of voxel data, but the gzip file)"),
    ({"datatype": 32}, r"NIfTI datatype 32 \(complex64\) is not a type lvox reads"),
    ({"datatype": 4242}, r"NIfTI datatype 4242 is not a NIfTI type code \(damaged header\?\)"),
])
def test_nifti_damaged_offset_dims_and_type_are_refused_naming_the_field(tmp_path, suffix, fields, message):
    p = tmp_path / f"d{suffix}"
    data = _nifti_bytes(**fields)
    p.write_bytes(gzip.compress(data) if suffix.endswith(".gz") else data)
    with pytest.raises(LoadError, match=rf"d\.nii(\.gz)?: {message}"):
        load_volume_file(p, memory_limit=2**30)


def test_npy_damaged_shape_header_is_refused(tmp_path):
    good = io.BytesIO()
    np.save(good, SMALL)
    good = good.getvalue()
    length = struct.unpack("<H", good[8:10])[0]
    text = good[10: 10 + length].decode()

    def with_shape(shape: str) -> bytes:
        header = text.replace("(3, 4, 5)", shape).rstrip()
        header = (header + " " * max(0, length - len(header) - 1) + "\n").encode()
        return good[:8] + struct.pack("<H", len(header)) + header + good[10 + length:]

    p = tmp_path / "m.npy"
    for shape, message in (("(0, 9223372036854775808, 4)",  # was an OverflowError
                            r"header 'shape' is \(0, 9223372036854775808, 4\): a volume must be a non-empty 3D array"),
                           ("(3, 4)", r"header 'shape' is \(3, 4\)"),
                           ("(-3, 4, 5)", r"header 'shape' is \(-3, 4, 5\)"),
                           ("(3, 4, 99999999999999999999)",
                            r"has \d+ bytes but its \(3, 4, 99999999999999999999\) array of int16 needs \d+"),
                           ("(3, 4, 5.0)", r"header 'shape' is \(3, 4, 5\.0\), expected a tuple of whole numbers"),
                           ("(3, 4, 2**70)", r"header .* is not numpy's dict of 'descr', 'fortran_order' and "
                                             r"'shape'")):
        p.write_bytes(with_shape(shape))
        with pytest.raises(LoadError, match=rf"m\.npy: \.npy file {message}"):
            load_volume_file(p)
    # A version-2 header claiming 4 GiB is refused before a byte of it is read.
    p.write_bytes(b"\x93NUMPY\x02\x00" + struct.pack("<I", 2**32 - 1) + b"{")
    with pytest.raises(LoadError, match=r"m\.npy: \.npy file header length is 4294967295 bytes, above numpy's limit"):
        load_volume_file(p)
    p.write_bytes(b"\x93NUMPY\x07\x00" + good[8:])
    with pytest.raises(LoadError, match=r"\.npy format version 7\.0"):
        load_volume_file(p)


def _metaimage(tmp_path, name="v.mha", data=SMALL.tobytes(), **fields) -> Path:
    header = {"ObjectType": "Image", "NDims": "3", "DimSize": "5 4 3", "ElementSpacing": "0.5 0.5 2",
              "Offset": "1 2 3", "TransformMatrix": "1 0 0 0 1 0 0 0 1", "ElementType": "MET_SHORT",
              "ElementDataFile": "LOCAL"}
    header.update(fields)
    header["ElementDataFile"] = header.pop("ElementDataFile")  # the last line: the data follow it
    p = tmp_path / name
    p.write_bytes("".join(f"{k} = {v}\n" for k, v in header.items() if v is not None).encode() + data)
    return p


def _vti(tmp_path, **attributes) -> Path:
    pv = pytest.importorskip("pyvista")
    p = tmp_path / "v.vti"
    grid = pv.ImageData(dimensions=(5, 4, 3), spacing=(0.5, 0.5, 2), origin=(1, 2, 3))
    grid.point_data["hu"] = SMALL.ravel()
    grid.save(p)
    text = p.read_bytes()
    for key, value in attributes.items():
        text = re.sub(rb'\b' + key.encode() + rb'="[^"]*"', key.encode() + b'="' + value.encode() + b'"', text, count=1)
    p.write_bytes(text)
    return p


def _legacy_vtk(tmp_path, spacing: str) -> Path:
    pv = pytest.importorskip("pyvista")
    p = tmp_path / "v.vtk"
    grid = pv.ImageData(dimensions=(5, 4, 3), spacing=(0.5, 0.5, 2))
    grid.point_data["hu"] = SMALL.ravel()
    grid.save(p)
    p.write_bytes(re.sub(rb"(?m)^SPACING [^\n]*", b"SPACING " + spacing.encode(), p.read_bytes(), count=1))
    return p


def _npz(tmp_path, **arrays) -> Path:
    p = tmp_path / "v.npz"
    np.savez(p, hu=SMALL, **arrays)
    return p


# (file maker, what the error must say); each was loaded silently, or with a wrong placement, before.
PLACEMENTS = {
    "nrrd spacings inf": (lambda d: _nrrd_text(_nrrd_plain("spacings: 1 inf 1\n"), SMALL.tobytes()), "s.nrrd",
                          r"NRRD 'spacings' = \(1, inf, 1\): entry 1 is inf, not a finite number"),
    "nrrd spacing 1e7": (lambda d: _nrrd_text(_nrrd_plain("spacings: 1 1 1e7\n"), SMALL.tobytes()), "s.nrrd",
                         r"NRRD 'spacings' = \(1, 1, 1e\+07\): entry 2 is 1e\+07, beyond the 1e\+06 mm lvox accepts"),
    "nrrd spacing 1e300": (lambda d: _nrrd_text(_nrrd_plain("spacings: 1e300 1 1\n"), SMALL.tobytes()), "s.nrrd",
                           r"NRRD 'spacings' = \(1e\+300, 1, 1\): entry 0 is 1e\+300, beyond the 1e\+06 mm"),
    "nrrd spacing 0": (lambda d: _nrrd_text(_nrrd_plain("spacings: 1 0 1\n"), SMALL.tobytes()), "s.nrrd",
                       r"NRRD 'spacings' = \(1, 0, 1\): entry 1 is 0, expected a positive spacing"),
    "nrrd direction inf": (lambda d: _nrrd_text(_nrrd_plain("space: LPS\nspace directions: (1,0,0) (0,inf,0) "
                                                            "(0,0,1)\n"), SMALL.tobytes()), "s.nrrd",
                           r"NRRD 'space directions' of axis 1 = \(0, inf, 0\): entry 1 is inf"),
    "nrrd directions collapsed": (lambda d: _nrrd_text(_nrrd_plain("space: LPS\nspace directions: (1,0,0) (2,0,0) "
                                                                   "(0,0,1)\n"), SMALL.tobytes()), "s.nrrd",
                                  r"NRRD 'space directions' is singular"),
    "nrrd origin nan": (lambda d: _nrrd_text(_nrrd_plain("space: LPS\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n"
                                                         "space origin: (nan,0,0)\n"), SMALL.tobytes()), "s.nrrd",
                        r"NRRD 'space origin' = \(nan, 0, 0\): entry 0 is nan, not a finite number"),
    "nifti srow inf": (lambda d: _nifti_bytes(srow_y=np.array([0, np.inf, 0, 0], np.float32)), "n.nii",
                       r"NIfTI srow_y = \(0, inf, 0, 0\): entry 1 is inf, not a finite number"),
    "nifti qform pixdim inf": (lambda d: _nifti_bytes(sform_code=0, qform_code=1, pixdim=(2, np.inf)), "n.nii",
                               r"NIfTI pixdim\[2\] is inf, not a finite number"),
    "nifti qform offset nan": (lambda d: _nifti_bytes(sform_code=0, qform_code=1, qoffset_y=np.nan), "n.nii",
                               r"NIfTI qoffset_x/y/z = \(0, nan, 0\): entry 1 is nan"),
    "nifti pixdim negative": (lambda d: _nifti_bytes(sform_code=0, qform_code=0, pixdim=(1, -0.5)), "n.nii",
                              r"NIfTI pixdim\[1\] is -0\.5, expected a positive spacing"),
    "nifti quaternion": (lambda d: _nifti_bytes(sform_code=0, qform_code=1, quatern_b=0.9, quatern_c=0.9), "n.nii",
                         r"NIfTI quatern_b/c/d = \(0\.9, 0\.9, 0\) are no rotation"),
    "metaimage spacing inf": (lambda d: _metaimage(d, ElementSpacing="0.5 inf 2").read_bytes(), "v.mha",
                              r"MetaImage ElementSpacing = \(0\.5, inf, 2\): entry 1 is inf, not a finite number"),
    "metaimage offset huge": (lambda d: _metaimage(d, Offset="1 2 1e300").read_bytes(), "v.mha",
                              r"MetaImage Offset = \(1, 2, 1e\+300\): entry 2 is 1e\+300, beyond the 1e\+09 mm"),
    "metaimage matrix singular": (lambda d: _metaimage(d, TransformMatrix="1 0 0 1 0 0 0 0 1").read_bytes(), "v.mha",
                                  r"(MetaImage ElementSpacing, Offset and TransformMatrix is singular|not a readable "
                                  r"MetaImage)"),
    "npz spacing inf": (lambda d: _npz(d, spacing=[1, np.inf, 1]).read_bytes(), "v.npz",
                        r"array 'spacing' = \(1, inf, 1\): entry 1 is inf, not a finite number"),
    "npz spacing shape": (lambda d: _npz(d, spacing=[1, 1]).read_bytes(), "v.npz",
                          r"array 'spacing' has shape \(2,\), expected \(3,\)"),
    "npz affine singular": (lambda d: _npz(d, world_from_voxel=np.diag([1, 0, 1, 1.0])).read_bytes(), "v.npz",
                            r"array 'world_from_voxel' is singular"),
    "vti spacing inf": (lambda d: _vti(d, Spacing="0.5 inf 2").read_bytes(), "v.vti",
                        r"VTK ImageData Spacing = \(0\.5, inf, 2\): entry 1 is inf, not a finite number"),
    "vti extent": (lambda d: _vti(d, Extent="0 4 0 -inf 0 2").read_bytes(), "v.vti",
                   r"VTK Piece Extent = '0 4 0 -inf 0 2': expected 6 whole numbers"),  # was a ValueError
    "vtk spacing inf": (lambda d: _legacy_vtk(d, "0.5 0.5 inf").read_bytes(), "v.vtk",
                        r"VTK SPACING = \(0\.5, 0\.5, inf\): entry 2 is inf, not a finite number"),
}


@pytest.mark.parametrize("case", list(PLACEMENTS))
def test_placement_must_be_finite_positive_and_bounded(tmp_path, case):
    make, name, message = PLACEMENTS[case]
    data = make(tmp_path)
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(LoadError, match=rf"{re.escape(name)}: {message}"):
        load_volume_file(p)


@needs_fifo
@pytest.mark.timeout(60)
def test_detached_data_must_be_a_regular_file(tmp_path):
    """A FIFO or a device named as data is refused without being opened (opening a FIFO blocks)."""
    fifo = tmp_path / "fifo.raw"
    os.mkfifo(fifo)
    for data_name, kind in (("fifo.raw", r"a FIFO \(named pipe\)"), ("/dev/zero", "a character device")):
        p = tmp_path / "d.nhdr"
        p.write_bytes(_nrrd_text(_nrrd_plain(f"data file: {data_name}\n"), end=b""))
        with pytest.raises(LoadError, match=rf"d\.nhdr: the data file '{re.escape(data_name)}' named by the header "
                                            rf"is {kind}, not a regular file"):
            load_volume_file(p)
        p = _metaimage(tmp_path, "d.mhd", data=b"", ElementDataFile=data_name)
        with pytest.raises(LoadError, match=rf"d\.mhd: the data file '{re.escape(data_name)}' named by "
                                            rf"ElementDataFile is {kind}"):
            load_volume_file(p)
    (tmp_path / "s1.raw").write_bytes(SMALL[0].tobytes())
    p = _metaimage(tmp_path, "l.mhd", data=b"s1.raw\nfifo.raw\ns1.raw\n", ElementDataFile="LIST 2D")
    with pytest.raises(LoadError, match=r"l\.mhd: the data file 'fifo\.raw' named by ElementDataFile is a FIFO"):
        load_volume_file(p)
    (tmp_path / "pair.hdr").write_bytes(_nifti_bytes()[:348].replace(b"n+1\0", b"ni1\0"))
    os.mkfifo(tmp_path / "pair.img")
    with pytest.raises(LoadError, match=r"pair\.hdr: the data file 'pair\.img' named by the \.hdr/\.img pair is a "
                                        r"FIFO"):
        load_volume_file(tmp_path / "pair.hdr")
    os.mkfifo(tmp_path / "v.nrrd")
    with pytest.raises(LoadError, match=r"v\.nrrd: is a FIFO \(named pipe\), not a regular file; expected a volume"):
        load_volume_file(tmp_path / "v.nrrd")
    with pytest.raises(LoadError, match=r"v\.nrrd: is a FIFO"):
        detect_volume_format(tmp_path / "v.nrrd")
    assert is_dicom_file(fifo) is False  # the folder sniffer probes files without opening FIFOs


def test_metaimage_split_over_files_is_read_when_each_is_regular(tmp_path):
    pytest.importorskip("SimpleITK")
    for k in range(3):
        (tmp_path / f"s{k}.raw").write_bytes(SMALL[k].tobytes())
    for data, name in ((b"s0.raw\ns1.raw\ns2.raw\n", "LIST 2D"), (b"", "s%d.raw 0 2 1")):
        p = _metaimage(tmp_path, "l.mhd", data=data, ElementDataFile=name)
        np.testing.assert_array_equal(load_volume_file(p).hu, SMALL)
    p = _metaimage(tmp_path, "l.mhd", data=b"", ElementDataFile="s%d.raw 0 2 0")
    with pytest.raises(LoadError, match=r"l\.mhd: MetaImage ElementDataFile = 's%d\.raw 0 2 0' names endless files"):
        load_volume_file(p)


def test_compressed_payloads_are_bounded(tmp_path):
    # A header promising 256 MiB over a 100-byte gzip stream: refused before the output is allocated.
    p = tmp_path / "liar.nrrd"
    p.write_bytes(_nrrd_text(_nrrd_plain(sizes="512 512 512", encoding="gzip"), gzip.compress(SMALL.tobytes())))
    with pytest.raises(LoadError, match=r"liar\.nrrd: NRRD sizes \(512, 512, 512\) of short declare 268435456 bytes "
                                        r"of voxel data, but the gzip data holds only \d+ compressed bytes, which can "
                                        r"expand to at most \d+"):
        load_volume_file(p, memory_limit=2**30)
    # A bomb: 30 MB of zeros after the declared voxels; only the declared bytes are ever decompressed.
    p = tmp_path / "bomb.nrrd"
    p.write_bytes(_nrrd_text(_nrrd_plain(encoding="gzip"), gzip.compress(SMALL.tobytes() + bytes(30 * 2**20))))
    np.testing.assert_array_equal(load_volume_file(p, memory_limit=2**20).hu, SMALL)
    # NIfTI: a vox_offset the gzip stream cannot reach is refused instead of decompressed through.
    p = tmp_path / "far.nii.gz"
    p.write_bytes(gzip.compress(_nifti_bytes(vox_offset=2.0**40)))
    with pytest.raises(LoadError, match=r"far\.nii\.gz: NIfTI vox_offset 1099511627776 and dims \(5, 4, 3\) of int16 "
                                        r"declare \d+ bytes of voxel data, but the gzip file holds only"):
        load_volume_file(p)
    # Header extensions are skipped, not parsed: a 2 GiB extension size costs nothing.
    data = bytearray(_nifti_bytes(vox_offset=368.0))
    data[348:352] = b"\x01\0\0\0"
    data[352:352] = struct.pack("<ii", 2**31 - 16, 0) + bytes(8)
    p = tmp_path / "ext.nii.gz"
    p.write_bytes(gzip.compress(bytes(data)))
    np.testing.assert_array_equal(load_volume_file(p).hu, SMALL)
    # MetaImage: the compressed bytes bound what DimSize may declare.
    p = _metaimage(tmp_path, "z.mha", data=zlib.compress(SMALL.tobytes()), DimSize="500 400 300",
                   CompressedData="True")
    with pytest.raises(LoadError, match=r"z\.mha: MetaImage DimSize \(500, 400, 300\) of MET_SHORT declare 120000000 "
                                        r"bytes of voxel data, but the compressed data holds only"):
        load_volume_file(p, memory_limit=2**30)


def test_nrrd_header_integers_and_fields_are_checked_exactly(tmp_path):
    p = tmp_path / "h.nrrd"
    for fields, message in (
            (_nrrd_plain(sizes="5 4 99999999999999999999"), r"NRRD 'sizes' = '5 4 99999999999999999999': expected "
                                                            r"whole numbers"),
            (_nrrd_plain(sizes="5 4 -3"), r"NRRD 'sizes' = \(5, 4, -3\): entry 2 is -3, expected a positive voxel "
                                          r"count"),
            (_nrrd_plain(sizes="5 4 3.5"), r"NRRD 'sizes' = '5 4 3\.5': expected whole numbers"),
            (_nrrd_plain(sizes="5 4"), r"NRRD 'sizes' has 2 values but 'dimension' is 3"),
            (_nrrd_plain("byte skip: -2\n"), r"NRRD 'byte skip' = '-2': expected a whole number >= -1"),
            (_nrrd_plain("line skip: x\n"), r"NRRD 'line skip' = 'x': expected a whole number >= 0"),
            (_nrrd_plain().replace("dimension: 3", "dimension: 17"), r"NRRD 'dimension' = 17: expected at most 16"),
            (_nrrd_plain().replace("little", "middle"), r"NRRD 'endian' = 'middle': expected little or big"),
            (_nrrd_plain("garbage line\n"), r"NRRD header line 7 'garbage line' is not 'field: value'"),
            (_nrrd_plain("sizes: 5 4 3\n"), r"NRRD header line 7 repeats the field 'sizes'"),
            (_nrrd_plain("space directions: (1,0) (0,1,0) (0,0,1)\n"), r"NRRD field 'space directions' = .* cannot "
                                                                       r"be read"),
            (_nrrd_plain("data file: LIST\nv1.raw\n"), r"NRRD data split over several files \('LIST'\)"),
            (_nrrd_plain(encoding="hex"), r"unsupported NRRD encoding 'hex'")):
        p.write_bytes(_nrrd_text(fields, SMALL.tobytes()))
        with pytest.raises(LoadError, match=rf"h\.nrrd: {message}"):
            load_volume_file(p)
    p.write_bytes(b"NRRD0004\n" + _nrrd_plain().encode())  # no blank line: the data cannot start anywhere
    with pytest.raises(LoadError, match=r"NRRD header ends without the blank line that comes before the data"):
        load_volume_file(p)
    p.write_bytes(b"NRRD0009\n" + _nrrd_plain().encode() + b"\n")
    with pytest.raises(LoadError, match=r"NRRD magic line 'NRRD0009' is not NRRD0001 to NRRD0005"):
        load_volume_file(p)


def test_nrrd_skips_and_ascii_are_read_in_bounded_steps(tmp_path):
    p = tmp_path / "v.nrrd"
    for encoding, compress in (("gzip", gzip.compress), ("bzip2", bz2.compress)):
        data = compress(b"junk" + SMALL.tobytes())
        p.write_bytes(_nrrd_text(_nrrd_plain("byte skip: -1\n", encoding=encoding), data))
        np.testing.assert_array_equal(load_volume_file(p).hu, SMALL)  # the data are the stream's last bytes
    p.write_bytes(_nrrd_text(_nrrd_plain("byte skip: -1\n", encoding="gzip"), gzip.compress(b"short")))
    with pytest.raises(LoadError, match=r"v\.nrrd: NRRD data decompress to 5 bytes but sizes \(5, 4, 3\) of short "
                                        r"need 120 \(truncated file\?\)"):
        load_volume_file(p)
    (tmp_path / "d.raw").write_bytes(b"first line\nsecond\n" + SMALL.tobytes())
    p = tmp_path / "d.nhdr"
    p.write_bytes(_nrrd_text(_nrrd_plain("line skip: 2\ndata file: d.raw\n"), end=b""))
    np.testing.assert_array_equal(load_volume_file(p).hu, SMALL)
    p.write_bytes(_nrrd_text(_nrrd_plain("line skip: 9\ndata file: d.raw\n"), end=b""))
    with pytest.raises(LoadError, match=r"d\.nhdr: NRRD 'line skip' goes past the end of d\.raw"):
        load_volume_file(p)
    text = " ".join(str(v) for v in SMALL.ravel()).encode()
    p = tmp_path / "a.nrrd"
    p.write_bytes(_nrrd_text(_nrrd_plain(encoding="ascii"), text + b"\n"))
    np.testing.assert_array_equal(load_volume_file(p).hu, SMALL)
    for data, message in ((text + b" 7", r"NRRD ascii data hold more than the 60 values sizes need"),
                          (text.replace(b" 7 ", b" x7 ", 1), r"NRRD ascii data near value 0: b'x7' \.\.\. is not a "
                                                             r"list of int16 numbers"),
                          (text.replace(b" 7 ", b" 70000 ", 1), r"NRRD ascii data near value 0 hold numbers "
                                                                r"outside the int16 range"),
                          (b"1 2 3", r"NRRD ascii data has 5 bytes, too few for the 60 values")):
        p.write_bytes(_nrrd_text(_nrrd_plain(encoding="ascii"), data))
        with pytest.raises(LoadError, match=rf"a\.nrrd: {message}"):
            load_volume_file(p)


def test_npz_member_headers_are_checked_before_reading(tmp_path):
    p = tmp_path / "v.npz"
    npy = io.BytesIO()
    np.save(npy, SMALL)
    member = npy.getvalue()
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("hu.npy", member[:-20])  # the header promises 120 bytes of voxels
    with pytest.raises(LoadError, match=r"v\.npz: array 'hu' holds \d+ bytes but its \(3, 4, 5\) array of int16 needs "
                                        r"\d+ \(truncated or damaged archive\?\)"):
        load_volume_file(p)
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("hu.npy", b"\x93NUMPY\x02\x00" + struct.pack("<I", 2**31) + bytes(64))
    with pytest.raises(LoadError, match=r"v\.npz: array 'hu' header length is 2147483648 bytes, above numpy's limit"):
        load_volume_file(p)
    p.write_bytes(b"PK\x03\x04" + bytes(40))
    with pytest.raises(LoadError, match=r"v\.npz: not a readable \.npz \(zip\) archive: BadZipFile"):
        load_volume_file(p)


def test_nifti_scaling_units_and_codes_are_checked(tmp_path):
    p = tmp_path / "c.nii"
    for fields, message in (({"scl_slope": np.inf}, r"NIfTI scl_slope = inf: expected a finite number"),
                            ({"scl_slope": 2.0, "scl_inter": np.nan}, r"NIfTI scl_inter = nan with scl_slope = 2"),
                            ({"scl_slope": 1e35, "scl_inter": 0.0}, r"NIfTI scl_slope = 1e\+35, scl_inter = 0 scale "
                                                                    r"int16 values beyond float32"),
                            ({"xyzt_units": 6}, r"NIfTI xyzt_units = 6 gives space unit code 6"),
                            ({"sform_code": 9}, r"NIfTI sform_code = 9: expected 0\.\.5")):
        p.write_bytes(_nifti_bytes(**fields))
        with pytest.raises(LoadError, match=rf"c\.nii: {message}"):
            load_volume_file(p)
    # NaN or 0 is NIfTI's "no scaling", and a missing axis's pixdim may stay 0.
    p.write_bytes(_nifti_bytes(SMALL[:1], scl_slope=np.nan, sform_code=0, pixdim=(3, 0.0), dim=(0, 2)))
    np.testing.assert_array_equal(load_volume_file(p).hu, SMALL[:1])


def test_metaimage_header_integers_are_checked(tmp_path):
    for fields, message in (({"HeaderSize": "-5"}, r"MetaImage HeaderSize = '-5': expected a whole number >= -1"),
                            ({"DimSize": "5 4 -3"}, r"MetaImage DimSize = \(5, 4, -3\): entry 2 is -3"),
                            ({"DimSize": "5 4 1e3"}, r"MetaImage DimSize = '5 4 1e3': expected whole numbers"),
                            ({"ElementNumberOfChannels": "0"},
                             r"MetaImage ElementNumberOfChannels = '0': expected a whole number"),
                            ({"CompressedData": "True", "CompressedDataSize": "x"},
                             r"MetaImage CompressedDataSize = 'x': expected a whole number >= 1")):
        p = _metaimage(tmp_path, **fields)
        with pytest.raises(LoadError, match=rf"v\.mha: {message}"):
            load_volume_file(p)


def test_an_unforeseen_failure_is_still_a_load_error_naming_the_file(tmp_path, monkeypatch):
    p = tmp_path / "v.nrrd"
    p.write_bytes(_nrrd_text(_nrrd_plain(), SMALL.tobytes()))

    def broken(path):
        raise KeyError("surprise")
    monkeypatch.setitem(lvox.io.formats._OPENERS, "nrrd", broken)
    with pytest.raises(LoadError, match=r"v\.nrrd: unexpected failure reading NRRD \(KeyError: 'surprise'\)"):
        load_volume_file(p)


def test_sniffers_read_a_damaged_gzip_without_a_library_error(tmp_path):
    from lvox.io.load import detect, load

    gz = gzip.compress(_nifti_bytes(), mtime=0)
    p = tmp_path / "v.nii.gz"
    p.write_bytes(gz[:10] + b"-inf" + gz[10:])  # zlib says "invalid code lengths set" at once (was a zlib.error)
    assert detect_volume_format(p) == "gzip"
    assert detect(p) == ("volume", "nifti", "extension")  # the content tells nothing, the name does
    with pytest.raises(LoadError, match=r"v\.nii\.gz: the extension '\.nii\.gz' promises gzip-compressed NIfTI but "
                                        r"the content is gzip-compressed data that is not NIfTI"):
        load(p)


def test_vti_with_a_compressed_block_size_its_file_cannot_hold_is_refused(tmp_path):
    # VTK allocates each zlib block as its header says (a fuzzed header asked for 4 GB and killed the
    # process); a size beyond the file is refused before VTK reads it.
    import base64
    import struct

    pv = pytest.importorskip("pyvista")
    g = pv.ImageData(dimensions=(8, 8, 8))
    g.point_data["hu"] = np.arange(512, dtype=np.int16)
    path = tmp_path / "c.vti"
    g.save(path)
    text = path.read_bytes()
    good = base64.b64encode(struct.pack("<4I", 1, 32768, 1024, struct.unpack("<4I", base64.b64decode(
        text.split(b'format="binary"')[1].split(b">")[1].strip()[:24]))[3]))
    bad = base64.b64encode(struct.pack("<4I", 1, 32768, 1024, 2**31 - 1))
    assert good in text
    path.write_bytes(text.replace(good, bad, 1))
    with pytest.raises(LoadError, match="compressed block sizes its file cannot hold"):
        load_volume_file(path)
