"""``lvox.io.load``: which reader each kind of file or folder goes to (content first, then the
name), the options each reader takes, clear errors for unknown files, and scenes that name files
of every kind and render."""

from __future__ import annotations

import importlib
import json
import shutil
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import lvox
from lvox.errors import LoadError, SceneError
from lvox.io import load
from lvox.io.raw import save_sidecar
from lvox.mesh import Mesh
from lvox.volume import Volume

load_module = sys.modules["lvox.io.load"]  # ``lvox.io.load`` itself is the function
detect = load_module.detect

VTK_HEADER = "# vtk DataFile Version 3.0\nmade by a test\nASCII\n"


def ct_small() -> Path:
    pydicom_data = pytest.importorskip("pydicom.data")
    return Path(pydicom_data.get_testdata_file("CT_small.dcm"))


def write(path: Path, data: bytes | str) -> Path:
    if isinstance(data, str):
        path.write_text(data)
    else:
        path.write_bytes(data)
    return path


def write_nrrd(path: Path, hu: np.ndarray, spacing=(1.0, 1.0, 1.0)) -> Path:
    """A NRRD file in lvox's (nz, ny, nx) convention: NRRD's first axis is the fastest (x)."""
    nrrd = pytest.importorskip("nrrd")
    nrrd.write(str(path), np.ascontiguousarray(hu.transpose(2, 1, 0)),
               {"space": "left-posterior-superior", "space directions": np.diag(spacing),
                "space origin": [0.0, 0.0, 0.0]}, index_order="F")
    return path


def write_slices(folder: Path, hu: np.ndarray) -> Path:
    folder.mkdir()
    for z, plane in enumerate(hu, start=1):
        (folder / str(z)).write_bytes(plane.astype("<i2").tobytes())
    return folder


def reader_available(module: str) -> bool:
    try:
        importlib.import_module(module)
        return True
    except ImportError:
        return False


# ------------------------------------------------------------------------------ detection


