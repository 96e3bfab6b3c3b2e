"""DICOM loading: geometry in patient LPS, values in HU, the checks that refuse broken series,
compressed transfer syntaxes, memory guard, and the real head CT in ../shared/data."""

from __future__ import annotations

import atexit
import hashlib
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

pydicom = pytest.importorskip("pydicom")

from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402
from pydicom.data import get_testdata_file  # noqa: E402

from datasets_synthetic import write_ct_series, write_enhanced_ct  # noqa: E402
from lvox.errors import LoadError, LvoxError, LvoxWarning  # noqa: E402
from lvox.io import dicom  # noqa: E402
from lvox.io.dicom import list_series, load_dicom  # noqa: E402
from lvox.io.memory import downsample_blocks  # noqa: E402

REAL = Path(__file__).resolve().parents[2] / "../shared/data/vhf_head_ct"
PATIENT_PLACEHOLDERS = ("Synthetic", "Phantom", "LVOX-SYNTHETIC", "19000101", "Eve", "000-000-001")


def _phantom(shape=(6, 5, 7), seed=1):
    """Random HU in the CT range, int16, (nz, ny, nx)."""
    return np.random.default_rng(seed).integers(-1024, 3000, size=shape).astype(np.int16)


def _rotation(seed=3):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _testfile(name):
    path = get_testdata_file(name, download=False)
    if path is None:
        pytest.skip(f"pydicom test file {name} is not bundled with this pydicom (it would need a download)")
    return path


# ---------------------------------------------------------------------------------------------
# Round trips and geometry


def test_axis_aligned_round_trip_is_exact(tmp_path):
    hu = _phantom()
    write_ct_series(tmp_path, hu, spacing=(0.7, 0.8, 2.5), origin=(-10, 20, 30))
    v = load_dicom(tmp_path)
    assert v.hu.dtype == np.int16 and np.array_equal(v.hu, hu)
    assert v.dims == (7, 5, 6)
    expected = np.diag([0.7, 0.8, 2.5, 1.0])
    expected[:3, 3] = [-10, 20, 30]
    np.testing.assert_allclose(v.world_from_voxel, expected, atol=1e-9)
    meta = v.metadata
    assert meta["modality"] == "CT" and meta["dims"] == (7, 5, 6) and meta["files"] == 6
    np.testing.assert_allclose(meta["spacing"], (0.7, 0.8, 2.5))
    assert meta["transfer_syntax"] == "Explicit VR Little Endian"
    assert (meta["window_center"], meta["window_width"]) == (40.0, 400.0)
    assert meta["series_description"] == "synthetic" and meta["series_uid"] and meta["warnings"] == []


def test_no_patient_information_in_metadata(tmp_path):
    write_ct_series(tmp_path, _phantom())
    text = repr(load_dicom(tmp_path).metadata)
    assert not [p for p in PATIENT_PLACEHOLDERS if p in text]
    assert not [k for k in load_dicom(tmp_path).metadata if "patient" in k.lower()]


def test_pixel_spacing_is_row_spacing_then_column_spacing(tmp_path):
    write_ct_series(tmp_path, _phantom((3, 4, 9)), spacing=(0.3, 0.9, 1.0))
    ds = pydicom.dcmread(sorted(tmp_path.iterdir())[0])
    assert [float(x) for x in ds.PixelSpacing] == [0.9, 0.3]  # [between rows, between columns]
    v = load_dicom(tmp_path)
    np.testing.assert_allclose(v.spacing, (0.3, 0.9, 1.0))  # x along a row steps by the column spacing


def test_oblique_series_maps_voxels_to_their_patient_positions(tmp_path):
    r = _rotation()
    hu = _phantom((5, 4, 6))
    files = write_ct_series(tmp_path, hu, spacing=(0.6, 0.9, 1.7), origin=(5, -7, 11), row_cos=r[:, 0],
                            col_cos=r[:, 1])
    v = load_dicom(tmp_path)
    assert np.array_equal(v.hu, hu)
    m = v.world_from_voxel
    np.testing.assert_allclose(m[:3, 0], r[:, 0] * 0.6, atol=1e-6)
    np.testing.assert_allclose(m[:3, 1], r[:, 1] * 0.9, atol=1e-6)
    np.testing.assert_allclose(m[:3, 2], np.cross(r[:, 0], r[:, 1]) * 1.7, atol=1e-5)
    for k, f in enumerate(files):  # every voxel (i, j, k) lands at IPP_k + i*row*dx + j*col*dy
        ipp = np.array([float(x) for x in pydicom.dcmread(f).ImagePositionPatient])
        for i, j in ((0, 0), (5, 0), (0, 3), (5, 3)):
            np.testing.assert_allclose(m @ [i, j, k, 1], [*(ipp + i * 0.6 * r[:, 0] + j * 0.9 * r[:, 1]), 1], atol=1e-5)


