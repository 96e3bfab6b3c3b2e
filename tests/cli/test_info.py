"""``lvox info PATH`` on data files and folders (raw with sidecar, DICOM, volume files, meshes),
on scene files, and on paths that are missing or unknown."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lvox.cli import main
from lvox.io.raw import save_sidecar


def run_lvox(cwd: Path, *args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lvox", *map(str, args)], cwd=cwd, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=120)


def write_raw_with_sidecar(folder: Path) -> Path:
    hu = np.full((6, 5, 4), -1000, np.int16)
    hu[2:4, 1:4, 1:3] = 700
    raw = folder / "cube.raw"
    raw.write_bytes((hu + 1024).astype(">i2").tobytes())
    save_sidecar(raw, dims=(4, 5, 6), endian="big", spacing=(0.5, 0.5, 2.0), origin=(10, 0, 0), intercept=-1024)
    return raw


def test_info_on_a_raw_file_with_sidecar(tmp_path, capsys):
    raw = write_raw_with_sidecar(tmp_path)
    assert main(["info", str(raw)]) == 0
    out = capsys.readouterr().out
    assert f"{raw}: raw volume (raw, recognised by its extension)" in out
    assert "dims 4x5x6, int16 voxels, spacing (0.5, 0.5, 2) mm" in out
    assert "world box (9.75, -0.25, -1) .. (11.75, 2.25, 11) mm" in out
    assert "HU -1000..700" in out
    assert "bytes 240 (0.0 MiB)" in out
    assert "stored int16 big endian, x_fastest, header offset 0, HU = stored * 1 - 1024" in out
    assert f"sidecar {raw}.json" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cube.raw", "cube.raw.json"]  # info writes nothing


def test_info_on_the_sidecar_itself_describes_its_raw(tmp_path, capsys):
    raw = write_raw_with_sidecar(tmp_path)
    assert main(["info", str(raw) + ".json"]) == 0
    assert "dims 4x5x6" in capsys.readouterr().out


def test_info_on_a_scene_keeps_the_scene_report(tmp_path, capsys):
    write_raw_with_sidecar(tmp_path)
    scene = {"lvox_scene": 1, "film": {"width": 16, "height": 12},
             "camera": {"position": [0, 0, 50], "look_at": [0, 0, 0]},
             "lights": [{"type": "point", "position": [0, 20, 0], "intensity": 10}],
             "volumes": [{"name": "cube", "source": {"kind": "raw", "path": "cube.raw"}, "transfer_function": "bone"}]}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    assert main(["info", str(tmp_path / "scene.json")]) == 0
    out = capsys.readouterr().out
    assert "film 16x12; integrator direct" in out
    assert "light point: color [1.0, 1.0, 1.0] x intensity 10.0" in out
    assert re.search(r"volume 'cube': 4x5x6 int16 voxels, spacing \(0.5, 0.5, 2\) mm, HU -1000..700", out), out
    assert "memory estimate for a render:" in out


def test_info_on_a_missing_path_exits_1(tmp_path, capsys):
    assert main(["info", str(tmp_path / "missing.raw")]) == 1
    assert "no such file or folder" in capsys.readouterr().err
    res = run_lvox(tmp_path, "info", "nothing-here")
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert "lvox: error: nothing-here: no such file or folder" in res.stderr
    res = run_lvox(tmp_path, "info", "missing.json")
    assert res.returncode == 1 and "no such scene file" in res.stderr


def test_info_on_an_unknown_file_lists_the_supported_kinds(tmp_path):
    (tmp_path / "notes.txt").write_text("hello\n")
    res = run_lvox(tmp_path, "info", "notes.txt")
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert "notes.txt" in res.stderr and "DICOM" in res.stderr and ".nrrd" in res.stderr and ".obj" in res.stderr


def test_info_on_a_raw_without_sidecar_lists_candidate_dims(tmp_path):
    with open(tmp_path / "scan.raw", "wb") as f:
        f.truncate(256 * 256 * 180 * 2)
    res = run_lvox(tmp_path, "info", "scan.raw")
    assert res.returncode == 1 and "256x256x180" in res.stderr and "save_sidecar" in res.stderr


def test_info_on_a_dicom_folder_lists_series_and_no_patient_data(tmp_path, capsys):
    pydicom = pytest.importorskip("pydicom")
    pytest.importorskip("lvox.io.dicom")
    from pydicom.data import get_testdata_file

    source = Path(get_testdata_file("CT_small.dcm"))
    folder = tmp_path / "ct"
    folder.mkdir()
    shutil.copy(source, folder / "IM1")
    ds = pydicom.dcmread(source)
    assert main(["info", str(folder)]) == 0
    out = capsys.readouterr().out
    assert f"{folder}: DICOM (dicom folder, recognised by its content)" in out
    assert "1 series:" in out and f"series {ds.SeriesInstanceUID}: CT" in out and "128x128x1" in out
    assert "dims 128x128x1" in out and "HU " in out and "world box" in out
    if "WindowCenter" in ds:
        assert "window center" in out
    for private in (str(ds.PatientName), str(ds.get("PatientID", "")), str(ds.get("PatientBirthDate", ""))):
        if private:
            assert private not in out, private
    # --series picks a series; an unknown UID is an error naming the available ones.
    assert main(["info", str(folder), "--series", ds.SeriesInstanceUID]) == 0
    capsys.readouterr()
    assert main(["info", str(folder), "--series", "9.9.9"]) == 1
    assert "9.9.9" in capsys.readouterr().err


def test_info_on_a_synthetic_series_shows_the_window(tmp_path, capsys):
    try:
        from datasets_synthetic.dicom_series import write_ct_series
    except ImportError as e:
        pytest.skip(f"datasets_synthetic.dicom_series.write_ct_series is not available yet: {e}")
    pytest.importorskip("lvox.io.dicom")
    write_ct_series(tmp_path / "ct", np.full((3, 4, 5), 40, np.int16), spacing=(0.5, 0.5, 2.0), window=(40, 400),
                    description="synthetic head")
    assert main(["info", str(tmp_path / "ct")]) == 0
    out = capsys.readouterr().out
    assert "CT 'synthetic head', 5x4x3" in out
    assert "window center 40, width 400" in out
    assert "dims 5x4x3" in out and "HU 40..40" in out


def test_info_on_a_mesh_and_on_a_volume_file(tmp_path, capsys):
    obj = tmp_path / "tri.obj"
    obj.write_text("v 0 0 0\nv 2 0 0\nv 0 3 0\nv 5 5 5\nf 1 2 3\nf 1 1 2\n")
    assert main(["info", str(obj)]) == 0
    out = capsys.readouterr().out
    assert "mesh (obj, recognised by its extension)" in out and "1 triangles" in out
    assert "bounds (0, 0, 0) .. (5, 5, 5)" in out
    assert "degenerate" in out
    np.save(tmp_path / "v.npy", np.arange(8, dtype=np.int16).reshape(2, 2, 2))
    assert main(["info", str(tmp_path / "v.npy")]) == 0
    out = capsys.readouterr().out
    assert "volume file (npy, recognised by its content)" in out and "dims 2x2x2" in out and "HU 0..7" in out


def test_info_series_option_on_other_data_is_refused(tmp_path, capsys):
    raw = write_raw_with_sidecar(tmp_path)
    assert main(["info", str(raw), "--series", "1.2"]) == 1
    assert "--series applies to DICOM" in capsys.readouterr().err