@pytest.fixture
def sample_files(tmp_path):
    """name -> (path, expected Detected) for one file of every kind."""
    cases = {}

    def add(name, data, reader, fmt, by):
        cases[name] = (write(tmp_path / name, data), (reader, fmt, by))

    dicom = ct_small().read_bytes()
    add("ct.dcm", dicom, "dicom", "dicom", "content")
    add("slice_without_extension", dicom, "dicom", "dicom", "content")
    add("dicom_named.nrrd", dicom, "dicom", "dicom", "content")  # content wins over the name
    add("preambleless.dcm", b"\x08\x00\x05\x00CS\x0a\x00ISO_IR 100", "dicom", "dicom", "extension")
    np.save(tmp_path / "v.npy", np.zeros((2, 2, 2), np.int16))
    cases["v.npy"] = (tmp_path / "v.npy", ("volume", "npy", "content"))
    np.savez(tmp_path / "v.npz", hu=np.zeros((2, 2, 2), np.int16))
    cases["v.npz"] = (tmp_path / "v.npz", ("volume", "npz", "content"))
    add("v.nrrd", b"NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n" + bytes(16),
        "volume", "nrrd", "content")
    add("h.nhdr", "NRRD0004\ntype: short\ndimension: 3\nsizes: 2 2 2\ndata file: h.raw.gz\n",
        "volume", "nrrd", "content")
    add("v.mha", "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_SHORT\nElementDataFile = LOCAL\n",
        "volume", "metaimage", "content")
    add("v.vti", '<?xml version="1.0"?>\n<VTKFile type="ImageData" version="1.0">\n', "volume", "vti", "content")
    add("m.vtp", '<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0">\n', "mesh", "vtp", "content")
    add("v.vtk", VTK_HEADER + "DATASET STRUCTURED_POINTS\nDIMENSIONS 2 2 2\n", "volume", "vtk", "content")
    add("m.vtk", VTK_HEADER + "DATASET POLYDATA\nPOINTS 3 float\n", "mesh", "vtk", "content")
    add("m.ply", "ply\nformat ascii 1.0\nelement vertex 3\n", "mesh", "ply", "content")
    add("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "mesh", "obj", "extension")
    add("m.stl", b"\0" * 84, "mesh", "stl", "extension")
    for ext in (".raw", ".img", ".bin"):
        add("v" + ext, bytes(16), "raw", "raw", "extension")
    nib = pytest.importorskip("nibabel")
    for name in ("v.nii", "v.nii.gz"):
        nib.save(nib.Nifti1Image(np.zeros((2, 2, 2), np.int16), np.eye(4)), str(tmp_path / name))
        cases[name] = (tmp_path / name, ("volume", "nifti", "content"))
    return cases


def test_every_kind_is_detected(sample_files):
    wrong = {name: (tuple(detect(path)), expected) for name, (path, expected) in sample_files.items()
             if tuple(detect(path)) != expected}
    assert not wrong, wrong


def test_folders_are_detected(tmp_path):
    dicom_folder = tmp_path / "ct"
    dicom_folder.mkdir()
    shutil.copy(ct_small(), dicom_folder / "IM0001")
    (dicom_folder / "README.txt").write_text("not a slice")
    assert tuple(detect(dicom_folder)) == ("dicom", "dicom folder", "content")
    nested = tmp_path / "export" / "ST0" / "SE0"  # series in subfolders, as DICOM exports often are
    nested.mkdir(parents=True)
    shutil.copy(ct_small(), nested / "IM0001")
    assert tuple(detect(tmp_path / "export")) == ("dicom", "dicom folder", "content")
    slices = write_slices(tmp_path / "slices", np.zeros((3, 2, 2)))
    assert tuple(detect(slices)) == ("raw_folder", "raw slices", "content")
    only_folders = tmp_path / "only_folders"
    (only_folders / "a").mkdir(parents=True)
    (only_folders / "a" / "notes.txt").write_text("x")
    with pytest.raises(LoadError, match="no DICOM files in its subfolders"):
        detect(only_folders)


def test_unknown_binary_is_raw_only_with_a_sidecar_or_raw_options(tmp_path):
    path = write(tmp_path / "scan.dat", bytes(range(256)) * 4)
    with pytest.raises(LoadError) as info:
        detect(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "binary file" in message and "'.dat'" in message
    assert "DICOM" in message and ".nrrd" in message and ".obj" in message and "dims=" in message
    assert tuple(detect(path, raw_options=True)) == ("raw", "raw", "options")
    assert load(path, dims=(16, 16, 4), dtype="uint8").dims == (16, 16, 4)
    save_sidecar(path, dims=(16, 16, 2), dtype="int16")
    assert tuple(detect(path)) == ("raw", "raw", "sidecar")
    assert load(path).dims == (16, 16, 2)


@pytest.mark.parametrize("name, data, needle", [
    ("notes.txt", "just some notes\n", "text file"),
    ("empty.xyz", b"", "empty file"),
    ("grid.vtk", VTK_HEADER + "DATASET RECTILINEAR_GRID\n", "RECTILINEAR_GRID"),
    ("headless.vtk", "POINTS 3 float\n", "no DATASET line"),
])
def test_unrecognised_files_name_the_file_and_what_is_supported(tmp_path, name, data, needle):
    path = write(tmp_path / name, data)
    with pytest.raises(LoadError) as info:
        load(path)
    assert str(info.value).startswith(f"{path}: ") and needle in str(info.value), str(info.value)


def test_missing_and_empty_and_mixed_folders(tmp_path):
    with pytest.raises(LoadError, match="no such file or folder"):
        load(tmp_path / "missing.nrrd")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(LoadError, match="holds no files"):
        load(empty)
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    np.save(mixed / "scan.npy", np.zeros((2, 2, 2), np.int16))
    with pytest.raises(LoadError, match=r"no DICOM files; give the path of the file to read \(scan.npy\)"):
        load(mixed)


def test_the_data_half_of_a_header_pair_points_to_its_header(tmp_path, fake_readers):
    data = write(tmp_path / "scan.raw", bytes(16))
    write(tmp_path / "scan.mhd", "ObjectType = Image\nNDims = 3\nElementDataFile = scan.raw\n")
    with pytest.raises(LoadError, match="data file of scan.mhd; load that header instead"):
        load(data)
    assert load(data, dims=(2, 2, 2)).dims == (2, 2, 2)  # raw options: read it as raw after all
    load(tmp_path / "scan.mhd")
    assert fake_readers == [("volume", "scan.mhd", {"downsample": 1, "storage": None})]


def test_slice_folder_without_sidecar_or_dims_says_how(tmp_path):
    slices = write_slices(tmp_path / "slices", np.zeros((3, 16, 16)))
    with pytest.raises(LoadError) as info:
        load(slices)
    assert "dims=(nx, ny)" in str(info.value) and "slices.json" in str(info.value)
    assert "16x16 as 16-bit" in str(info.value)


# ------------------------------------------------------------------------------ dispatch and options


@pytest.fixture
def fake_readers(monkeypatch):
    """Stand-ins for the DICOM, volume-file and mesh readers (with their documented signatures)
    that record what they were called with; the real ones may not be complete yet."""
    calls = []

    def load_dicom(path_or_files, *, series=None, downsample=1, storage=None, memory_limit=None):
        calls.append(("dicom", Path(path_or_files).name, dict(series=series, downsample=downsample, storage=storage)))
        return Volume.from_spacing(np.zeros((1, 1, 1), np.int16))

    def load_volume_file(path, *, downsample=1, storage=None, memory_limit=None):
        calls.append(("volume", Path(path).name, dict(downsample=downsample, storage=storage)))
        return Volume.from_spacing(np.zeros((1, 1, 1), np.int16))

    def load_mesh(path):
        calls.append(("mesh", Path(path).name, {}))
        return Mesh(np.eye(3), np.array([[0, 1, 2]]))

    for module, name, fn in (("lvox.io.dicom", "load_dicom", load_dicom),
                             ("lvox.io.formats", "load_volume_file", load_volume_file),
                             ("lvox.io.mesh", "load_mesh", load_mesh)):
        monkeypatch.setitem(sys.modules, module, types.SimpleNamespace(**{name: fn}))
    return calls


def test_each_kind_goes_to_its_reader_with_its_options(sample_files, tmp_path, fake_readers):
    files = {name: path for name, (path, _) in sample_files.items()}
    load(files["ct.dcm"], series="1.2.3")
    load(files["dicom_named.nrrd"])
    load(files["v.nrrd"], downsample=2, storage="float32")
    load(files["v.nii.gz"])
    load(files["m.ply"])
    folder = tmp_path / "series"
    folder.mkdir()
    shutil.copy(files["ct.dcm"], folder / "1.dcm")
    load(folder, downsample=3)
    assert fake_readers == [
        ("dicom", "ct.dcm", {"series": "1.2.3", "downsample": 1, "storage": None}),
        ("dicom", "dicom_named.nrrd", {"series": None, "downsample": 1, "storage": None}),
        ("volume", "v.nrrd", {"downsample": 2, "storage": "float32"}),
        ("volume", "v.nii.gz", {"downsample": 1, "storage": None}),
        ("mesh", "m.ply", {}),
        ("dicom", "series", {"series": None, "downsample": 3, "storage": None}),
    ]


@pytest.mark.parametrize("name, options, named, reader", [
    ("v.npy", {"dims": (2, 2, 2)}, "'dims'", "load_volume_file takes downsample, storage, memory_limit"),
    ("m.obj", {"downsample": 2, "storage": "int16"}, "options 'downsample', 'storage' do not apply to meshes",
     "load_mesh takes no options"),
    ("ct.dcm", {"dtype": "int16"}, "'dtype'", "load_dicom takes series"),
    ("v.raw", {"dims": (2, 2, 2), "series": "1"}, "option 'series' does not apply to raw files", "load_raw takes dims"),
])
def test_options_the_reader_does_not_take_are_named(sample_files, fake_readers, name, options, named, reader):
    path = sample_files[name][0]
    with pytest.raises(LoadError) as info:
        load(path, **options)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and named in message and reader in message, message
    assert fake_readers == []  # refused before reading


def test_content_under_another_extension_is_refused_with_a_rename_hint(tmp_path, fake_readers):
    nrrd_named_raw = write(tmp_path / "scan.raw", b"NRRD0004\ntype: short\n")
    with pytest.raises(LoadError) as info:
        load(nrrd_named_raw)
    assert "content is nrrd" in str(info.value) and ".nrrd or .nhdr" in str(info.value)
    np.save(tmp_path / "v.npy", np.zeros((2, 2, 2)))
    npy_named_obj = tmp_path / "v.obj"
    (tmp_path / "v.npy").rename(npy_named_obj)
    with pytest.raises(LoadError, match=r"content is npy but the name ends in '.obj'.*\.npy"):
        load(npy_named_obj)
    ply_named_stl = write(tmp_path / "m.stl", "ply\nformat ascii 1.0\n")
    with pytest.raises(LoadError, match=r"content is ply .* \.ply"):
        load(ply_named_stl)
    assert fake_readers == []


def test_missing_reader_module_is_a_load_error(sample_files, monkeypatch):
    monkeypatch.setitem(sys.modules, "lvox.io.dicom", None)  # import fails
    with pytest.raises(LoadError, match="needs lvox.io.dicom.load_dicom"):
        load(sample_files["ct.dcm"][0])


# ------------------------------------------------------------------------------ the real readers


def test_raw_file_and_slice_folder_with_sidecars(tmp_path):
    hu = np.arange(4 * 3 * 2, dtype=np.int16).reshape(4, 3, 2)
    raw = tmp_path / "v.raw"
    raw.write_bytes(hu.astype(">i2").tobytes())
    save_sidecar(raw, dims=(2, 3, 4), endian="big", spacing=(0.5, 0.5, 2))
    v = load(raw)
    np.testing.assert_array_equal(v.hu, hu)
    assert v.spacing.tolist() == [0.5, 0.5, 2.0]
    assert load(raw, downsample=2).dims == (1, 2, 2)
    slices = write_slices(tmp_path / "slices", hu)
    save_sidecar(slices, dims=(2, 3), intercept=-1024)
    np.testing.assert_array_equal(load(slices).hu, hu - 1024)


@pytest.mark.skipif(not reader_available("lvox.io.formats"), reason="lvox.io.formats is not importable")
def test_npy_and_nrrd_through_the_volume_reader(tmp_path):
    hu = np.arange(2 * 3 * 4, dtype=np.int16).reshape(2, 3, 4)
    np.save(tmp_path / "v.npy", hu)
    np.testing.assert_array_equal(load(tmp_path / "v.npy").hu, hu)
    v = load(write_nrrd(tmp_path / "v.nrrd", hu, spacing=(0.5, 0.5, 2.0)))
    assert isinstance(v, Volume) and v.dims == (4, 3, 2)
    np.testing.assert_allclose(v.spacing, [0.5, 0.5, 2.0])
    np.testing.assert_array_equal(v.hu, hu)


def test_obj_through_the_mesh_reader(tmp_path):
    m = load(write(tmp_path / "quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"))
    assert isinstance(m, Mesh) and m.triangle_count == 2


@pytest.mark.skipif(not reader_available("lvox.io.dicom"), reason="lvox.io.dicom is not importable")
def test_dicom_file_through_the_dicom_reader(tmp_path):
    renamed = tmp_path / "slice.nrrd"
    shutil.copy(ct_small(), renamed)
    v = load(renamed)
    assert isinstance(v, Volume) and v.dims == (128, 128, 1)


# ------------------------------------------------------------------------------ scenes naming files


def scene_for(tmp_path: Path, source: dict, vol: Volume) -> lvox.Scene:
    """An 8x6 scene looking at the volume's centre, lit from above, with ``source`` as its volume."""
    lo, hi = vol.world_bounds()
    centre = ((lo + hi) / 2).tolist()
    far = float(np.max(hi - lo)) * 3
    doc = {"lvox_scene": 1, "film": {"width": 8, "height": 6},
           "camera": {"position": [centre[0], centre[1], centre[2] + far], "look_at": centre},
           "lights": [{"type": "directional", "direction": [0, -1, -1], "intensity": 3}],
           "volumes": [{"source": source, "transfer_function": "bone"}],
           "integrator": {"name": "direct", "settings": {"spp": 1}}}
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(doc))
    return lvox.Scene.load(path)


def assert_renders_the_volume(scene: lvox.Scene) -> None:
    result = lvox.render(scene, width=8, height=6, spp=1)
    assert result.image.shape == (6, 8, 3) and np.isfinite(result.image).all()
    assert result.aovs["alpha"].max() > 0  # the volume is in view
    assert result.image.max() > 0


def bone_cube(n: int = 12) -> np.ndarray:
    hu = np.full((n, n, n), -1000, np.int16)
    hu[2:-2, 2:-2, 2:-2] = 1200
    return hu


@pytest.mark.skipif(not reader_available("lvox.io.formats"), reason="lvox.io.formats is not importable")
def test_scene_naming_a_nrrd_renders(tmp_path):
    path = write_nrrd(tmp_path / "cube.nrrd", bone_cube(), spacing=(2.0, 2.0, 2.0))
    scene = scene_for(tmp_path, {"kind": "file", "path": "cube.nrrd", "storage": "float32"}, load(path))
    assert_renders_the_volume(scene)


def test_scene_naming_a_dicom_folder_renders(tmp_path):
    try:
        from datasets_synthetic.dicom_series import write_ct_series
    except ImportError as e:
        pytest.skip(f"datasets_synthetic.dicom_series.write_ct_series is not available yet: {e}")
    if not reader_available("lvox.io.dicom"):
        pytest.skip("lvox.io.dicom is not importable")
    write_ct_series(tmp_path / "ct", bone_cube(), spacing=(2.0, 2.0, 2.0))
    scene = scene_for(tmp_path, {"kind": "file", "path": "ct"}, load(tmp_path / "ct"))
    assert_renders_the_volume(scene)
    downsampled = scene_for(tmp_path, {"kind": "file", "path": "ct", "downsample": 2}, load(tmp_path / "ct"))
    assert_renders_the_volume(downsampled)


@pytest.mark.parametrize("source", [
    {"kind": "file", "path": "cube.raw"},
    {"kind": "raw", "path": "cube.raw"},
    {"kind": "raw", "path": "cube.raw", "downsample": 2, "storage": "int16"},
], ids=["file-source", "raw-source", "raw-source-downsampled"])
def test_scene_naming_a_raw_with_sidecar_renders(tmp_path, source):
    raw = tmp_path / "cube.raw"
    raw.write_bytes((bone_cube() + 1024).astype(">u2").tobytes())
    save_sidecar(raw, dims=(12, 12, 12), dtype="uint16", endian="big", spacing=(2, 2, 2), intercept=-1024)
    scene = scene_for(tmp_path, source, load(raw))
    assert_renders_the_volume(scene)


def test_raw_source_fields_override_the_sidecar(tmp_path):
    from lvox._assemble import load_volume

    raw = tmp_path / "cube.raw"
    raw.write_bytes(bone_cube().astype("<i2").tobytes())
    save_sidecar(raw, dims=(12, 12, 12), spacing=(2, 2, 2))
    scene = scene_for(tmp_path, {"kind": "raw", "path": "cube.raw", "spacing": [1, 1, 3], "outside_value": 1200},
                      load(raw))
    vol = load_volume(scene, scene.volumes[0], 0)
    assert vol.spacing.tolist() == [1.0, 1.0, 3.0] and int(vol.hu.max()) == -1000


def test_scene_file_source_mistakes(tmp_path):
    from lvox._assemble import assemble

    write(tmp_path / "tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    vol = Volume.from_spacing(np.zeros((2, 2, 2), np.int16))
    scene = scene_for(tmp_path, {"kind": "file", "path": "tri.obj"}, vol)
    with pytest.raises(SceneError, match=r"volumes\[0\].*'tri.obj' holds a mesh, not a volume"):
        assemble(scene)
    doc = json.loads((tmp_path / "scene.json").read_text())
    doc["volumes"] = []
    doc["meshes"] = [{"source": {"kind": "file", "path": "tri.obj", "downsample": 2}}]
    (tmp_path / "scene.json").write_text(json.dumps(doc))
    with pytest.raises(SceneError, match=r"meshes\[0\].*downsample apply to volumes"):
        assemble(lvox.Scene.load(tmp_path / "scene.json"))
    np.save(tmp_path / "v.npy", np.zeros((2, 2, 2), np.int16))
    scene = scene_for(tmp_path, {"kind": "file", "path": "v.npy", "series": "1.2.3"}, vol)
    with pytest.raises(LoadError, match="option 'series' does not apply"):
        assemble(scene)