def test_gantry_tilted_series_keeps_the_sheared_slice_step(tmp_path):
    hu = _phantom((5, 4, 4))
    step = np.array([0.0, 0.35, 2.0])  # not along the normal (0, 0, 1)
    write_ct_series(tmp_path, hu, spacing=(0.5, 0.5, 2.0), slice_step=step, origin=(1, 2, 3))
    v = load_dicom(tmp_path)
    assert np.array_equal(v.hu, hu)
    np.testing.assert_allclose(v.world_from_voxel[:3, 2], step, atol=1e-6)
    np.testing.assert_allclose(v.world_from_voxel @ [2, 3, 4, 1], [1 + 1.0, 2 + 1.5 + 4 * 0.35, 3 + 8.0, 1], atol=1e-6)
    assert abs(np.linalg.det(v.world_from_voxel[:3, :3]) - 0.5 * 0.5 * 2.0) < 1e-6  # voxel volume: step along n


def test_slices_written_in_reverse_are_sorted_along_the_normal(tmp_path):
    hu = _phantom((5, 3, 4))
    write_ct_series(tmp_path, hu, slice_step=(0, 0, -2.0), origin=(0, 0, 50))
    v = load_dicom(tmp_path)
    assert np.array_equal(v.hu, hu[::-1])
    np.testing.assert_allclose(v.world_from_voxel[:3, 2], [0, 0, 2.0], atol=1e-9)
    np.testing.assert_allclose(v.world_from_voxel[:3, 3], [0, 0, 42.0], atol=1e-9)


def test_shuffled_names_and_instance_numbers_do_not_change_the_order(tmp_path):
    hu = _phantom((7, 3, 3))
    files = write_ct_series(tmp_path / "a", hu, shuffle_names=True, seed=5)
    assert [f.name for f in files] != sorted(f.name for f in files)
    v = load_dicom(tmp_path / "a")
    assert np.array_equal(v.hu, hu)
    shuffled = [files[i] for i in np.random.default_rng(2).permutation(len(files))]
    assert np.array_equal(load_dicom(shuffled).hu, hu)
    assert np.array_equal(load_dicom(files[::-1]).hu, hu)


def test_one_file_and_a_list_of_files(tmp_path):
    hu = _phantom((3, 4, 5))
    files = write_ct_series(tmp_path, hu, spacing=(1, 1, 3))
    one = load_dicom(files[1])
    assert one.dims == (5, 4, 1) and np.array_equal(one.hu[0], hu[1])
    np.testing.assert_allclose(one.spacing, (1, 1, 3))  # one slice: SliceThickness
    assert np.array_equal(load_dicom([str(f) for f in files]).hu, hu)


@pytest.mark.parametrize("syntax", ["implicit_le", "rle", "jpeg_ls", "jpeg2000"])
def test_lossless_transfer_syntaxes_round_trip(tmp_path, syntax):
    hu = _phantom((3, 32, 33))  # openjpeg's default 6 resolutions need >= 32 pixels
    write_ct_series(tmp_path, hu, transfer_syntax=syntax)
    v = load_dicom(tmp_path)
    assert np.array_equal(v.hu, hu)
    assert v.metadata["transfer_syntax"] == pydicom.uid.UID(
        __import__("datasets_synthetic").dicom_series.TRANSFER_SYNTAXES[syntax]).name


def test_rle_series_uses_ds_compress(tmp_path):
    files = write_ct_series(tmp_path, _phantom((2, 4, 4)), transfer_syntax="rle")
    ds = pydicom.dcmread(files[0])
    assert ds.file_meta.TransferSyntaxUID == pydicom.uid.RLELossless
    assert load_dicom(tmp_path).metadata["transfer_syntax"] == "RLE Lossless"


# ---------------------------------------------------------------------------------------------
# Values


