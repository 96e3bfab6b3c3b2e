"""Raw volumes: every dtype, byte order and axis order; slice folders; size diagnostics; sidecars;
the memory guard and downsampling; NaN and outside-of-field values; the real Stanford bunny; the
fuzzing pass' findings (issue 15: note files and FIFOs in slice folders, unbounded spacing, errors
naming no file, huge dims); a fuzz test that only lvox errors, each naming a file, come out of
malformed specs and files."""

from __future__ import annotations

import json
import os
import re
import tempfile
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, HealthCheck, settings, strategies as st

from lvox.errors import LoadError, LvoxError, LvoxWarning
import lvox.io.raw
from lvox.io.raw import (candidate_dims, find_slices, load_raw, load_raw_folder, RAW_DTYPES, read_sidecar,
                         save_sidecar, sidecar_path, slice_files)

BUNNY_DIR = Path(__file__).parents[2] / "../shared/data/stanford_bunny_ct_half"
BUNNY = BUNNY_DIR / "bunny_256x256x180_int16be.raw"
BUNNY_SPEC = dict(dims=(256, 256, 180), dtype="int16", endian="big", spacing=(0.675782, 0.675782, 1.0),
                  intercept=-1024, outside_value=-2000)


def write_raw(path: Path, hu_zyx: np.ndarray, dtype: str, endian: str = "little", order: str = "x_fastest",
              header: bytes = b"") -> Path:
    """Writes a (nz, ny, nx) array as a raw file in the given layout."""
    np_dtype = np.dtype(("<" if endian == "little" else ">") + RAW_DTYPES[dtype])
    data = hu_zyx if order == "x_fastest" else hu_zyx.transpose(2, 1, 0)  # z fastest: file shape (nx, ny, nz)
    path.write_bytes(header + np.ascontiguousarray(data).astype(np_dtype).tobytes())
    return path


def sample(dtype: str, shape=(3, 4, 5)) -> np.ndarray:
    """Distinct values in each dtype's range (so a wrong axis order or byte order shows)."""
    n = int(np.prod(shape))
    values = np.arange(n, dtype=np.float64)
    if dtype == "int8":
        values = values * 2 - 60
    elif dtype.startswith("int"):
        values = values * 3 - 20
    if dtype in ("float32", "float64"):
        values = values * 0.5 - 7.25
    if dtype in ("uint16", "int16"):
        values = values * 97
    return values.reshape(shape)


# ------------------------------------------------------------------------------ layouts


@pytest.mark.parametrize("order", ["x_fastest", "z_fastest"])
@pytest.mark.parametrize("endian", ["little", "big"])
@pytest.mark.parametrize("dtype", list(RAW_DTYPES))
def test_every_dtype_endianness_and_order(tmp_path, dtype, endian, order):
    expected = sample(dtype)
    path = write_raw(tmp_path / "v.raw", expected, dtype, endian, order)
    v = load_raw(path, dims=(5, 4, 3), dtype=dtype, endian=endian, order=order)
    assert v.dims == (5, 4, 3)
    assert v.hu.dtype == (np.float32 if dtype.startswith("float") else np.int16)
    np.testing.assert_array_equal(v.hu, expected.astype(v.hu.dtype))
    assert v.metadata["format"] == "raw" and v.metadata["order"] == order and v.metadata["endian"] == endian


def test_slope_and_intercept_map_to_hu(tmp_path):
    stored = np.arange(24, dtype=np.float64).reshape(2, 3, 4)
    path = write_raw(tmp_path / "v.raw", stored, "uint16")
    v = load_raw(path, dims=(4, 3, 2), dtype="uint16", slope=2, intercept=-1024)
    assert v.hu.dtype == np.int16  # integers to integers stay exact
    np.testing.assert_array_equal(v.hu, stored * 2 - 1024)
    v = load_raw(path, dims=(4, 3, 2), dtype="uint16", slope=0.5, intercept=-1000.25)
    assert v.hu.dtype == np.float32
    np.testing.assert_allclose(v.hu, stored * 0.5 - 1000.25)


def test_values_beyond_int16_become_float32_or_are_clipped_on_request(tmp_path):
    stored = np.array([0, 1000, 60000, 65535] * 2, np.float64).reshape(2, 2, 2)
    path = write_raw(tmp_path / "v.raw", stored, "uint16")
    v = load_raw(path, dims=(2, 2, 2), dtype="uint16")
    assert v.hu.dtype == np.float32
    np.testing.assert_array_equal(v.hu, stored)
    clipped = load_raw(path, dims=(2, 2, 2), dtype="uint16", storage="int16")
    assert clipped.hu.dtype == np.int16 and int(clipped.hu.max()) == 32767
    assert load_raw(path, dims=(2, 2, 2), dtype="uint16", storage="float32").hu.dtype == np.float32


def test_header_offset_is_skipped(tmp_path):
    expected = sample("int16", (2, 2, 2))
    path = write_raw(tmp_path / "v.raw", expected, "int16", header=b"H" * 512)
    np.testing.assert_array_equal(load_raw(path, dims=(2, 2, 2), offset=512).hu, expected)


def test_spacing_and_origin_place_the_volume(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 3, 4)), "uint8")
    v = load_raw(path, dims=(4, 3, 2), dtype="uint8", spacing=(0.5, 0.5, 2.0), origin=(10, 20, 30))
    assert v.spacing.tolist() == [0.5, 0.5, 2.0]
    assert v.world_from_voxel[:3, 3].tolist() == [10.0, 20.0, 30.0]


