"""Scene files: every mistake is a SceneError naming the file, the field and the bad value or the
expectation; valid scenes round-trip through save/load; data named by a scene is checked at
assemble time with messages that say how to fix it."""

from __future__ import annotations

import copy
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

import lvox
from lvox._assemble import assemble

# A small valid scene: every section the mistakes below need is present. The raw file it names is
# not read when the scene is loaded (only at assemble time), so it need not exist for validation.
BASE = {
    "lvox_scene": 1,
    "film": {"width": 8, "height": 6},
    "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov_y": 40},
    "lights": [{"type": "point", "position": [0, 5, 0], "intensity": 100}],
    "meshes": [{"source": {"kind": "generator", "name": "box", "params": {"size": [1, 1, 1]}}}],
    "volumes": [{"source": {"kind": "raw", "path": "head.raw", "dims": [2, 2, 2], "dtype": "int16"},
                 "transfer_function": "bone"}],
    "integrator": {"name": "direct", "settings": {"spp": 2}},
    "seed": 7,
}


def _set(keys, value):
    def mutate(doc):
        node = doc
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return mutate


def _del(keys):
    def mutate(doc):
        node = doc
        for k in keys[:-1]:
            node = node[k]
        del node[keys[-1]]
    return mutate


def _write(tmp_path: Path, mutate=None, text: str | None = None) -> Path:
    path = tmp_path / "scene.json"
    if text is None:
        doc = copy.deepcopy(BASE)
        mutate(doc)
        text = json.dumps(doc, indent=2)
    path.write_text(text, encoding="utf-8")
    return path