def test_padding_value_and_range_become_air(tmp_path):
    hu = np.full((2, 4, 4), 100, np.int16)
    hu[:, 0, :] = -1024  # stored 0..: padding range 0..10
    hu[:, 1, :] = -1014  # stored 10: still padding
    hu[:, 2, :] = -1013  # stored 11: real air, kept
    write_ct_series(tmp_path, hu, signed=False, padding_value=0, padding_range_limit=10)
    v = load_dicom(tmp_path)
    assert (v.hu[:, :2] == -1000).all() and (v.hu[:, 2] == -1013).all() and (v.hu[:, 3] == 100).all()


def test_signed_padding_and_values_outside_the_field_of_view_become_air(tmp_path):
    hu = np.full((2, 4, 4), 0, np.int16)
    hu[:, 0, 0] = -2000 - 1024  # the padding value -2000 stored
    hu[:, 1, 1] = -1500 - 1024  # below -1024 HU without being the padding value: outside the circle
    hu[:, 2, 2] = -1024  # the lowest real CT value stays
    write_ct_series(tmp_path, hu, padding_value=-2000)
    v = load_dicom(tmp_path)
    assert v.hu[0, 0, 0] == -1000 and v.hu[0, 1, 1] == -1000 and v.hu[0, 2, 2] == -1024 and v.hu.min() >= -1024


def test_rescale_slope_gives_float32_and_storage_can_ask_for_int16(tmp_path):
    hu = (np.arange(2 * 3 * 4).reshape(2, 3, 4) * 2.5 - 100).astype(np.float32)
    write_ct_series(tmp_path, hu, slope=0.5, intercept=-100)
    v = load_dicom(tmp_path)
    assert v.hu.dtype == np.float32 and np.allclose(v.hu, hu)
    i16 = load_dicom(tmp_path, storage="int16")
    assert i16.hu.dtype == np.int16 and np.array_equal(i16.hu, np.rint(hu))
    assert load_dicom(tmp_path, storage="float32").hu.dtype == np.float32
    with pytest.raises(LoadError, match="storage"):
        load_dicom(tmp_path, storage="uint8")


def test_unsigned_values_beyond_int16_are_kept_in_float32(tmp_path):
    hu = np.zeros((2, 2, 2), np.int32)
    hu[0, 0, 0] = 40000
    write_ct_series(tmp_path, hu, signed=False, intercept=0, modality="MR")
    v = load_dicom(tmp_path)
    assert v.hu.dtype == np.float32 and v.hu[0, 0, 0] == 40000 and v.metadata["modality"] == "MR"


def test_per_slice_rescale_intercepts(tmp_path):
    hu = _phantom((2, 3, 3))
    write_ct_series(tmp_path / "a", hu[:1], intercept=-1024, origin=(0, 0, 0), series_uid="1.2.3.4")
    write_ct_series(tmp_path / "b", hu[1:], intercept=-1000, origin=(0, 0, 1), series_uid="1.2.3.4")
    assert np.array_equal(load_dicom(tmp_path).hu, hu)


# ---------------------------------------------------------------------------------------------
# Several series, non-image objects, non-DICOM files


def test_two_series_listed_default_picks_the_larger_ct(tmp_path):
    big = write_ct_series(tmp_path / "big", _phantom((6, 4, 4)), description="big", seed=1)
    small = write_ct_series(tmp_path / "small", _phantom((3, 4, 4), seed=2), description="small", seed=2)
    mr = write_ct_series(tmp_path / "mr", _phantom((9, 4, 4), seed=3), description="mr", modality="MR", seed=3)
    infos = list_series(tmp_path)
    assert [(s.description, s.modality, s.slices, s.is_image) for s in infos] == [
        ("big", "CT", 6, True), ("small", "CT", 3, True), ("mr", "MR", 9, True)]
    assert set(infos[0].files) == set(big) and (infos[0].rows, infos[0].columns) == (4, 4)
    with pytest.warns(LvoxWarning, match="3 image series found; loaded .*big.*series="):
        v = load_dicom(tmp_path)
    assert v.metadata["series_description"] == "big" and v.dims[2] == 6
    uid_small = pydicom.dcmread(small[0]).SeriesInstanceUID
    with warnings.catch_warnings():  # naming the series: no warning
        warnings.simplefilter("error")
        assert load_dicom(tmp_path, series=uid_small).metadata["series_description"] == "small"
        assert load_dicom(tmp_path, series=infos[2]).metadata["modality"] == "MR"
    with pytest.raises(LoadError) as e:
        load_dicom(tmp_path, series="1.2.3.999")
    for s in infos:
        assert s.uid in str(e.value)
    assert len(mr) == 9