# ------------------------------------------------------------------------------ slice folders


def test_slice_folder_sorts_names_numerically(tmp_path):
    folder = tmp_path / "slices"
    folder.mkdir()
    for z in (1, 2, 10, 11, 3):  # lexical order would be 1, 10, 11, 2, 3
        (folder / str(z)).write_bytes(np.full((2, 3), z, ">u2").tobytes())
    (folder / ".DS_Store").write_bytes(b"junk")
    (folder / "README.txt").write_text("notes")
    assert [p.name for p in slice_files(folder)] == ["1", "2", "3", "10", "11"]
    v = load_raw_folder(folder, dims=(3, 2), dtype="uint16", endian="big")
    assert v.dims == (3, 2, 5)
    assert v.hu[:, 0, 0].tolist() == [1, 2, 3, 10, 11]
    assert v.metadata["files"] == 5
    # A folder given to load_raw is read the same way, and dims may include nz.
    np.testing.assert_array_equal(load_raw(folder, dims=(3, 2, 5), dtype="uint16", endian="big").hu, v.hu)


def test_slice_folder_with_prefixed_names_and_sidecar(tmp_path):
    folder = tmp_path / "scan"
    folder.mkdir()
    for z in (9, 10, 100):
        (folder / f"slice{z}.raw").write_bytes(np.full((2, 2), z, "<i2").tobytes())
    save_sidecar(folder, dims=[2, 2], spacing=[0.5, 0.5, 2.0], intercept=-1024)
    assert sidecar_path(folder) == tmp_path / "scan.json"
    v = load_raw_folder(folder)
    assert v.hu[:, 1, 1].tolist() == [9 - 1024, 10 - 1024, 100 - 1024]
    assert v.spacing.tolist() == [0.5, 0.5, 2.0]


def test_slice_folder_errors(tmp_path):
    folder = tmp_path / "s"
    folder.mkdir()
    with pytest.raises(LoadError, match="no slice files"):
        load_raw_folder(folder, dims=(2, 2))
    for z in range(3):
        (folder / str(z)).write_bytes(bytes(8))
    (folder / "7").write_bytes(bytes(10))
    with pytest.raises(LoadError) as info:
        load_raw_folder(folder, dims=(2, 2))
    message = str(info.value)
    assert message.startswith(str(folder / "7")) and "10 bytes" in message and "needs 8" in message
    (folder / "7").write_bytes(bytes(8))
    with pytest.raises(LoadError, match=r"nz=5 but the folder holds 4 slice files"):
        load_raw_folder(folder, dims=(2, 2, 5))
    with pytest.raises(LoadError, match="x_fastest"):
        load_raw_folder(folder, dims=(2, 2), order="z_fastest")
    with pytest.raises(LoadError) as info:
        load_raw_folder(folder)
    assert "dims=(nx, ny)" in str(info.value) and "2x2 as 16-bit" in str(info.value)
    with pytest.raises(LoadError, match="no such slice folder"):
        load_raw_folder(tmp_path / "missing", dims=(2, 2))


# ------------------------------------------------------------------------------ size diagnostics


def test_wrong_size_states_both_byte_counts_and_fitting_dims(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((5, 4, 3)), "int16")  # 120 bytes
    with pytest.raises(LoadError) as info:
        load_raw(path, dims=(3, 4, 4))
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert "file has 120 bytes" in message and "need 96" in message
    assert "dims (3, 4, 5) would fit" in message


def test_wrong_size_suggests_a_header_offset_that_fits_exactly(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((4, 16, 16)), "int16", header=bytes(1024))
    with pytest.raises(LoadError) as info:
        load_raw(path, dims=(16, 16, 4))
    assert "offset=1024" in str(info.value)
    assert load_raw(path, dims=(16, 16, 4), offset=1024).dims == (16, 16, 4)
    # 17 extra bytes is no whole slice, and no header is suggested for a file too short.
    path.write_bytes(bytes(16 * 16 * 4 * 2 - 2))
    with pytest.raises(LoadError) as info:
        load_raw(path, dims=(16, 16, 4))
    assert "offset=" not in str(info.value)


def test_wrong_size_lists_other_plausible_dims(tmp_path):
    path = tmp_path / "v.raw"
    path.write_bytes(bytes(64 * 64 * 64 * 2))
    with pytest.raises(LoadError) as info:
        load_raw(path, dims=(100, 100, 1))
    assert "64x64x64" in str(info.value)


