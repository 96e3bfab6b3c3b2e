"""Bad input never hangs, never eats memory, never leaks a traceback: one regression test per class
of defect a fuzzing pass found (issue 15). Each case must end in an lvox error (or warning) that
names the file and the field, within seconds and within the memory guard."""

from __future__ import annotations

import json
import os
import sys
import types
import warnings

import numpy as np
import pytest

import lvox
from lvox import cli
from lvox.errors import LoadError, LvoxError, LvoxWarning, MemoryLimitError, SceneError, SettingsError
from lvox.scene import Scene

pydicom = pytest.importorskip("pydicom")
from datasets_synthetic import write_ct_series  # noqa: E402

pytestmark = pytest.mark.timeout(60)  # a hang is a failure, not a stuck suite

SMALL = {"lvox_scene": 1, "film": {"width": 8, "height": 6},
         "camera": {"position": [0, 0, 100], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov_y": 40},
         "lights": [{"type": "point", "position": [0, 50, 50], "intensity": 1000}],
         "volumes": [{"source": {"kind": "generator", "name": "homogeneous_box",
                                 "params": {"size": [8, 8, 8], "spacing": [4, 4, 4]}},
                      "transfer_function": "skin_and_bone"}],
         "integrator": {"name": "direct"}, "seed": 1}


def _scene(**changes) -> dict:
    d = json.loads(json.dumps(SMALL))
    for key, value in changes.items():
        target, *path = key.split("__")
        node = d
        for part in [target, *path][:-1]:
            node = node[int(part)] if part.isdigit() else node[part]
        last = [target, *path][-1]
        node[int(last) if last.isdigit() else last] = value
    return d


def _write(tmp_path, name: str, data) -> str:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(p)


def _run_cli(args, capsys) -> tuple[int, str]:
    rc = cli.main(args)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return rc, err


# ---------------------------------------------------------------------------------------------
# 1. Declared counts the data cannot hold


def test_ply_with_a_huge_vertex_count_is_refused_at_once(tmp_path, capsys):
    p = tmp_path / "h.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\n"
                 "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                 "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    rc, err = _run_cli(["info", str(p)], capsys)
    assert rc == 1 and "h.ply" in err and "1000000000000 'vertex' records" in err


def test_ply_element_without_properties_and_a_huge_count_is_not_walked(tmp_path):
    from lvox.io.mesh import load_mesh

    p = tmp_path / "junk.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                 "element junk 1000000000000\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                 "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    try:
        mesh = load_mesh(p)
    except LoadError as e:  # refusing it is as good as reading it; hanging is not
        assert "junk.ply" in str(e)
    else:
        assert mesh.triangle_count == 1


@pytest.mark.parametrize("damage", [b"comment seed\x0belement vertex 3\n", b"comment seed\nelement vertex 3\n"])
def test_ply_header_lines_end_at_newlines_only_as_for_vtk(tmp_path, damage):
    # A vertical tab is a line break to str.splitlines() but not to VTK: the two must read the same header
    # (the mismatch let a file through that crashed VTK).
    import struct

    from lvox.io.mesh import load_mesh

    p = tmp_path / "v.ply"
    p.write_bytes(b"ply\nformat binary_little_endian 1.0\n" + damage + b"property float x\nproperty float y\n"
                  b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                  + struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<B3i", 3, 0, 1, 2))
    if b"\x0b" in damage:
        with pytest.raises(LoadError, match="header line 4 'property float x' is not valid PLY"):
            load_mesh(p)
    else:
        assert load_mesh(p).triangle_count == 1


def _one_slice(tmp_path, name="frames"):
    folder = tmp_path / name
    write_ct_series(folder, np.zeros((1, 4, 4), np.int16))
    return folder, next(folder.iterdir())


def test_dicom_number_of_frames_beyond_the_pixel_data_is_refused_before_any_frame_is_built(tmp_path):
    from lvox.io.dicom import load_dicom

    folder, f = _one_slice(tmp_path)
    ds = pydicom.dcmread(f)
    ds.NumberOfFrames = 10**9
    ds.save_as(f)
    with pytest.raises(LoadError, match=r"NumberOfFrames is 1000000000 but the pixel data \(32 bytes\) hold 1"):
        load_dicom(f)  # named explicitly: an error
    with pytest.warns(LvoxWarning, match="NumberOfFrames"), pytest.raises(LoadError, match="no readable DICOM"):
        load_dicom(folder)  # found in a folder: skipped, and the error says why nothing was left


# ---------------------------------------------------------------------------------------------
# 2. Paths that are not regular files: FIFOs, devices, /dev/stdin


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs os.mkfifo (POSIX)")
def test_fifo_named_like_a_slice_is_skipped_with_a_warning(tmp_path):
    from lvox.io.dicom import load_dicom

    folder = tmp_path / "series"
    write_ct_series(folder, np.zeros((3, 4, 4), np.int16))
    os.mkfifo(folder / "z.dcm")
    with pytest.warns(LvoxWarning, match=r"skipped z.dcm: a FIFO \(named pipe\), not a regular file"):
        vol = load_dicom(folder)
    assert vol.dims == (4, 4, 3)
    with pytest.raises(LoadError, match="is a FIFO"):
        load_dicom(folder / "z.dcm")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs os.mkfifo (POSIX)")
@pytest.mark.parametrize("command", ["info", "render"])
def test_fifo_as_a_scene_file_is_refused(tmp_path, capsys, command):
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    args = [command, str(fifo)] + (["-o", str(tmp_path / "x.png")] if command == "render" else [])
    rc, err = _run_cli(args, capsys)
    assert rc == 1 and "fifo.json: is a FIFO (named pipe), not a regular file" in err


def test_dev_stdin_and_dev_zero_are_refused(tmp_path, capsys):
    rc, err = _run_cli(["info", "/dev/stdin"], capsys)
    assert rc == 1 and "/dev/stdin" in err
    path = _write(tmp_path, "tf.json", _scene(volumes__0__transfer_function={"file": "/dev/zero"}))
    with pytest.raises(SceneError, match=r"transfer_function: /dev/zero: is a character device"):
        lvox.render(path)


def test_oversized_scene_file_is_refused_by_its_size(tmp_path, monkeypatch):
    from lvox.io import files

    monkeypatch.setattr(files, "MAX_TEXT_BYTES", 1000)
    path = _write(tmp_path, "big.json", {"lvox_scene": 1, "pad": "x" * 2000})
    with pytest.raises(SceneError, match="more than any scene file can be"):
        Scene.load(path)


# ---------------------------------------------------------------------------------------------
# 3. Nesting that would overflow Python's parser


@pytest.mark.parametrize("text", ["[" * 100000, '{"a":' * 5000 + "1" + "}" * 5000])
def test_deeply_nested_json_is_an_lvox_error(tmp_path, capsys, text):
    path = _write(tmp_path, "d.json", text)
    rc, err = _run_cli(["info", path], capsys)
    assert rc == 1 and "nested more than 200 levels" in err
    with pytest.raises(SceneError, match="nested"):
        Scene.load(path)


def test_brackets_inside_strings_do_not_count_as_nesting():
    from lvox._validation import parse_json

    assert parse_json('{"a": "' + "[" * 1000 + '\\"", "b": [[1]]}', SceneError) == {"a": "[" * 1000 + '"',
                                                                                      "b": [[1]]}


def test_deeply_nested_raw_sidecar_is_an_lvox_error(tmp_path):
    from lvox.io.raw import load_raw

    raw = tmp_path / "v.raw"
    raw.write_bytes(bytes(8))
    (tmp_path / "v.raw.json").write_text("[" * 100000)
    with pytest.raises(LoadError, match="nested"):
        load_raw(raw)


# ---------------------------------------------------------------------------------------------
# 4. The memory guard: film, generated volumes, point cloud


def test_huge_film_is_refused_before_the_core_allocates(tmp_path, monkeypatch):
    monkeypatch.setenv("LVOX_MEMORY_LIMIT", str(10**9))
    scene = Scene.from_dict(_scene(film={"width": 16384, "height": 16384}))
    with pytest.raises(MemoryLimitError, match=r"16384x16384 render \(50.0 GiB for its image and AOVs\) needs about 50.0 GiB, above the memory limit"):
        lvox.render(scene)


def test_film_estimate_is_an_upper_bound_of_what_a_render_holds():
    from lvox.render import film_memory

    # The arrays handed back alone: image, AOVs and variance, float32 (the core holds more).
    result = lvox.render(Scene.from_dict(_scene()), width=64, height=48, spp=1)
    handed_back = sum(a.nbytes for a in [result.image, *result.aovs.values()] if isinstance(a, np.ndarray))
    assert handed_back < film_memory(64, 48) < 20 * handed_back


@pytest.mark.parametrize("name,size", [("homogeneous_box", [1024, 1024, 256]), ("shepp_logan_head", [1024] * 3)])
def test_generated_volumes_go_through_the_memory_guard(monkeypatch, name, size):
    monkeypatch.setenv("LVOX_MEMORY_LIMIT", str(10**8))
    scene = Scene.from_dict(_scene(volumes__0__source={"kind": "generator", "name": name, "params": {"size": size}}))
    with pytest.raises(MemoryLimitError, match=rf"generator '{name}' .* above the memory limit"):
        lvox.render(scene)


def test_point_cloud_beyond_the_budget_is_refused_before_it_is_built(monkeypatch):
    monkeypatch.setenv("LVOX_MEMORY_LIMIT", str(60 * 2**20))
    scene = Scene.from_dict(_scene(volumes__0__source__params={"size": [48, 48, 48], "spacing": [1, 1, 1], "hu": 500},
                                   volumes__0__transfer_function="bone"))
    with pytest.raises(MemoryLimitError, match=r"pcbex: the point cloud needs \d+ lvoxels .* raise lvoxel_size"):
        lvox.render(scene, "pcbex", spp=1, lvoxel_size=0.5, lvoxel_min_size=0.25, lvoxel_max_optical_size=0.01,
                    lvoxel_footprint=0.0)
    # The same scene with the default cloud fits and renders.
    assert np.isfinite(lvox.render(scene, "pcbex", spp=1).image).all()


def test_surfels_beyond_the_budget_are_refused(monkeypatch):
    monkeypatch.setenv("LVOX_MEMORY_LIMIT", str(8 * 2**20))
    scene = Scene.from_dict({**_scene(), "volumes": [],
                             "meshes": [{"source": {"kind": "generator", "name": "box", "params": {"size": [50, 50, 50]}}}]})
    with pytest.raises(MemoryLimitError, match="surfels .* raise surfel_radius"):
        lvox.render(scene, "pcb", spp=1, surfel_radius=0.01)


def test_mesh_and_image_files_go_through_the_memory_guard(tmp_path, monkeypatch):
    from lvox.io.image import read_image, write_image
    from lvox.io.mesh import load_mesh

    obj = tmp_path / "m.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n" * 50)
    png = write_image(tmp_path / "i.png", np.zeros((64, 64, 3), np.float32))
    monkeypatch.setenv("LVOX_MEMORY_LIMIT", "4000")
    with pytest.raises(LoadError, match=r"m.obj: reading this .* mesh needs about .* above the memory limit"):
        load_mesh(obj)
    with pytest.raises(LoadError, match=r"i.png: a 64x64 image of 3 channels needs .* above the memory limit"):
        read_image(png)
    monkeypatch.setenv("LVOX_MEMORY_LIMIT", str(10**9))
    assert load_mesh(obj).triangle_count == 50 and read_image(png)[0].shape == (64, 64, 3)


# ---------------------------------------------------------------------------------------------
# 5. Values the core would refuse are refused by the model first, naming the field


@pytest.mark.parametrize("change,field", [
    ({"lights__0__intensity": 1e300}, "lights[0].intensity"),
    ({"camera__fov_y": 1e-10}, "camera.fov_y"),
    ({"lights": [{"type": "spot", "position": [0, 50, 50], "direction": [0, -1, -1], "cone_angle": 1e-300}]},
     "lights[0].cone_angle"),
    ({"camera__position": [0, 0, 2.0**64]}, "camera.position[2]"),
    ({"camera__up": [0, 0, 1e-300]}, "camera"),
    ({"volumes__0__transform": {"matrix": [[1e-300, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}},
     "volumes[0].transform.matrix"),
    ({"volumes__0__transform": {"scale": 1e-7}}, "volumes[0].transform"),
    ({"background": [1e300, 0, 0]}, "background[0]"),
])
def test_values_beyond_the_cores_range_are_scene_errors_naming_the_field(tmp_path, capsys, change, field):
    path = _write(tmp_path, "s.json", _scene(**change))
    rc, err = _run_cli(["render", path, "-o", str(tmp_path / "x.png"), "--quiet"], capsys)
    assert rc == 1 and field in err, err
    assert not (tmp_path / "x.png").exists()


def test_tiny_but_valid_directions_are_normalised_before_the_core(tmp_path):
    scene = Scene.from_dict(_scene(lights=[{"type": "directional", "direction": [0, -1e-300, -1e-300],
                                            "intensity": 2}], camera__up=[0, 1e-200, 0]))
    assert lvox.render(scene, spp=1).image.max() > 0


def test_too_many_threads_is_a_settings_error(tmp_path, capsys):
    path = _write(tmp_path, "s.json", _scene())
    rc, err = _run_cli(["render", path, "-o", str(tmp_path / "x.png"), "--threads", "100000"], capsys)
    assert rc == 1 and "threads must be in [0, 1024]" in err
    with pytest.raises(SettingsError):
        lvox.render(path, threads=100000)


def test_a_core_value_error_is_translated_naming_the_entry():
    from lvox._assemble import _core_call

    scene = Scene.from_dict(_scene())
    with pytest.raises(SceneError, match=r"lights\[3\] \(point\): light intensity must be finite"):
        with _core_call(scene, "lights[3] (point)"):
            raise ValueError("light intensity must be finite and >= 0")


# ---------------------------------------------------------------------------------------------
# 6. Header values out of any plausible range


def test_dicom_slice_thickness_of_1e308_is_refused_naming_the_field(tmp_path):
    from lvox.io.dicom import load_dicom

    folder, f = _one_slice(tmp_path, "thick")
    ds = pydicom.dcmread(f)
    ds.SliceThickness = 1e308
    ds.save_as(f)
    with pytest.raises(LoadError, match=r"slice_0000.dcm: SliceThickness: got 1e\+308, expected a length up to"):
        load_dicom(folder)


def test_dicom_rescale_intercept_of_1e30_is_refused_naming_the_field(tmp_path):
    from lvox.io.dicom import load_dicom

    folder = tmp_path / "intercept"
    write_ct_series(folder, np.zeros((2, 4, 4), np.int16))
    for f in folder.iterdir():
        ds = pydicom.dcmread(f)
        ds.RescaleIntercept = 1e30
        ds.save_as(f)
    with pytest.raises(LoadError, match=r"RescaleIntercept: got 1e\+30, expected a number within"):
        load_dicom(folder)


def test_volume_spacing_must_stay_finite_in_float32():
    from lvox.volume import Volume

    with pytest.raises(LoadError, match="beyond 1e\\+06"):
        Volume.from_spacing(np.zeros((2, 2, 2), np.int16), (1.0, 1.0, 1e300))
    with pytest.raises(LoadError, match="singular"):
        Volume(np.zeros((2, 2, 2), np.int16), np.diag([1.0, 1.0, 1e-7, 1.0]))
    # A fine grid is not singular.
    assert Volume.from_spacing(np.zeros((2, 2, 2), np.int16), (0.01, 0.01, 0.01)).spacing[0] == pytest.approx(0.01)


# ---------------------------------------------------------------------------------------------
# 7. The command line: nothing written on interrupt, outputs named, Ctrl-C at start-up


def test_interrupted_demo_with_save_scene_writes_nothing(tmp_path, monkeypatch, capsys):
    render_module = sys.modules["lvox.render"]

    def interrupted(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(render_module, "render", interrupted)
    rc, err = _run_cli(["demo", "--out", str(tmp_path / "d"), "--save-scene", str(tmp_path / "s.json")], capsys)
    assert rc == 130 and "nothing was written" in err
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_names_the_output_not_its_temporary_name(tmp_path, monkeypatch, capsys):
    from lvox.errors import ImageWriteError
    from lvox.render import RenderResult

    def refuse(self, path, **_k):
        raise ImageWriteError("cannot write: Permission denied", path=path)

    monkeypatch.setattr(RenderResult, "save", refuse)
    path = _write(tmp_path, "s.json", _scene())
    rc, err = _run_cli(["render", path, "-o", str(tmp_path / "out.png"), "--quiet"], capsys)
    assert rc == 1 and f"{tmp_path / 'out.png'}: cannot write" in err and ".tmp-" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_ctrl_c_while_lvox_is_imported_ends_quietly_with_130(monkeypatch, capsys):
    import lvox_cli

    class Interrupting(types.ModuleType):
        def __getattr__(self, name):
            raise KeyboardInterrupt

    monkeypatch.setitem(sys.modules, "lvox.cli", Interrupting("lvox.cli"))
    assert lvox_cli.main(["info", "x"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "lvox: interrupted; nothing was written"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs os.mkfifo (POSIX)")
def test_lvox_warnings_print_as_one_line(tmp_path, capsys):
    folder = tmp_path / "series"
    write_ct_series(folder, np.zeros((2, 4, 4), np.int16))
    os.mkfifo(folder / "junk.dcm")
    path = _write(tmp_path, "s.json", _scene(volumes__0__source={"kind": "file", "path": str(folder)}))
    with warnings.catch_warnings():
        warnings.simplefilter("default", LvoxWarning)  # shown, as on a user's terminal
        rc, err = _run_cli(["render", path, "-o", str(tmp_path / "x.png"), "--quiet"], capsys)
    assert rc == 0
    assert "lvox: warning: skipped junk.dcm" in err and "LvoxWarning" not in err


def test_every_error_above_is_an_lvox_error():
    # The classes the CLI catches: nothing above may escape as a plain Python exception.
    for cls in (LoadError, SceneError, SettingsError, MemoryLimitError):
        assert issubclass(cls, LvoxError)