def test_sr_and_a_non_dicom_dcm_file_are_skipped(tmp_path):
    hu = _phantom((3, 4, 4))
    write_ct_series(tmp_path, hu)
    shutil.copy(_testfile("test-SR.dcm"), tmp_path / "report.dcm")
    (tmp_path / "junk.dcm").write_bytes(b"this is not DICOM" * 20)
    (tmp_path / "README.txt").write_text("notes")
    with pytest.warns(LvoxWarning, match="junk.dcm"):
        infos = list_series(tmp_path)
    assert [(s.modality, s.is_image) for s in infos] == [("CT", True), ("SR", False)]
    with pytest.warns(LvoxWarning, match="skipped junk.dcm: not a DICOM file"):
        v = load_dicom(tmp_path)
    assert np.array_equal(v.hu, hu)
    assert any("SR" in n for n in v.metadata["notes"])
    assert "skipped 1 file that is not DICOM: README.txt" in v.metadata["notes"]  # named, not only counted


def test_a_cd_export_with_dicomdir_files():
    folder = Path(_testfile("dicomdirtests/DICOMDIR")).parent  # pydicom's small CD: 13 image series, DICOMDIRs
    with pytest.warns(LvoxWarning, match="13 image series found; loaded .* \\(CT, 5 slices"):
        v = load_dicom(folder)
    assert v.dims == (16, 16, 5)
    assert any("DICOMDIR" in n for n in v.metadata["notes"])
    assert not any("DICOMDIR" in w for w in v.metadata["warnings"])


def test_folders_without_images_are_refused_clearly(tmp_path):
    with pytest.raises(LoadError, match="no DICOM files found"):
        load_dicom(tmp_path)
    (tmp_path / "a.txt").write_text("x")
    with pytest.raises(LoadError, match="no DICOM files found"):
        load_dicom(tmp_path)
    shutil.copy(_testfile("test-SR.dcm"), tmp_path / "sr.dcm")
    with pytest.raises(LoadError, match="no image series found.*SR"):
        load_dicom(tmp_path)
    with pytest.raises(LoadError, match="no such file or folder"):
        load_dicom(tmp_path / "missing")
    with pytest.raises(LoadError, match="not a DICOM file"):
        load_dicom(tmp_path / "a.txt")  # a file named explicitly must be DICOM


# ---------------------------------------------------------------------------------------------
# Broken series


def test_a_missing_middle_slice_is_refused_naming_the_files(tmp_path):
    files = write_ct_series(tmp_path, _phantom((6, 3, 3)), spacing=(1, 1, 1.25))
    files[3].unlink()
    with pytest.raises(LoadError) as e:
        load_dicom(tmp_path)
    msg = str(e.value)
    assert "slice_0002.dcm -> slice_0004.dcm: 2.5 mm" in msg and "1.25 mm" in msg
    assert "missing" in msg and "invent anatomy" in msg


def test_slightly_uneven_spacing_is_resampled_with_a_warning(tmp_path):
    z = np.array([0.0, 1.0, 2.0, 3.2, 4.2, 5.2])
    hu = np.broadcast_to((10 * z).astype(np.int16)[:, None, None], (6, 2, 3)).copy()
    hu[:, :, :] += np.array([0, 100, 200], np.int16)
    write_ct_series(tmp_path, hu, positions=[(0, 0, zz) for zz in z])
    with pytest.warns(LvoxWarning, match=r"not uniform .*slice_0002.dcm -> slice_0003.dcm: 1.2 mm.*resampled"):
        v = load_dicom(tmp_path)
    assert v.dims == (3, 2, 6)
    np.testing.assert_allclose(v.world_from_voxel[:3, 2], [0, 0, 1.0])
    np.testing.assert_array_equal(v.hu[:, 0, 0], [0, 10, 20, 30, 40, 50])  # 10 HU/mm, linear in z
    np.testing.assert_array_equal(v.hu[:, 1, 2], [200, 210, 220, 230, 240, 250])
    assert v.metadata["warnings"] and "not uniform" in v.metadata["warnings"][0]