def test_missing_dims_and_sidecar_says_how_and_lists_candidates(tmp_path):
    path = tmp_path / "scan.raw"
    with open(path, "wb") as f:  # sparse: the size is all that matters
        f.truncate(256 * 256 * 180 * 2)
    with pytest.raises(LoadError) as info:
        load_raw(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert "dims=(nx, ny, nz)" in message and "scan.raw.json" in message and "save_sidecar" in message
    assert "256x256x180" in message and "int16" in message
    with pytest.raises(LoadError) as info:
        load_raw(path, dtype="uint8")
    assert "256x256x360" in str(info.value) and "as uint8" in str(info.value) and "int16" not in str(info.value)


def test_candidate_dims():
    assert candidate_dims(256 * 256 * 180 * 2, 2)[0] == (256, 256, 180)
    assert candidate_dims(128 ** 3 * 4, 4)[0] == (128, 128, 128)
    assert candidate_dims(512 * 512 * 300, 1)[0] == (512, 512, 300)
    assert candidate_dims(11, 2) == [] and candidate_dims(0, 2) == []
    for dims in candidate_dims(512 * 512 * 64 * 2, 2, limit=10):
        assert int(np.prod(dims)) * 2 == 512 * 512 * 64 * 2


def test_bad_spec_values_are_named(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((1, 1, 2)), "int16")
    for kwargs, needle in [
        (dict(dims=(2, 1)), "dims"), (dict(dims=(2, 0, 1)), "dims[1]"), (dict(dims=(1, 1, 2), dtype="int12"), "dtype"),
        (dict(dims=(1, 1, 2), endian="native"), "endian"), (dict(dims=(1, 1, 2), order="y_fastest"), "order"),
        (dict(dims=(1, 1, 2), offset=-1), "offset"), (dict(dims=(1, 1, 2), spacing=(1, 0, 1)), "spacing[1]"),
        (dict(dims=(1, 1, 2), slope=0), "slope"), (dict(dims=(1, 1, 2), intercept=float("nan")), "intercept"),
        (dict(dims=(1, 1, 2), downsample=0), "downsample"), (dict(dims=(1, 1, 2), storage="int8"), "storage"),
    ]:
        with pytest.raises(LoadError) as info:
            load_raw(path, **kwargs)
        assert needle in str(info.value), (kwargs, str(info.value))
    with pytest.raises(LoadError, match="no such raw volume file"):
        load_raw(tmp_path / "missing.raw", dims=(1, 1, 1))


# ------------------------------------------------------------------------------ sidecars


def test_sidecar_round_trip_and_override(tmp_path):
    stored = sample("int16", (3, 4, 5))
    path = write_raw(tmp_path / "scan.raw", stored, "int16", "big", "z_fastest")
    spec = dict(dims=(5, 4, 3), dtype="int16", endian="big", order="z_fastest", spacing=(0.5, 0.6, 2.0),
                origin=(1.0, 2.0, 3.0), intercept=-1024)
    side = save_sidecar(path, **spec)
    assert side == tmp_path / "scan.raw.json"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scan.raw", "scan.raw.json"]  # atomic: no temp left
    doc = json.loads(side.read_text())
    assert doc["lvox_raw"] == 1 and doc["dims"] == [5, 4, 3] and doc["endian"] == "big"
    assert read_sidecar(path)["spacing"] == (0.5, 0.6, 2.0)
    from_sidecar = load_raw(path)
    explicit = load_raw(path, **spec)
    np.testing.assert_array_equal(from_sidecar.hu, explicit.hu)
    np.testing.assert_array_equal(from_sidecar.world_from_voxel, explicit.world_from_voxel)
    assert from_sidecar.metadata["sidecar"] == str(side)
    # Arguments win, field by field; the rest still comes from the sidecar.
    overridden = load_raw(path, intercept=0, spacing=(1, 1, 1))
    np.testing.assert_array_equal(overridden.hu, stored)
    assert overridden.spacing.tolist() == [1.0, 1.0, 1.0]
    assert overridden.world_from_voxel[:3, 3].tolist() == [1.0, 2.0, 3.0]
    assert path.read_bytes() == write_raw(tmp_path / "again.raw", stored, "int16", "big", "z_fastest").read_bytes()


@pytest.mark.parametrize("text, needle", [
    ("{", "invalid JSON"),
    ("[1, 2]", "expected a JSON object"),
    ('{"dims": [2, 2, 2]}', "lvox_raw: required field is missing"),
    ('{"lvox_raw": 2, "dims": [2, 2, 2]}', "version 1"),
    ('{"lvox_raw": 1, "dims": [2, 2, 2], "spacng": [1, 1, 1]}', "'spacng'"),
    ('{"lvox_raw": 1, "dims": [2, 2, "2"]}', "dims[2]"),
    ('{"lvox_raw": 1, "dims": [2, 2, 2], "dtype": "double"}', "dtype"),
])
def test_bad_sidecar_is_named(tmp_path, text, needle):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    sidecar_path(path).write_text(text)
    with pytest.raises(LoadError) as info:
        load_raw(path)
    assert str(info.value).startswith(str(sidecar_path(path))) and needle in str(info.value), str(info.value)


def test_save_sidecar_checks_its_fields(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    with pytest.raises(LoadError, match="endian"):
        save_sidecar(path, dims=(2, 2, 2), endian="middle")
    with pytest.raises(LoadError, match="unknown field"):
        save_sidecar(path, dimensions=(2, 2, 2))
    with pytest.raises(LoadError, match="no such"):
        save_sidecar(tmp_path / "missing.raw", dims=(2, 2, 2))
    assert not sidecar_path(path).exists()


# ------------------------------------------------------------------------------ memory and downsampling


def test_memory_guard_proposes_a_factor_that_loads(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((32, 32, 32)), "int16")  # 64 KiB as int16
    with pytest.raises(LoadError) as info:
        load_raw(path, dims=(32, 32, 32), memory_limit=20_000)
    m = re.search(r"downsample=(\d+) would need", str(info.value))
    assert m and str(info.value).startswith(str(path)), str(info.value)
    factor = int(m.group(1))
    v = load_raw(path, dims=(32, 32, 32), memory_limit=20_000, downsample=factor, storage="int16")
    assert v.nbytes <= 20_000


def test_downsample_halves_dims_doubles_spacing_and_keeps_the_box(tmp_path):
    hu = np.arange(6 * 4 * 8, dtype=np.float64).reshape(6, 4, 8)
    path = write_raw(tmp_path / "v.raw", hu, "int16")
    full = load_raw(path, dims=(8, 4, 6), spacing=(0.5, 0.5, 1.5), origin=(3, 4, 5))
    half = load_raw(path, dims=(8, 4, 6), spacing=(0.5, 0.5, 1.5), origin=(3, 4, 5), downsample=2)
    assert half.dims == (4, 2, 3)
    assert half.spacing.tolist() == [1.0, 1.0, 3.0]
    assert half.metadata["spacing"] == (1.0, 1.0, 3.0) and half.metadata["downsample"] == 2
    np.testing.assert_allclose(half.world_bounds()[0], full.world_bounds()[0])
    np.testing.assert_allclose(half.world_bounds()[1], full.world_bounds()[1])
    expected = hu.reshape(3, 2, 2, 2, 4, 2).mean(axis=(1, 3, 5))
    np.testing.assert_allclose(half.hu, expected)
    # z-fastest files and odd sizes downsample to the same blocks.
    odd = hu[:5, :3, :7]
    write_raw(tmp_path / "z.raw", odd, "int16", order="z_fastest")
    write_raw(tmp_path / "x.raw", odd, "int16")
    a = load_raw(tmp_path / "z.raw", dims=(7, 3, 5), order="z_fastest", downsample=2)
    b = load_raw(tmp_path / "x.raw", dims=(7, 3, 5), downsample=2)
    assert a.dims == (4, 2, 3)
    np.testing.assert_allclose(a.hu, b.hu)
    assert b.hu[-1, -1, -1] == odd[4, 2, 6]  # an edge block averages what it has


def test_downsampled_peak_memory_stays_near_the_output(tmp_path):
    n = 128
    path = tmp_path / "big.raw"
    np.zeros((n, n, n), "<i2").tofile(path)  # 4 MiB on disk
    tracemalloc.start()
    try:
        v = load_raw(path, dims=(n, n, n), downsample=4)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert v.dims == (32, 32, 32)
    full_float = n ** 3 * 4  # what reading everything and then averaging would hold at least
    assert peak < full_float / 2, (peak, full_float)


# ------------------------------------------------------------------------------ NaN and outside values


def test_nan_and_inf_become_air_with_a_warning_giving_the_count(tmp_path):
    hu = np.zeros((2, 2, 3), np.float64)
    hu[0, 0, 0], hu[1, 1, 1], hu[1, 0, 2] = np.nan, np.inf, -np.inf
    path = write_raw(tmp_path / "v.raw", hu, "float32")
    with pytest.warns(LvoxWarning, match=r"3 voxel\(s\) are NaN") as record:
        v = load_raw(path, dims=(3, 2, 2), dtype="float32")
    assert str(path) in str(record[0].message)
    assert np.isfinite(v.hu).all()
    assert v.hu[0, 0, 0] == v.hu[1, 1, 1] == v.hu[1, 0, 2] == -1000
    assert v.metadata["nonfinite_voxels"] == 3
    # Finite values that overflow float32 after scaling count as well.
    path = write_raw(tmp_path / "w.raw", np.full((1, 1, 2), 1e300), "float64")
    with pytest.warns(LvoxWarning, match="2 voxel"):
        assert load_raw(path, dims=(2, 1, 1), dtype="float64").hu.tolist() == [[[-1000.0, -1000.0]]]


def test_outside_value_becomes_air_after_scaling(tmp_path):
    stored = np.array([[[-2000, 0, 1024, 2000]]], np.float64)
    path = write_raw(tmp_path / "v.raw", stored, "int16")
    v = load_raw(path, dims=(4, 1, 1), intercept=-1024, outside_value=-2000)
    assert v.hu.dtype == np.int16
    assert v.hu.ravel().tolist() == [-1000, -1024, 0, 976]
    assert v.metadata["outside_voxels"] == 1
    f = load_raw(path, dims=(4, 1, 1), slope=0.5, intercept=-1024, outside_value=-2000)
    assert f.hu.ravel().tolist() == [-1000, -1024, -512, -24]


# ------------------------------------------------------------------------------ the real bunny


needs_bunny = pytest.mark.skipif(not BUNNY.is_file(), reason=f"real bunny scan not found at {BUNNY}")


@needs_bunny
def test_real_bunny_dims_and_hu():
    v = load_raw(BUNNY, **BUNNY_SPEC)
    assert v.dims == (256, 256, 180) and v.hu.dtype == np.int16
    assert np.allclose(v.spacing, (0.675782, 0.675782, 1.0))
    hu = v.hu
    assert v.metadata["outside_voxels"] > 1_000_000  # the corners outside the circular field of view
    assert int(hu.max()) > 1000  # fired clay
    air = np.median(hu[:, :20, 100:156])  # top rows inside the field of view: air
    assert -1030 < air < -950, air
    assert np.median(hu) == pytest.approx(-1000, abs=30)  # mostly air, outside included
    # Terracotta: the bright mode of the histogram lies a few hundred HU and more above water.
    bright = hu[hu > 300]
    assert bright.size > 100_000 and 900 < np.median(bright) < 1500
    # Without outside_value, the padding stays far below air.
    assert int(load_raw(BUNNY, **{**BUNNY_SPEC, "outside_value": None}).hu.min()) == -3024


@needs_bunny
def test_real_bunny_wrong_dims_error():
    with pytest.raises(LoadError) as info:
        load_raw(BUNNY, dims=(256, 256, 181), dtype="int16", endian="big")
    message = str(info.value)
    assert "file has 23592960 bytes" in message and "need 23724032" in message
    assert "dims (256, 256, 180) would fit" in message
    with pytest.raises(LoadError) as info:
        load_raw(BUNNY)
    assert "256x256x180" in str(info.value)


@needs_bunny
def test_real_bunny_downsampled_and_via_sidecar(tmp_path):
    link = tmp_path / BUNNY.name
    link.symlink_to(BUNNY.resolve())
    save_sidecar(link, **BUNNY_SPEC)
    v = load_raw(link, downsample=2)
    assert v.dims == (128, 128, 90)
    assert np.allclose(v.spacing, (1.351564, 1.351564, 2.0))


# ------------------------------------------------------------------------------ issue 15 (fuzzing pass)


NOTES = {"README.txt": "Stanford CT bunny, 361 slices of 512x512 16-bit big-endian\n",
         "_comment": "x" * 81,  # the note that used to be read as a slice: "slice file has 81 bytes"
         "exit.set": "exit\n", "load.par": "p 512 512 361\n"}


def bunny_like_folder(folder: Path, n: int = 5, notes=NOTES) -> np.ndarray:
    """The bunny CT as distributed, in small: numbered headerless 4x3 int16 big-endian slices
    named 1, 2, ... (no padding), beside the archive's note files. Returns the voxels (nz, ny, nx)."""
    folder.mkdir()
    hu = np.random.default_rng(15).integers(-1024, 2000, size=(n, 3, 4)).astype(np.int16)
    for z in range(n):
        (folder / str(z + 1)).write_bytes(hu[z].astype(">i2").tobytes())
    for name, text in notes.items():
        (folder / name).write_text(text)
    return hu


def test_bunny_distribution_folder_skips_its_note_files(tmp_path):
    folder = tmp_path / "bunny"
    hu = bunny_like_folder(folder, n=12)  # 12 slices: '10' must sort after '9'
    v = load_raw_folder(folder, dims=(4, 3), dtype="int16", endian="big")  # notes only: no warning
    assert v.dims == (4, 3, 12)
    np.testing.assert_array_equal(v.hu, hu)
    assert sorted(v.metadata["skipped_files"]) == sorted(NOTES)
    assert v.metadata["slice_pattern"] == "#" and v.metadata["warnings"] == []
    (note,) = v.metadata["notes"]
    assert "skipped 4 entries" in note and all(name in note for name in NOTES), note
    found = find_slices(folder)
    assert [p.name for p in found.files] == [str(z) for z in range(1, 13)] and found.size == 24
    assert all(not s.suspicious for s in found.skipped)
    # The same through the sidecar, lvox.io.load and `lvox info`.
    save_sidecar(folder, dims=(4, 3), dtype="int16", endian="big", spacing=(0.5, 0.5, 1.0))
    from lvox.io.load import load

    np.testing.assert_array_equal(load(folder).hu, hu)
    np.testing.assert_array_equal(load_raw(folder).hu, hu)


def test_bunny_distribution_folder_via_lvox_info(tmp_path, capsys):
    from lvox.cli import main

    folder = tmp_path / "bunny"
    bunny_like_folder(folder)
    save_sidecar(folder, dims=(4, 3), dtype="int16", endian="big")
    assert main(["info", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "raw slice folder" in out and "dims 4x3x5" in out and "warning" not in out, out


def test_bunny_distribution_folder_without_dims_names_the_folder(tmp_path):
    folder = tmp_path / "bunny"
    bunny_like_folder(folder)
    with pytest.raises(LoadError) as info:
        load_raw_folder(folder)
    assert str(info.value).startswith(f"{folder}: ") and "dims=(nx, ny)" in str(info.value)
    # A square slice size is proposed from the slices' common size, never from a note's.
    square = tmp_path / "square"
    square.mkdir()
    for z in (1, 2, 3):
        (square / str(z)).write_bytes(bytes(2 * 8 * 8))
    (square / "_comment").write_text("x" * 81)
    with pytest.raises(LoadError, match="8x8 as 16-bit"):
        load_raw_folder(square)


def test_slice_pattern_with_prefix_and_odd_names(tmp_path):
    folder = tmp_path / "scan"
    folder.mkdir()
    for z in (1, 2, 10):
        (folder / f"slice{z:03d}.raw").write_bytes(np.full((2, 2), z, "<i2").tobytes())
    (folder / "slice_scout.raw").write_bytes(bytes(100))  # no number: a note
    (folder / "x\u00b2").write_bytes(bytes(8))  # '²' is a digit to str.isdigit but no number to int()
    (folder / "\u0663").write_bytes(bytes(8))  # an Arabic-Indic 3: not an ASCII number, so no slice
    (folder / "sub7").mkdir()
    v = load_raw_folder(folder, dims=(2, 2))
    assert v.hu[:, 0, 0].tolist() == [1, 2, 10] and v.metadata["slice_pattern"] == "slice#.raw"
    assert sorted(v.metadata["skipped_files"]) == sorted(["slice_scout.raw", "x\u00b2", "\u0663", "sub7"])


def test_file_of_the_slice_size_named_otherwise_is_skipped_with_a_warning(tmp_path):
    folder = tmp_path / "bunny"
    hu = bunny_like_folder(folder)
    (folder / "scout").write_bytes(bytes(24))  # a slice's size but no number in its name
    (folder / "extra_7").write_bytes(bytes(24))  # another name pattern, the slices' size
    with pytest.warns(LvoxWarning) as record:
        v = load_raw_folder(folder, dims=(4, 3), endian="big")
    messages = [str(w.message) for w in record]
    assert any("skipped extra_7" in m and "named unlike the slices" in m for m in messages), messages
    assert not any("scout" in m for m in messages)  # no number at all: a note, like README.txt
    np.testing.assert_array_equal(v.hu, hu)
    assert "extra_7" in v.metadata["skipped_files"] and len(v.metadata["warnings"]) == 1


def test_a_numbered_file_of_another_size_is_an_error_not_a_skip(tmp_path):
    # Named like the slices: a truncated slice, whose silent skip would shift every slice after it.
    folder = tmp_path / "bunny"
    bunny_like_folder(folder)
    (folder / "3").write_bytes(bytes(20))
    with pytest.raises(LoadError) as info:
        load_raw_folder(folder, dims=(4, 3), endian="big")
    assert str(info.value).startswith(str(folder / "3")) and "20 bytes" in str(info.value)


def test_no_consistent_slice_series_is_an_error_naming_the_folder(tmp_path):
    folder = tmp_path / "two"
    folder.mkdir()
    for prefix in ("a", "b"):
        for z in (1, 2):
            (folder / f"{prefix}{z}.raw").write_bytes(bytes(8))
    with pytest.raises(LoadError) as info:
        load_raw_folder(folder, dims=(2, 2))
    message = str(info.value)
    assert message.startswith(f"{folder}: ") and "'a#.raw'" in message and "'b#.raw'" in message, message
    # When the sizes differ, the slice size of the dims decides.
    for z in (1, 2):
        (folder / f"b{z}.raw").write_bytes(bytes(18))
    v = load_raw_folder(folder, dims=(3, 3), dtype="uint16")
    assert v.dims == (3, 3, 2) and v.metadata["skipped_files"] == ["a1.raw", "a2.raw"]
    only_notes = tmp_path / "notes"
    only_notes.mkdir()
    for name, text in NOTES.items():
        (only_notes / name).write_text(text)
    with pytest.raises(LoadError) as info:
        load_raw_folder(only_notes, dims=(4, 3))
    assert str(info.value).startswith(f"{only_notes}: ") and "no slice files" in str(info.value)
    assert "load.par" in str(info.value)


needs_fifo = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")


@needs_fifo
@pytest.mark.timeout(60)
def test_fifo_named_like_a_slice_is_skipped_never_opened(tmp_path):
    folder = tmp_path / "bunny"
    hu = bunny_like_folder(folder)
    os.mkfifo(folder / "6")  # opening it would block until a writer came
    (folder / "7").symlink_to(tmp_path / "gone")  # a dangling link
    with pytest.warns(LvoxWarning) as record:
        v = load_raw_folder(folder, dims=(4, 3), endian="big")
    messages = " | ".join(str(w.message) for w in record)
    assert "skipped 6: a FIFO (named pipe)" in messages and "skipped 7" in messages, messages
    np.testing.assert_array_equal(v.hu, hu)
    assert {"6", "7"} <= set(v.metadata["skipped_files"])


@needs_fifo
@pytest.mark.timeout(60)
def test_fifo_data_or_sidecar_is_refused_without_blocking(tmp_path, monkeypatch):
    fifo = tmp_path / "v.raw"
    os.mkfifo(fifo)
    with pytest.raises(LoadError, match="is a FIFO"):
        load_raw(fifo, dims=(1, 1, 1))
    path = write_raw(tmp_path / "w.raw", np.zeros((2, 2, 2)), "int16")
    os.mkfifo(sidecar_path(path))
    with pytest.raises(LoadError) as info:
        load_raw(path)
    assert str(info.value).startswith(str(sidecar_path(path))) and "FIFO" in str(info.value)
    # A slice swapped for a FIFO between listing and reading is refused when opened, not waited on.
    folder = tmp_path / "bunny"
    bunny_like_folder(folder)
    listed = lvox.io.raw.find_slices

    def swap(*args, **kwargs):
        found = listed(*args, **kwargs)
        (folder / "2").unlink()
        os.mkfifo(folder / "2")
        return found

    monkeypatch.setattr(lvox.io.raw, "find_slices", swap)
    with pytest.raises(LoadError) as info:
        load_raw_folder(folder, dims=(4, 3), endian="big")
    assert str(info.value).startswith(str(folder / "2")) and "FIFO" in str(info.value)


@pytest.mark.parametrize("field, value, needle", [
    ("spacing", [1e300, 1, 1], "spacing[0]"),  # inf in float32: was loaded silently
    ("spacing", [1, 1, 2e6], "spacing[2]"),
    ("spacing", [1, -1, 1], "spacing[1]"),
    ("spacing", [1, 1e-6, 1], "spacing[1]"),  # the lower bound is exclusive, as in Volume
    ("spacing", [1e-300, 1, 1], "spacing[0]"),  # was "world_from_voxel is singular", naming no file
    ("spacing", [10**400, 1, 1], "spacing[0]"),  # an integer beyond any float
    ("origin", [0, 1e300, 0], "origin[1]"),
    ("origin", [0, 0, -2e9], "origin[2]"),
])
def test_spacing_and_origin_must_be_finite_and_bounded(tmp_path, field, value, needle):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    # As arguments: the error names the data file.
    with pytest.raises(LoadError) as info:
        load_raw(path, dims=(2, 2, 2), **{field: value})
    message = str(info.value)
    assert message.startswith(f"{path}: ") and needle in message, message
    assert ("1e+06 (mm)" if field == "spacing" else "1e+09 (mm)") in message  # the bound is stated
    # In the sidecar: the error names the sidecar.
    side = sidecar_path(path)
    side.write_text(json.dumps({"lvox_raw": 1, "dims": [2, 2, 2], field: value}))
    with pytest.raises(LoadError) as info:
        load_raw(path)
    assert str(info.value).startswith(f"{side}: ") and needle in str(info.value), str(info.value)
    with pytest.raises(LoadError, match=re.escape(needle)):
        save_sidecar(path, dims=(2, 2, 2), **{field: value})


@pytest.mark.parametrize("text", ['[1e999, 1, 1]', '[NaN, 1, 1]', '[Infinity, 1, 1]', '[-Infinity, 1, 1]'])
def test_non_finite_spacing_in_a_sidecar_is_named(tmp_path, text):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    side = sidecar_path(path)
    side.write_text('{"lvox_raw": 1, "dims": [2, 2, 2], "spacing": %s}' % text)
    with pytest.raises(LoadError) as info:
        load_raw(path)
    assert str(info.value).startswith(f"{side}: ") and "spacing[0]" in str(info.value)


def test_spacing_at_the_bounds_loads_and_stays_finite_in_float32(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    v = load_raw(path, dims=(2, 2, 2), spacing=(1e6, 1e6, 2e-6), origin=(-1e9, 1e9, 0))
    assert np.isfinite(v.world_from_voxel.astype(np.float32)).all()
    assert np.isfinite(np.asarray(v.world_bounds(), np.float32)).all()
    with pytest.raises(LoadError) as info:  # downsampling must not carry the spacing past the bound
        load_raw(path, dims=(2, 2, 2), spacing=(1e6, 1, 1), downsample=2)
    assert str(info.value).startswith(f"{path}: ") and "downsample: got 2" in str(info.value)


def test_a_placement_volume_refuses_names_the_file(tmp_path, monkeypatch):
    # The spec checks keep Volume's own placement errors ("world_from_voxel is singular") out of
    # reach; should one slip through, it still names the file that gave the placement.
    monkeypatch.setattr(lvox.io.raw, "affine_from_spacing", lambda spacing, origin: np.diag([0.0, 1, 1, 1]))
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    save_sidecar(path, dims=(2, 2, 2), spacing=(0.5, 0.5, 0.5))
    with pytest.raises(LoadError) as info:
        load_raw(path)
    assert str(info.value).startswith(f"{sidecar_path(path)}: ") and "singular" in str(info.value)
    with pytest.raises(LoadError) as info:
        load_raw(path, spacing=(1, 1, 1))
    assert str(info.value).startswith(f"{path}: ") and "singular" in str(info.value)
    folder = tmp_path / "bunny"
    bunny_like_folder(folder)
    with pytest.raises(LoadError) as info:
        load_raw_folder(folder, dims=(4, 3))
    assert str(info.value).startswith(f"{folder}: ") and "singular" in str(info.value)


def test_huge_dims_are_refused_before_anything_is_allocated(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    huge = [10**9, 10**9, 10**9]
    with pytest.raises(LoadError) as info:
        load_raw(path, dims=huge)
    assert str(info.value).startswith(f"{path}: ") and "file has 16 bytes" in str(info.value)
    save_sidecar(path, dims=huge)
    with pytest.raises(LoadError, match="file has 16 bytes"):
        load_raw(path)
    with pytest.raises(LoadError, match="file has 16 bytes"):
        load_raw(path, dims=[10**30, 10**30, 10**30], dtype="float64")
    folder = tmp_path / "bunny"
    bunny_like_folder(folder)
    with pytest.raises(LoadError) as info:
        load_raw_folder(folder, dims=huge[:2])
    assert "needs 2000000000000000000" in str(info.value)


def test_huge_dims_of_a_sparse_file_meet_the_memory_guard(tmp_path):
    path = tmp_path / "sparse.raw"
    with open(path, "wb") as f:
        f.truncate(2 * 1024**3)  # a 2 GiB hole: no disk space, and the size matches the dims
    with pytest.raises(LoadError) as info:
        load_raw(path, dims=(1024, 1024, 1024), memory_limit=2**20)
    assert str(info.value).startswith(f"{path}: ") and "above the limit" in str(info.value)
    # An enormous plane read at a large factor: a small output, but a huge working block.
    flat = tmp_path / "flat.raw"
    with open(flat, "wb") as f:
        f.truncate(4096 * 4096)
    with pytest.raises(LoadError) as info:
        load_raw(flat, dims=(4096, 4096, 1), dtype="uint8", downsample=64, memory_limit=2**20)
    assert "blocks of 1 plane(s) of 4096x4096" in str(info.value) and "above the limit" in str(info.value)


@pytest.mark.parametrize("dims, needle", [
    ([0, 2, 2], "dims[0]: got 0"), ([2, -3, 2], "dims[1]: got -3"), ([2, 2, 2.5], "dims[2]: got 2.5"),
    ([2, 2, 2.0], "dims[2]: got 2.0"), ([2, True, 2], "dims[1]: got True"), ([2, 2, "2"], "dims[2]"),
    ([2, 2], "expected (nx, ny, nz)"), ([[2], 2, 2], "dims[0]"),
])
def test_bad_dims_are_named_load_errors(tmp_path, dims, needle):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    with pytest.raises(LoadError) as info:
        load_raw(path, dims=dims)
    assert str(info.value).startswith(f"{path}: ") and needle in str(info.value), str(info.value)
    sidecar_path(path).write_text(json.dumps({"lvox_raw": 1, "dims": dims}))
    with pytest.raises(LoadError) as info:
        load_raw(path)
    assert str(info.value).startswith(f"{sidecar_path(path)}: ") and needle in str(info.value), str(info.value)


def test_offset_beyond_the_file_is_named(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    for offset in (17, 10**30):
        with pytest.raises(LoadError) as info:
            load_raw(path, dims=(1, 1, 1), offset=offset)
        assert str(info.value).startswith(f"{path}: ") and "beyond the end of the file (16 bytes)" in str(info.value)
    save_sidecar(path, offset=100)
    with pytest.raises(LoadError) as info:
        load_raw(path)  # no dims either: the offset is the first thing wrong
    assert str(info.value).startswith(f"{sidecar_path(path)}: ") and "offset: got 100" in str(info.value)


def test_downsample_beyond_the_dims_is_refused(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 3, 4)), "int16")
    assert load_raw(path, dims=(4, 3, 2), downsample=4).dims == (1, 1, 1)
    with pytest.raises(LoadError, match="downsample: got 5"):
        load_raw(path, dims=(4, 3, 2), downsample=5)
    with pytest.raises(LoadError, match="downsample: got"):
        load_raw(path, dims=(4, 3, 2), downsample=10**40)


def test_sidecar_integer_too_long_to_convert_is_a_load_error(tmp_path):
    path = write_raw(tmp_path / "v.raw", np.zeros((2, 2, 2)), "int16")
    sidecar_path(path).write_text('{"lvox_raw": 1, "dims": [2, 2, %s]}' % ("1" * 5000))
    with pytest.raises(LoadError) as info:
        load_raw(path)
    assert str(info.value).startswith(f"{sidecar_path(path)}: ")


# ------------------------------------------------------------------------------ fuzz


_finite_or_not = st.one_of(st.integers(-2**40, 2**40), st.floats(allow_nan=True, allow_infinity=True),
                           st.sampled_from([0, 1, -1024, 0.5]))


@st.composite
def raw_cases(draw):
    dims = tuple(draw(st.integers(1, 4)) for _ in range(3))
    dtype = draw(st.sampled_from(list(RAW_DTYPES)))
    spec = {"dims": dims, "dtype": dtype, "endian": draw(st.sampled_from(["little", "big"])),
            "order": draw(st.sampled_from(["x_fastest", "z_fastest"])), "offset": draw(st.integers(0, 6))}
    for name in ("slope", "intercept", "outside_value"):
        if draw(st.booleans()):
            spec[name] = draw(_finite_or_not)
    odd = st.one_of(st.floats(-1, 1e6), st.sampled_from([float("nan"), 1e300, -1e300, 1e-7, 1e-300, 10**400]))
    for name in ("spacing", "origin"):
        if draw(st.booleans()):
            usual = st.floats(0.1, 10) if name == "spacing" else st.floats(-500, 500)
            spec[name] = tuple(draw(odd if draw(st.integers(0, 5)) == 0 else usual) for _ in range(3))
    itemsize = np.dtype(RAW_DTYPES[dtype]).itemsize
    size = spec["offset"] + int(np.prod(dims)) * itemsize
    if draw(st.integers(0, 9)) == 0:  # now and then a malformed field
        spec[draw(st.sampled_from(["dims", "dtype", "endian", "order", "offset"]))] = draw(
            st.one_of(st.none(), st.text(max_size=3), st.integers(-3, 3), st.lists(st.integers(-1, 3), max_size=4)))
    options = {"downsample": draw(st.sampled_from([1, 1, 2, 3])),
               "storage": draw(st.sampled_from([None, "int16", "float32"]))}
    data = bytearray(draw(st.binary(min_size=size, max_size=size)))
    mutation = draw(st.sampled_from(["none", "truncate", "append", "flip"]))
    if mutation == "truncate":
        del data[draw(st.integers(0, max(0, len(data) - 1))):]
    elif mutation == "append":
        data += draw(st.binary(min_size=1, max_size=40))
    elif mutation == "flip" and data:
        i = draw(st.integers(0, len(data) - 1))
        data[i] ^= 0xFF
    use_sidecar = draw(st.booleans())
    return spec, options, bytes(data), use_sidecar


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(raw_cases())
def test_fuzz_only_lvox_errors(case):
    spec, options, data, use_sidecar = case
    with tempfile.TemporaryDirectory() as d, warnings.catch_warnings():
        warnings.simplefilter("ignore", LvoxWarning)
        path = Path(d, "f.raw")
        path.write_bytes(data)
        try:
            if use_sidecar:
                sidecar_path(path).write_text(json.dumps({"lvox_raw": 1, **spec}, default=str))
                v = load_raw(path, **options)
            else:
                v = load_raw(path, **spec, **options)
        except LvoxError as e:
            assert e.path in (str(path), str(sidecar_path(path))), str(e)  # issue 15: every error names a file
            return
        nx, ny, nz = v.metadata["stored_dims"]
        f = options["downsample"]
        assert v.dims == (-(-nx // f), -(-ny // f), -(-nz // f))
        assert v.hu.dtype in (np.int16, np.float32)
        assert np.isfinite(v.hu).all()
        assert np.isfinite(v.world_from_voxel.astype(np.float32)).all()