# (id, mutation or raw text, field path that must appear as 'FIELD: ', substrings naming the bad
# value or the expectation, marks)
CASES = [
    ("missing-format-tag", _del(["lvox_scene"]), "lvox_scene", ["required field is missing"], ()),
    ("newer-version", _set(["lvox_scene"], 2), "lvox_scene", ["version 2", "newer lvox"], ()),
    ("not-json-syntax-error",
     '{\n  "lvox_scene": 1,\n  "camera": {"position": [0, 0, 5],, "look_at": [0, 0, 0]}\n}',
     None, ["line 3, column 36", "invalid JSON"], ()),
    ("json-list-not-object", '[{"lvox_scene": 1}]', None, ["expected a JSON object", "list"], ()),
    ("missing-camera", _del(["camera"]), "camera", ["required field is missing"], ()),
    ("fov-too-wide", _set(["camera", "fov_y"], 200), "camera.fov_y", ["less than 180", "200"], ()),
    ("fov-zero", _set(["camera", "fov_y"], 0), "camera.fov_y", ["greater than or equal to 0.001", "got 0"], ()),
    ("look-at-equals-position", _set(["camera", "look_at"], [0, 0, 5]), "camera",
     ["equals position", "[0.0, 0.0, 5.0]"], ()),
    ("up-parallel-to-view", _set(["camera", "up"], [0, 0, 2]), "camera",
     ["parallel to the view direction", "[0.0, 0.0, 2.0]"], ()),
    ("negative-film-width", _set(["film", "width"], -4), "film.width", ["greater than or equal to 1", "-4"], ()),
    ("film-width-not-integer", _set(["film", "width"], "wide"), "film.width", ["valid integer", "'wide'"], ()),
    ("unknown-top-level-field-typo", lambda d: d.update(ligths=[]), "ligths", ["unknown field", "spelling"], ()),
    ("unknown-light-type", _set(["lights", 0, "type"], "laser"), "lights[0]",
     ["'laser'", "'point'", "'spot'", "'directional'", "'quad'"], ()),
    ("negative-light-intensity", _set(["lights", 0, "intensity"], -1), "lights[0].intensity",
     ["greater than or equal to 0", "-1"], ()),
    ("quad-light-parallel-edges",
     _set(["lights", 0], {"type": "quad", "corner": [0, 1, 0], "edge_u": [1, 0, 0], "edge_v": [2, 0, 0]}),
     "lights[0]", ["parallel", "[1.0, 0.0, 0.0]", "[2.0, 0.0, 0.0]"], ()),
    ("mesh-albedo-above-1", _set(["meshes", 0, "albedo"], [0.5, 1.5, 0.5]), "meshes[0].albedo[1]",
     ["less than or equal to 1", "1.5"], ()),
    ("unknown-generator", _set(["meshes", 0, "source", "name"], "teapot"), "meshes[0].source.name",
     ["'teapot'", "available", "box", "quad"], ()),
    ("mesh-source-missing-kind", _del(["meshes", 0, "source", "kind"]), "meshes[0].source", ["'kind'"], ()),
    ("mesh-source-bad-kind", _set(["meshes", 0, "source", "kind"], "raw"), "meshes[0].source",
     ["'raw'", "'generator'", "'file'"], ()),
    ("raw-dtype-int12", _set(["volumes", 0, "source", "dtype"], "int12"), "volumes[0].source.dtype",
     ["'int12'", "'int16'", "'float32'"], ()),
    ("raw-dims-zero", _set(["volumes", 0, "source", "dims"], [2, 0, 2]), "volumes[0].source.dims[1]",
     ["greater than or equal to 1", "got 0"], ()),
    ("unknown-tf-preset", _set(["volumes", 0, "transfer_function"], "bones"), "volumes[0].transfer_function",
     ["'bones'", "bone", "soft_tissue", "lung", "skin"], ()),
    ("inline-tf-unsorted-hu",
     _set(["volumes", 0, "transfer_function"],
          {"opacity": [[100, 0], [0, 1]], "color": [[0, 1, 1, 1]], "density_scale": 1}),
     "volumes[0].transfer_function.opacity", ["sorted"],
     ()),
    ("transform-matrix-and-translate",
     _set(["meshes", 0, "transform"], {"matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                                       "translate": [1, 0, 0]}),
     "meshes[0].transform", ["not both", "'matrix'"], ()),
    ("transform-non-affine-matrix",
     _set(["meshes", 0, "transform"], {"matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]}),
     "meshes[0].transform.matrix", ["[0, 0, 0, 1]", "affine"], ()),
    ("phase-g-one", _set(["volumes", 0, "phase_g"], 1), "volumes[0].phase_g", ["less than 1", "got 1"], ()),
    ("integrator-foo", _set(["integrator", "name"], "foo"), "integrator.name", ["'foo'", "available: direct, mc, pcb, pcbex"], ()),
    ("unknown-setting-spp2", _set(["integrator", "settings"], {"spp2": 4}), "integrator",
     ["'spp2'", "spp", "step_size", "light_samples"], ()),
    ("setting-out-of-range-spp-0", _set(["integrator", "settings"], {"spp": 0}), "integrator",
     ["spp", "[1, 1048576]", "got 0"], ()),
    ("setting-wrong-type", _set(["integrator", "settings"], {"spp": "many"}), "integrator",
     ["spp must be an integer", "'many'"], ()),
    ("negative-seed", _set(["seed"], -1), "seed", ["greater than or equal to 0", "-1"], ()),
    ("format-tag-true", _set(["lvox_scene"], True), "lvox_scene", ["True"],
     ()),
]


@pytest.mark.parametrize(
    "mistake, field, expected",
    [pytest.param(m, f, e, id=i, marks=marks) for i, m, f, e, marks in CASES],
)
def test_scene_mistake_is_reported(tmp_path, mistake, field, expected):
    path = _write(tmp_path, text=mistake) if isinstance(mistake, str) else _write(tmp_path, mistake)
    with pytest.raises(lvox.SceneError) as info:
        lvox.Scene.load(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message  # (a) the file
    assert info.value.path == str(path)
    if field is not None:  # (b) the field path, as a whole 'FIELD: ' (not a prefix of another path)
        assert re.search(rf"(^|\s){re.escape(field)}: ", message.split(": ", 1)[1]), message
    for text in expected:  # (c) the bad value or the expectation
        assert text in message, f"{text!r} not in {message!r}"


def test_distinct_mistakes_are_many():
    ids = [i for i, *_ in CASES]
    assert len(set(ids)) == len(ids) >= 14


# Fields inside tagged unions (lights, sources): the path prefix, the leaf and the value each
# appear, whichever member of the union reported the problem.
@pytest.mark.parametrize("mistake, prefix, leaf, expected", [
    pytest.param(_set(["lights", 0, "intensity"], -1), "lights[0]", "intensity", ["-1"], id="light-intensity"),
    pytest.param(_set(["lights", 0], {"type": "quad", "corner": [0, 1, 0], "edge_u": [1, 0, 0],
                                      "edge_v": [2, 0, 0]}),
                 "lights[0]", "", ["edge_u", "edge_v", "parallel"], id="quad-edges"),
    pytest.param(_set(["meshes", 0, "source", "name"], "teapot"), "meshes[0].source", "name",
                 ["'teapot'", "box"], id="generator-name"),
    pytest.param(_set(["volumes", 0, "source", "dtype"], "int12"), "volumes[0].source", "dtype",
                 ["'int12'", "'uint8'"], id="raw-dtype"),
    pytest.param(_set(["volumes", 0, "source", "dims"], [2, 0, 2]), "volumes[0].source", "dims[1]",
                 ["got 0"], id="raw-dims"),
    pytest.param(_set(["volumes", 0, "transfer_function"],
                      {"opacity": [[100, 0], [0, 1]], "color": [[0, 1, 1, 1]], "density_scale": 1}),
                 "volumes[0].transfer_function", "", ["opacity", "sorted", "HU 0", "100"], id="inline-tf"),
])
def test_union_member_errors_name_file_field_and_value(tmp_path, mistake, prefix, leaf, expected):
    path = _write(tmp_path, mistake)
    with pytest.raises(lvox.SceneError) as info:
        lvox.Scene.load(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert re.search(rf"{re.escape(prefix)}(\.\w+)?{'.' + re.escape(leaf) if leaf else ''}: ", message), message
    for text in expected:
        assert text in message


def test_base_scene_is_valid(tmp_path):
    scene = lvox.Scene.load(_write(tmp_path, lambda d: None))
    assert scene.camera.fov_y == 40 and scene.lights[0].intensity == 100 and scene.seed == 7


def test_invalid_assignment_raises_scene_error(tmp_path):
    scene = lvox.Scene.load(_write(tmp_path, lambda d: None))
    with pytest.raises(lvox.SceneError) as info:
        scene.seed = -1
    assert "seed" in str(info.value)
    assert scene.seed == 7


def test_several_mistakes_are_all_reported(tmp_path):
    path = _write(tmp_path, lambda d: (d["camera"].update(fov_y=0), d["film"].update(width=0)))
    with pytest.raises(lvox.SceneError) as info:
        lvox.Scene.load(path)
    message = str(info.value)
    assert str(path) in message and "camera.fov_y: " in message and "film.width: " in message


@pytest.mark.parametrize("kind, expected", [
    pytest.param("missing", "no such scene file", id="path-does-not-exist"),
    pytest.param("directory", "is a directory", id="path-is-a-directory"),
    pytest.param("binary", "not a text file", id="not-utf8"),
])
def test_bad_scene_path(tmp_path, kind, expected):
    if kind == "missing":
        path = tmp_path / "nope" / "scene.json"
    elif kind == "directory":
        path = tmp_path / "scenes.json"
        path.mkdir()
    else:
        path = tmp_path / "scene.json"
        path.write_bytes(b"\xff\xfe\x00{")
    with pytest.raises(lvox.SceneError) as info:
        lvox.Scene.load(path)
    assert str(info.value).startswith(f"{path}: ")
    assert expected in str(info.value)


# ----------------------------------------------------------------------------- round trips

# Everything a scene can hold except file paths: lights of every type, transforms, inline transfer
# function, integrator settings.
FULL = {
    "lvox_scene": 1,
    "film": {"width": 33, "height": 17},
    "camera": {"position": [1.5, 2, 300], "look_at": [0, 0.25, 0], "up": [0, 0, 1], "fov_y": 27.5},
    "background": [0.1, 0.2, 0.3],
    "lights": [
        {"type": "point", "position": [0, 500, 0], "intensity": 2.5e5, "color": [1, 0.9, 0.8]},
        {"type": "spot", "position": [0, 1, 0], "direction": [0, -1, 0], "cone_angle": 25},
        {"type": "directional", "direction": [1, -1, 0], "intensity": 3},
        {"type": "quad", "corner": [0, 9, 0], "edge_u": [1, 0, 0], "edge_v": [0, 0, 1], "intensity": 7},
    ],
    "meshes": [
        {"name": "floor", "source": {"kind": "generator", "name": "quad", "params": {"size": [10, 10]}},
         "transform": {"translate": [0, -1, 0], "rotate": [0, 45, 0], "scale": [2, 1, 2]},
         "albedo": [0.5, 0.25, 1], "emission": [0, 0, 0]},
        {"source": {"kind": "generator", "name": "box"},
         "transform": {"matrix": [[2, 0, 0, 1], [0, 2, 0, 2], [0, 0, 2, 3], [0, 0, 0, 1]]}},
    ],
    "volumes": [
        {"name": "phantom", "source": {"kind": "generator", "name": "box"}, "phase_g": -0.3,
         "world_from_voxel": [[0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
         "transfer_function": {"name": "mine", "opacity": [[-100, 0], [200, 0.5]],
                               "color": [[0, 0.2, 0.4, 0.6]], "density_scale": 0.7}},
        {"source": {"kind": "generator", "name": "box"}, "transfer_function": "lung"},
    ],
    "integrator": {"name": "direct", "settings": {"spp": 3, "step_size": 0.25}},
    "seed": 12345,
}


def _listing(folder: Path) -> list[str]:
    return sorted(os.listdir(folder))


def test_valid_scene_round_trips_to_another_folder(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b" / "deeper").mkdir(parents=True)
    p = tmp_path / "a" / "scene.json"
    p.write_text(json.dumps(FULL), encoding="utf-8")
    original = lvox.Scene.load(p)
    p2 = original.save(tmp_path / "b" / "deeper" / "copy.json")
    assert p2 == tmp_path / "b" / "deeper" / "copy.json"
    again = lvox.Scene.load(p2)
    assert again == original
    assert again.to_dict() == original.to_dict()
    assert again.lights[1].falloff_start == pytest.approx(0.75 * 25)
    assert again.volumes[0].transfer_function.density_scale == 0.7
    assert _listing(p2.parent) == ["copy.json"]
    # and the equality is not vacuous
    changed = lvox.Scene.load(p2)
    changed.seed = 1
    assert changed != original


@pytest.fixture
def scene_with_files(tmp_path):
    """A scene in a/ naming a mesh, a raw volume and a transfer-function file by relative paths."""
    data = tmp_path / "a" / "data"
    data.mkdir(parents=True)
    (data / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (data / "vol.raw").write_bytes(np.arange(8, dtype="<i2").tobytes())
    lvox.preset("bone").save(data / "tf.json")
    doc = {
        "lvox_scene": 1,
        "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]},
        "meshes": [{"source": {"kind": "file", "path": "data/tri.obj"}}],
        "volumes": [{"source": {"kind": "raw", "path": "data/vol.raw", "dims": [2, 2, 2]},
                     "transfer_function": {"file": "data/tf.json"}}],
    }
    p = tmp_path / "a" / "scene.json"
    p.write_text(json.dumps(doc))
    return p


def test_relative_paths_are_rebased_when_saved_elsewhere(tmp_path, scene_with_files):
    original = lvox.Scene.load(scene_with_files)
    out = tmp_path / "elsewhere" / "sub"
    out.mkdir(parents=True)
    again = lvox.Scene.load(original.save(out / "moved.json"))

    old_mesh, new_mesh = original.meshes[0].source.path, again.meshes[0].source.path
    old_vol, new_vol = original.volumes[0].source.path, again.volumes[0].source.path
    old_tf, new_tf = original.volumes[0].transfer_function.file, again.volumes[0].transfer_function.file
    for old, new in ((old_mesh, new_mesh), (old_vol, new_vol), (old_tf, new_tf)):
        assert not os.path.isabs(new)
        assert new != old  # rewritten ...
        assert again.resolve(new).exists()
        assert os.path.samefile(again.resolve(new), original.resolve(old))  # ... to the same file
    assert [p.resolve() for p in again.input_paths()] == [p.resolve() for p in original.input_paths()]
    assert _listing(out) == ["moved.json"]
    # and the moved scene still assembles from the new folder
    assert assemble(again).core.stats["triangles"] == 1


def test_relative_paths_unchanged_when_saved_beside(scene_with_files):
    original = lvox.Scene.load(scene_with_files)
    again = lvox.Scene.load(original.save(scene_with_files.with_name("copy.json")))
    assert again == original
    assert again.meshes[0].source.path == "data/tri.obj"


def test_scene_with_files_saved_elsewhere_is_equal(tmp_path, scene_with_files):
    original = lvox.Scene.load(scene_with_files)
    (tmp_path / "b").mkdir()
    assert lvox.Scene.load(original.save(tmp_path / "b" / "s.json")) == original


def test_save_refuses_a_directory(tmp_path):
    scene = lvox.Scene.from_dict(FULL)
    target = tmp_path / "out.json"
    target.mkdir()
    with pytest.raises(lvox.SceneError) as info:
        scene.save(target)
    assert str(target) in str(info.value) and "is a directory" in str(info.value)
    assert _listing(tmp_path) == ["out.json"] and _listing(target) == []


def test_save_refuses_a_missing_folder(tmp_path):
    scene = lvox.Scene.from_dict(FULL)
    target = tmp_path / "missing" / "out.json"
    with pytest.raises(lvox.SceneError) as info:
        scene.save(target)
    assert str(target) in str(info.value) and "does not exist" in str(info.value)
    assert _listing(tmp_path) == []


def test_save_leaves_no_temporary_file(tmp_path):
    scene = lvox.Scene.from_dict(FULL)
    target = tmp_path / "s.json"
    scene.save(target)
    assert _listing(tmp_path) == ["s.json"]
    scene.seed = 99
    scene.save(target)  # overwrite
    assert _listing(tmp_path) == ["s.json"]
    assert lvox.Scene.load(target).seed == 99


def test_failed_save_leaves_no_temporary_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    scene = lvox.Scene.from_dict(FULL)
    target = scene.save(tmp_path / "s.json")
    before = target.read_bytes()

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken_replace)
    scene.seed = 5
    with pytest.raises(OSError):
        scene.save(target)
    monkeypatch.undo()
    assert _listing(tmp_path) == ["s.json"]
    assert target.read_bytes() == before


# ----------------------------------------------------------------------------- data named by the scene

def _raw_scene(tmp_path: Path, raw_bytes: int | None, dims=(2, 2, 2), dtype="int16", offset=0) -> Path:
    raw = tmp_path / "vol.raw"
    if raw_bytes is not None:
        raw.write_bytes(bytes(raw_bytes))
    doc = {"lvox_scene": 1, "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]},
           "volumes": [{"source": {"kind": "raw", "path": "vol.raw", "dims": list(dims), "dtype": dtype,
                                   "offset": offset}, "transfer_function": "bone"}]}
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(doc))
    return path


def test_raw_of_the_right_size_assembles(tmp_path):
    scene = lvox.Scene.load(_raw_scene(tmp_path, 16))
    assert assemble(scene).core.stats["media"] == 1


@pytest.mark.parametrize("size, dims, dtype, offset, fit", [
    pytest.param(24, (2, 2, 2), "int16", 0, (2, 2, 3), id="int16-one-slice-more"),
    pytest.param(40, (2, 2, 2), "int16", 0, (2, 2, 5), id="int16-three-slices-more"),
    pytest.param(4 + 24, (2, 2, 2), "int16", 4, (2, 2, 3), id="with-header"),
    pytest.param(3 * 4 * 4 * 4, (3, 4, 5), "float32", 0, (3, 4, 4), id="float32-one-slice-less"),
])
def test_raw_size_mismatch_names_file_bytes_and_fitting_dims(tmp_path, size, dims, dtype, offset, fit):
    scene = lvox.Scene.load(_raw_scene(tmp_path, size, dims, dtype, offset))
    itemsize = np.dtype(dtype).itemsize
    expected = offset + int(np.prod(dims)) * itemsize
    with pytest.raises(lvox.LvoxError) as info:
        assemble(scene)
    message = str(info.value)
    raw = tmp_path / "vol.raw"
    assert message.startswith(f"{raw}: "), message
    assert f"{size} bytes" in message and f"need {expected}" in message
    assert f"dims {fit} would fit" in message
    nx, ny, nz = fit
    assert offset + nx * ny * nz * itemsize == size  # the suggestion really fits


@pytest.mark.parametrize("size", [
    pytest.param(10, id="no-whole-slice-count"),
    pytest.param(25, id="odd-byte-count"),
    pytest.param(1, id="less-than-one-voxel"),
])
def test_raw_size_mismatch_never_suggests_dims_that_do_not_fit(tmp_path, size):
    scene = lvox.Scene.load(_raw_scene(tmp_path, size))
    with pytest.raises(lvox.LvoxError) as info:
        assemble(scene)
    message = str(info.value)
    assert f"file has {size} bytes" in message and "need 16" in message
    for match in re.finditer(r"dims \((\d+), (\d+), (\d+)\) would fit", message):
        nx, ny, nz = (int(g) for g in match.groups())
        assert min(nx, ny, nz) >= 1 and nx * ny * nz * 2 == size, message


def test_missing_raw_file_is_named_at_assemble_time(tmp_path):
    scene = lvox.Scene.load(_raw_scene(tmp_path, None))
    with pytest.raises(lvox.LvoxError) as info:
        assemble(scene)
    assert str(info.value).startswith(f"{tmp_path / 'vol.raw'}: ")
    assert "no such" in str(info.value)