def test_rounding_jitter_in_positions_is_not_resampled(tmp_path):
    hu = _phantom((4, 2, 2))
    write_ct_series(tmp_path, hu, positions=[(0, 0, 0), (0, 0, 1.004), (0, 0, 2.0), (0, 0, 2.997)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = load_dicom(tmp_path)
    assert np.array_equal(v.hu, hu)
    np.testing.assert_allclose(v.world_from_voxel[:3, 2], [0, 0, 2.997 / 3])  # the average step


def test_a_localizer_in_the_series_is_dropped(tmp_path):
    hu = _phantom((4, 3, 3))
    files = write_ct_series(tmp_path / "axial", hu)
    uid = pydicom.dcmread(files[0]).SeriesInstanceUID
    scout = write_ct_series(tmp_path / "scout", _phantom((1, 3, 3), seed=9), series_uid=uid, row_cos=(1, 0, 0),
                            col_cos=(0, 0, -1))[0]
    ds = pydicom.dcmread(scout)
    ds.ImageType = ["ORIGINAL", "PRIMARY", "LOCALIZER"]
    ds.save_as(scout)
    with pytest.warns(LvoxWarning, match="dropped 1 localizer image.*scout/slice_0000.dcm"):
        v = load_dicom(tmp_path)
    assert np.array_equal(v.hu, hu)


def test_missing_orientation_is_assumed_axial_with_a_warning(tmp_path):
    files = write_ct_series(tmp_path, _phantom((2, 3, 3)), origin=(1, 2, 3))
    for f in files:
        ds = pydicom.dcmread(f)
        del ds.ImageOrientationPatient
        ds.save_as(f)
    with pytest.warns(LvoxWarning, match="no ImageOrientationPatient.*assumed axial"):
        v = load_dicom(tmp_path)
    np.testing.assert_allclose(v.world_from_voxel[:3, 3], [1, 2, 3])


def test_an_identical_duplicate_is_dropped_and_a_different_one_refused(tmp_path):
    hu = _phantom((4, 3, 3))
    files = write_ct_series(tmp_path / "s", hu)
    shutil.copy(files[2], tmp_path / "s" / "copy_of_2.dcm")
    with pytest.warns(LvoxWarning, match="dropped 1 duplicated slice"):
        v = load_dicom(tmp_path / "s")
    assert np.array_equal(v.hu, hu)
    other = hu.copy()
    other[2] += 1
    write_ct_series(tmp_path / "s" / "other", other, series_uid=pydicom.dcmread(files[0]).SeriesInstanceUID)
    with pytest.raises(LoadError, match="same position.*different pixel data"):
        load_dicom(tmp_path / "s")


def test_inconsistent_orientation_or_pixel_size_is_refused(tmp_path):
    hu = _phantom((2, 3, 3))
    write_ct_series(tmp_path / "o" / "a", hu[:1], series_uid="1.2.3.5")
    write_ct_series(tmp_path / "o" / "b", hu[1:], series_uid="1.2.3.5", origin=(0, 0, 1), row_cos=(0, 1, 0),
                    col_cos=(1, 0, 0))
    with pytest.raises(LoadError, match="differ in orientation.*slice_0000.dcm"):
        load_dicom(tmp_path / "o")
    write_ct_series(tmp_path / "p" / "a", hu[:1], series_uid="1.2.3.6")
    write_ct_series(tmp_path / "p" / "b", hu[1:], series_uid="1.2.3.6", origin=(0, 0, 1), spacing=(0.5, 0.5, 1))
    with pytest.raises(LoadError, match="differ in pixel size.*b/slice_0000.dcm"):
        load_dicom(tmp_path / "p")
    write_ct_series(tmp_path / "m" / "a", hu[:1], series_uid="1.2.3.7")
    write_ct_series(tmp_path / "m" / "b", hu[1:], series_uid="1.2.3.7", origin=(0, 0, 1), modality="MR")
    with pytest.raises(LoadError, match="mixes modalities"):
        load_dicom(tmp_path / "m")


def test_truncated_files_are_reported_by_name(tmp_path):
    with pytest.raises(LoadError, match="MR_truncated.dcm.*truncated"):
        load_dicom(_testfile("MR_truncated.dcm"))
    files = write_ct_series(tmp_path, _phantom((3, 8, 8)))
    data = files[1].read_bytes()
    files[1].write_bytes(data[: len(data) - 40])
    with pytest.raises(LoadError, match="slice_0001.dcm.*truncated"):
        load_dicom(tmp_path)


def test_input_files_are_never_modified(tmp_path):
    files = write_ct_series(tmp_path, _phantom((3, 4, 4)), transfer_syntax="rle")
    before = {f: (f.stat().st_mtime_ns, hashlib.sha256(f.read_bytes()).hexdigest()) for f in files}
    load_dicom(tmp_path, downsample=2)
    list_series(tmp_path)
    assert before == {f: (f.stat().st_mtime_ns, hashlib.sha256(f.read_bytes()).hexdigest()) for f in files}


# ---------------------------------------------------------------------------------------------
# Multi-frame and pydicom's own test files


@pytest.mark.parametrize("per_frame_rescale", [False, True])
def test_enhanced_ct_multiframe(tmp_path, per_frame_rescale):
    hu = _phantom((5, 4, 6))
    r = _rotation(7)
    path = write_enhanced_ct(tmp_path / "e.dcm", hu, spacing=(0.5, 0.75, 1.5), origin=(3, 2, 1), row_cos=r[:, 0],
                             col_cos=r[:, 1], per_frame_rescale=per_frame_rescale, shuffle_frames=True)
    assert pydicom.dcmread(path).SOPClassUID == "1.2.840.10008.5.1.4.1.1.2.1"
    v = load_dicom(path)
    assert np.array_equal(v.hu, hu)
    classic = write_ct_series(tmp_path / "c", hu, spacing=(0.5, 0.75, 1.5), origin=(3, 2, 1), row_cos=r[:, 0],
                              col_cos=r[:, 1])
    np.testing.assert_allclose(v.world_from_voxel, load_dicom(classic).world_from_voxel, atol=1e-6)
    assert list_series(tmp_path / "e.dcm")[0].slices == 5


def test_enhanced_ct_rle_multiframe(tmp_path):
    hu = _phantom((4, 3, 5))
    v = load_dicom(write_enhanced_ct(tmp_path / "e.dcm", hu, transfer_syntax="rle"))
    assert np.array_equal(v.hu, hu)


def test_multiframe_with_grid_frame_offsets():
    path = _testfile("rtdose.dcm")  # 15 frames placed by GridFrameOffsetVector
    ds = pydicom.dcmread(path)
    v = load_dicom(path)
    assert v.dims == (10, 10, 15) and v.metadata["modality"] == "RTDOSE"
    np.testing.assert_allclose(v.spacing, (10, 10, 5))
    np.testing.assert_allclose(v.world_from_voxel[:3, 3], [float(x) for x in ds.ImagePositionPatient])
    assert np.array_equal(v.hu, ds.pixel_array.astype(np.float32))
    assert np.array_equal(load_dicom(_testfile("rtdose_rle.dcm")).hu, v.hu)


def test_bundled_enhanced_ct_file_if_present():
    path = get_testdata_file("eCT_Supplemental.dcm", download=False)
    if path is None:
        pytest.skip("pydicom does not bundle eCT_Supplemental.dcm (download only); synthetic enhanced CT is tested")
    v = load_dicom(path)
    assert v.metadata["modality"] == "CT" and v.dims[2] == int(pydicom.dcmread(path).NumberOfFrames)


@pytest.mark.parametrize("compressed",
                         ["MR_small_RLE.dcm", "MR_small_jpeg_ls_lossless.dcm", "MR_small_jp2klossless.dcm"])
def test_compressed_test_files_decode_to_the_uncompressed_values(compressed):
    reference = load_dicom(_testfile("MR_small.dcm"))
    v = load_dicom(_testfile(compressed))
    assert np.array_equal(v.hu, reference.hu) and v.dims == (64, 64, 1)
    np.testing.assert_allclose(v.world_from_voxel, reference.world_from_voxel)


def test_jpeg2000_ct_with_padding():
    path = _testfile("693_J2KI.dcm")
    stored = pydicom.dcmread(path).pixel_array
    v = load_dicom(path)
    assert v.metadata["transfer_syntax"] == "JPEG 2000 Image Compression" and v.dims == (512, 512, 1)
    assert (v.hu[0][stored == -2000] == -1000).all() and v.hu.min() >= -1024
    inside = stored >= 0  # stored < 0 is below -1024 HU: outside the reconstruction circle
    assert np.array_equal(v.hu[0][inside], stored[inside].astype(np.int32) - 1024)


@pytest.mark.parametrize("name", ["JPEG2000.dcm", "JPGExtended.dcm", "JPEGLSNearLossless_16.dcm"])
def test_files_without_patient_geometry_load_as_an_axis_aligned_stack(name):
    path = _testfile(name)
    with pytest.warns(LvoxWarning) as record:
        v = load_dicom(path)
    assert any("no ImagePositionPatient" in str(w.message) for w in record)
    stored = pydicom.dcmread(path).pixel_array
    assert v.hu.shape == (1, *stored.shape[-2:])


def test_jpeg_lossless_decodes_and_colour_images_are_refused():
    path = _testfile("SC_rgb_jpeg_gdcm.dcm")  # the bundled JPEG Lossless SV1 file (an RGB screenshot)
    ds = pydicom.dcmread(path)
    decoder = dicom._decoder_for(ds.file_meta.TransferSyntaxUID, "SC_rgb_jpeg_gdcm.dcm")
    arr, _ = decoder.as_array(ds)
    assert np.array_equal(arr, ds.pixel_array) and arr.shape == (100, 100, 3)
    with pytest.raises(LoadError, match="SC_rgb_jpeg_gdcm.dcm.*colour image"):
        load_dicom(path)
    for optional in ("JPEGLosslessP14SV1_1s_1f_8b.dcm", "emri_small_jpeg_2k_lossless.dcm"):
        found = get_testdata_file(optional, download=False)
        if found is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", LvoxWarning)
                assert load_dicom(found).hu.size > 0


def test_an_undecodable_syntax_names_the_file_syntax_and_package(tmp_path, monkeypatch):
    from pydicom.pixels.decoders.base import Decoder

    write_ct_series(tmp_path, _phantom((2, 4, 4)), transfer_syntax="rle")
    monkeypatch.setattr(Decoder, "is_available", property(lambda self: self.is_native))
    with pytest.raises(LoadError, match=r"slice_0000.dcm: cannot decode transfer syntax RLE Lossless .*pylibjpeg-rle"):
        load_dicom(tmp_path)


def test_a_syntax_pydicom_cannot_decode_at_all(tmp_path):
    from pydicom.encaps import encapsulate

    f = write_ct_series(tmp_path, _phantom((1, 4, 4)))[0]
    ds = pydicom.dcmread(f)
    ds.file_meta.TransferSyntaxUID = pydicom.uid.MPEG2MPML
    ds.PixelData = encapsulate([b"\x00\x00\x01\xb3" + bytes(60)])
    ds["PixelData"].VR = "OB"
    ds.save_as(tmp_path / "video.dcm", enforce_file_format=True)
    f.unlink()
    with pytest.raises(LoadError, match=r"video.dcm: cannot decode transfer syntax MPEG2 .*no decoder"):
        load_dicom(tmp_path)


# ---------------------------------------------------------------------------------------------
# Memory and downsampling


def test_memory_guard_refuses_with_a_proposed_factor(tmp_path):
    write_ct_series(tmp_path, _phantom((8, 16, 16)))
    with pytest.raises(LoadError, match=r"above the limit of .*downsample=2 would need") as e:
        load_dicom(tmp_path, memory_limit=1500)
    assert str(tmp_path) in str(e.value)
    assert load_dicom(tmp_path, memory_limit=1500, downsample=2).dims == (8, 8, 4)


def test_downsample_halves_dims_doubles_spacing_and_averages_blocks(tmp_path):
    hu = _phantom((6, 8, 10))
    r = _rotation(11)
    write_ct_series(tmp_path, hu, spacing=(0.5, 0.6, 1.5), origin=(1, 2, 3), row_cos=r[:, 0], col_cos=r[:, 1])
    full = load_dicom(tmp_path)
    half = load_dicom(tmp_path, downsample=2)
    assert half.dims == (5, 4, 3) and half.hu.dtype == np.float32
    np.testing.assert_allclose(half.spacing, 2 * full.spacing)
    np.testing.assert_allclose(half.hu, downsample_blocks(full.hu, 2)[0], rtol=1e-6)
    first_block_centre = full.world_from_voxel @ [0.5, 0.5, 0.5, 1]
    np.testing.assert_allclose(half.world_from_voxel @ [0, 0, 0, 1], first_block_centre, atol=1e-9)
    assert half.metadata["dims"] == (5, 4, 3)
    np.testing.assert_allclose(half.metadata["spacing"], 2 * full.spacing)
    odd = load_dicom(tmp_path, downsample=4, storage="int16")
    assert odd.dims == (3, 2, 2) and odd.hu.dtype == np.int16
    with pytest.raises(LoadError, match="downsample"):
        load_dicom(tmp_path, downsample=0)


# ---------------------------------------------------------------------------------------------
# The real series


@pytest.fixture(scope="module")
def real_files():
    if not REAL.is_dir():
        pytest.skip(f"the real DICOM series is not here: {REAL.resolve()} (see ../shared/data/README)")
    files = sorted(REAL.glob("*.dcm"))
    if len(files) != 234:
        pytest.skip(f"expected 234 files in {REAL}, found {len(files)}")
    return files


@pytest.fixture(scope="module")
def real_volume(real_files):
    return load_dicom(REAL)


def test_real_series_geometry_and_values(real_files, real_volume):
    v = real_volume
    ds = pydicom.dcmread(real_files[0], stop_before_pixels=True)
    row_spacing, col_spacing = (float(x) for x in ds.PixelSpacing)
    assert v.dims == (512, 512, 234) and v.hu.dtype == np.int16
    np.testing.assert_allclose(v.spacing, (col_spacing, row_spacing, 1.0), atol=1e-6)
    z = sorted(float(pydicom.dcmread(f, stop_before_pixels=True).ImagePositionPatient[2]) for f in real_files)
    np.testing.assert_allclose(v.world_from_voxel[:3, 3], [*[float(x) for x in ds.ImagePositionPatient][:2], z[0]])
    assert -1024 <= v.hu.min() <= -1000 and 3000 <= v.hu.max() <= 3071
    assert v.metadata["files"] == 234 and v.metadata["warnings"] == []
    assert "Eve" not in repr(v.metadata)
    first = pydicom.dcmread(min(real_files, key=lambda f: float(
        pydicom.dcmread(f, stop_before_pixels=True).ImagePositionPatient[2])))
    assert np.array_equal(v.hu[0], first.pixel_array.astype(np.int32) * int(first.RescaleSlope)
                          + int(first.RescaleIntercept))


def test_real_series_order_does_not_depend_on_the_file_list(real_files, real_volume):
    shuffled = [real_files[i] for i in np.random.default_rng(0).permutation(len(real_files))]
    for files in (real_files[::-1], shuffled):
        v = load_dicom(files)
        assert np.array_equal(v.hu, real_volume.hu)
        np.testing.assert_array_equal(v.world_from_voxel, real_volume.world_from_voxel)


def test_real_series_missing_slice_is_detected(real_files):
    by_z = sorted(real_files, key=lambda f: float(pydicom.dcmread(f, stop_before_pixels=True).ImagePositionPatient[2]))
    gone = by_z[117]
    with pytest.raises(LoadError) as e:
        load_dicom([f for f in real_files if f != gone])
    assert f"{by_z[116].name} -> {by_z[118].name}: 2 mm" in str(e.value)


# ---------------------------------------------------------------------------------------------
# Fuzz: corrupt bytes give lvox errors (or a volume), never a raw exception


_FUZZ_DIR = Path(tempfile.mkdtemp(prefix="lvox-dicom-fuzz-"))  # @given tests cannot take tmp_path
atexit.register(shutil.rmtree, _FUZZ_DIR, ignore_errors=True)
_FUZZ_SOURCES = [
    write_ct_series(_FUZZ_DIR / "native", _phantom((1, 6, 5)), padding_value=-2000)[0].read_bytes(),
    write_ct_series(_FUZZ_DIR / "rle", _phantom((1, 6, 5)), transfer_syntax="rle")[0].read_bytes(),
    write_enhanced_ct(_FUZZ_DIR / "enhanced.dcm", _phantom((3, 4, 5)), per_frame_rescale=True).read_bytes(),
]


@settings(max_examples=400, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(source=st.sampled_from(range(len(_FUZZ_SOURCES))),
       edits=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255)), min_size=1, max_size=6),
       cut=st.one_of(st.none(), st.floats(0, 1)))
def test_fuzzed_files_raise_only_lvox_errors(source, edits, cut):
    data = bytearray(_FUZZ_SOURCES[source])
    for where, value in edits:
        data[int(where * len(data))] = value
    if cut is not None:
        data = data[: int(cut * len(data))]
    path = _FUZZ_DIR / "fuzz.dcm"
    path.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            v = load_dicom(path, memory_limit=2**26)
        except LvoxError as e:
            assert "unexpected failure" not in str(e)  # the safety net caught something no check foresaw
            return
    assert v.hu.ndim == 3 and np.isfinite(v.world_from_voxel).all()
