"""End-to-end tests of the ``lvox`` command line: render, demo, info, Ctrl-C, and the progress bar.

Most tests run ``python -m lvox ...`` in a subprocess (cwd = a temporary folder) on a tiny scene
(32x24 pixels, spp 2); the cheap variations call ``lvox.cli.main([...])`` in-process.
"""

from __future__ import annotations

import io
import json
import os
import re
import select
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

import lvox.io.image
import lvox.progress
from lvox.cli import main
from lvox.generators import generate
from lvox.io.image import read_image, to_display, write_image
from lvox.io.mesh import save_obj
from lvox.progress import ProgressBar
from lvox.integrators import integrator_settings

AOVS = {"alpha", "depth", "normal", "albedo"}
TINY_W, TINY_H, TINY_SPP, TINY_SEED = 32, 24, 2, 3
BOX = {"size": [20.0, 20.0, 20.0], "center": [30.0, 10.0, 0.0]}


# ----------------------------------------------------------------------------------- helpers


def tiny_scene_dict(*, obj: str | None = None, raw: str | None = None) -> dict:
    """A 32x24 scene: a quad light over a floor quad, a box and an 8^3 bone-HU cube.

    ``obj``: take the box from this OBJ file instead of the ``box`` generator.
    ``raw``: take the cube from this headerless int16 raw file instead of ``homogeneous_box``.
    """
    box_source = ({"kind": "file", "path": obj} if obj else
                  {"kind": "generator", "name": "box", "params": dict(BOX)})
    cube_source = ({"kind": "raw", "path": raw, "dims": [8, 8, 8], "dtype": "int16", "spacing": [4.0, 4.0, 4.0]}
                   if raw else
                   {"kind": "generator", "name": "homogeneous_box",
                    "params": {"size": [8, 8, 8], "spacing": [4, 4, 4], "hu": 300}})
    return {
        "lvox_scene": 1,
        "film": {"width": TINY_W, "height": TINY_H},
        "camera": {"position": [0.0, 60.0, 150.0], "look_at": [0.0, 10.0, 0.0], "fov_y": 45.0},
        "lights": [{"type": "quad", "corner": [-25.0, 100.0, -25.0], "edge_u": [50.0, 0.0, 0.0],
                    "edge_v": [0.0, 0.0, 50.0], "intensity": 5.0}],
        "meshes": [
            {"name": "block", "source": box_source},
            {"name": "floor", "source": {"kind": "generator", "name": "quad", "params": {"size": [300.0, 300.0]}}},
        ],
        "volumes": [{"name": "cube", "source": cube_source, "transform": {"translate": [-30.0, 16.0, 0.0]},
                     "transfer_function": "bone"}],
        "integrator": {"name": "direct", "settings": {"spp": TINY_SPP}},
        "seed": TINY_SEED,
    }


def write_scene(folder: Path, name: str = "scene.json", data: dict | None = None, **kwargs) -> Path:
    """Writes ``data`` (default: the tiny scene, see :func:`tiny_scene_dict`) as ``folder/name``."""
    path = Path(folder) / name
    path.write_text(json.dumps(tiny_scene_dict(**kwargs) if data is None else data, indent=1))
    return path


def write_box_obj(path: Path) -> Path:
    (mesh,) = generate("box", dict(BOX))
    return save_obj(path, mesh)


def write_raw_cube(path: Path) -> Path:
    np.full((8, 8, 8), 300, np.int16).tofile(path)
    return path


def run_lvox(cwd: Path, *args, timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m lvox ARGS`` in ``cwd``; stdout and stderr captured as text."""
    return subprocess.run([sys.executable, "-m", "lvox", *map(str, args)], cwd=cwd, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=timeout)


def listing(folder: Path) -> list[str]:
    """Every entry of ``folder``, hidden ones (temporary files) included."""
    return sorted(p.name for p in Path(folder).iterdir())


def leftovers(folder: Path) -> list[str]:
    return [n for n in listing(folder) if ".tmp-" in n]


def assert_clean_error(res: subprocess.CompletedProcess, *needles: str) -> None:
    """Exit 1, an ``lvox: error:`` line naming each needle, and no traceback."""
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr, res.stderr
    assert "lvox: error:" in res.stderr, res.stderr
    for needle in needles:
        assert needle in res.stderr, (needle, res.stderr)


def png_header(path: Path) -> tuple[int, int, int, int]:
    """(width, height, bit depth, colour type) from a PNG's IHDR chunk."""
    data = Path(path).read_bytes()[:26]
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR", data
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big"), data[24], data[25]


def count(summary: str, name: str) -> int:
    m = re.search(rf"\b{name} ([\d,]+)", summary)
    assert m, (name, summary)
    return int(m.group(1).replace(",", ""))


def assert_same_render(a: Path, b: Path) -> None:
    (ia, aa), (ib, ab) = read_image(a), read_image(b)
    assert np.array_equal(ia, ib)
    assert sorted(aa) == sorted(ab)
    for k in aa:
        assert np.array_equal(aa[k], ab[k], equal_nan=True), k


# ----------------------------------------------------------------------------------- render


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """``lvox render scene.json -o out.exr`` on the tiny scene, run once."""
    folder = tmp_path_factory.mktemp("rendered")
    write_scene(folder)
    res = run_lvox(folder, "render", "scene.json", "-o", "out.exr")
    return folder, res


def test_render_exr_has_image_and_aovs(rendered):
    folder, res = rendered
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert "wrote out.exr" in res.stdout
    assert listing(folder) == ["out.exr", "scene.json"]  # no temporary file left behind

    image, aovs = read_image(folder / "out.exr")
    assert image.shape == (TINY_H, TINY_W, 3) and image.dtype == np.float32
    assert np.isfinite(image).all()
    assert image.max() > 0 and image.min() >= 0
    assert AOVS <= set(aovs), sorted(aovs)
    for name in ("alpha", "depth"):
        assert aovs[name].shape == (TINY_H, TINY_W), name
    for name in ("normal", "albedo"):
        assert aovs[name].shape == (TINY_H, TINY_W, 3), name
    alpha = aovs["alpha"]
    # The camera looks down on the floor: the top rows see the black background, the bottom the floor.
    assert (alpha[0] == 0).all() and (alpha[-1] == 1).all()
    hit = alpha == 1
    assert (aovs["depth"][hit] > 0).all()
    # Opaque pixels see a surface (unit normal) or, where the volume alone stops the ray, none.
    lengths = np.linalg.norm(aovs["normal"][hit], axis=1)
    assert (lengths > 0).mean() > 0.9
    np.testing.assert_allclose(lengths[lengths > 0], 1.0, atol=1e-4)
    empty_rows = (alpha == 0).all(axis=1)
    assert empty_rows.any() and (image[empty_rows] == 0).all()  # rows that see only background stay black


def test_render_summary_reports_phases_and_counts(rendered):
    _, res = rendered
    out = res.stdout
    assert f"integrator direct, {TINY_W}x{TINY_H} pixels" in out
    time_line = next(line for line in out.splitlines() if line.startswith("time:"))
    for phase in ("load", "build", "render"):
        assert re.search(rf"\b{phase} \d+\.\d+ s", time_line), time_line
    assert count(out, "triangles") == 12 + 2 + 2  # box + floor + the quad light's two triangles
    assert count(out, "voxels") == 8 ** 3
    assert count(out, "camera_rays") == TINY_W * TINY_H * TINY_SPP
    assert "\r" not in res.stderr and "ETA" not in res.stderr  # no progress bar on a pipe


def test_render_png_is_8_bit_srgb_of_the_same_render(tmp_path, rendered):
    folder, _ = rendered
    write_scene(tmp_path)
    res = run_lvox(tmp_path, "render", "scene.json", "-o", "out.png")
    assert res.returncode == 0, res.stderr
    assert "wrote out.png" in res.stdout
    assert png_header(tmp_path / "out.png") == (TINY_W, TINY_H, 8, 2)  # 8-bit RGB
    png, png_aovs = read_image(tmp_path / "out.png")
    exr, _ = read_image(folder / "out.exr")
    assert png_aovs == {}
    # Same scene and seed: the PNG holds round(255 * sRGB(exr)).
    assert np.abs(png - to_display(exr)).max() <= 0.5 / 255 + 1e-6
    assert png.max() > 0
    assert listing(tmp_path) == ["out.png", "scene.json"]


def test_render_width_and_height_override_the_scene(tmp_path):
    write_scene(tmp_path)
    res = run_lvox(tmp_path, "render", "scene.json", "-o", "small.exr", "--width", "16", "--height", "12")
    assert res.returncode == 0, res.stderr
    assert "16x12 pixels" in res.stdout
    image, aovs = read_image(tmp_path / "small.exr")
    assert image.shape == (12, 16, 3)
    assert all(a.shape[:2] == (12, 16) for a in aovs.values())
    assert count(res.stdout, "camera_rays") == 16 * 12 * TINY_SPP


def test_seed_changes_the_noise_and_same_seed_repeats(tmp_path):
    scene = write_scene(tmp_path)
    outs = {}
    for tag, extra in [("s1", ["--seed", "1"]), ("s1again", ["--seed", "1"]), ("s2", ["--seed", "2"]),
                       ("default", []), ("s3", ["--seed", str(TINY_SEED)])]:
        outs[tag] = tmp_path / f"{tag}.exr"
        assert main(["render", str(scene), "-o", str(outs[tag]), "--quiet", *extra]) == 0
    assert_same_render(outs["s1"], outs["s1again"])
    assert_same_render(outs["default"], outs["s3"])  # the scene's own seed is 3
    a, b = read_image(outs["s1"])[0], read_image(outs["s2"])[0]
    assert not np.array_equal(a, b)
    # Only noise: the two estimates agree on average.
    assert abs(float(a.mean()) - float(b.mean())) < 0.1 * float(a.mean())


def test_thread_count_does_not_change_the_image(tmp_path):
    scene = write_scene(tmp_path)
    for n in (1, 2, 3):
        assert main(["render", str(scene), "-o", str(tmp_path / f"t{n}.exr"), "--threads", str(n), "--quiet"]) == 0
    assert_same_render(tmp_path / "t1.exr", tmp_path / "t2.exr")
    assert_same_render(tmp_path / "t1.exr", tmp_path / "t3.exr")


def test_spp_and_set_reach_the_integrator(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert main(["render", str(scene), "-o", str(tmp_path / "a.exr"), "--spp", "5"]) == 0
    assert count(capsys.readouterr().out, "camera_rays") == TINY_W * TINY_H * 5
    assert main(["render", str(scene), "-o", str(tmp_path / "b.exr"), "--set", "spp=3",
                 "--set", "step_size=0.25"]) == 0
    assert count(capsys.readouterr().out, "camera_rays") == TINY_W * TINY_H * 3


def test_quiet_prints_nothing_but_writes(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert main(["render", str(scene), "-o", str(tmp_path / "q.exr"), "--quiet"]) == 0
    assert capsys.readouterr() == ("", "")
    assert (tmp_path / "q.exr").is_file()


def test_uppercase_extension_is_accepted(tmp_path):
    scene = write_scene(tmp_path)
    assert main(["render", str(scene), "-o", str(tmp_path / "OUT.EXR"), "--quiet"]) == 0
    _, aovs = read_image(tmp_path / "OUT.EXR")
    assert AOVS <= set(aovs)


def test_exposure_scales_png_but_not_exr(tmp_path):
    scene = write_scene(tmp_path)
    for name, stops in [("e0", "0"), ("e1", "1")]:
        for ext in (".png", ".exr"):
            assert main(["render", str(scene), "-o", str(tmp_path / (name + ext)), "--exposure", stops,
                         "--quiet"]) == 0
    assert_same_render(tmp_path / "e0.exr", tmp_path / "e1.exr")  # EXR stays linear
    dark, bright = read_image(tmp_path / "e0.png")[0], read_image(tmp_path / "e1.png")[0]
    assert (bright >= dark).all() and bright.mean() > dark.mean()


def test_huge_exposure_is_handled_without_traceback(tmp_path):
    write_scene(tmp_path)
    res = run_lvox(tmp_path, "render", "scene.json", "-o", "e.png", "--exposure", "2000")
    assert "Traceback" not in res.stderr, res.stderr
    assert res.returncode in (0, 1)
    assert leftovers(tmp_path) == []


def test_scene_naming_pcbex_renders_with_it_and_an_override_wins(tmp_path, capsys):
    data = tiny_scene_dict()
    data["integrator"] = {"name": "pcbex", "settings": {"gather_samples": 4, "surfel_radius": 20.0}}
    scene = write_scene(tmp_path, data=data)
    assert main(["render", str(scene), "-o", str(tmp_path / "a.exr")]) == 0
    assert "pcbex" in capsys.readouterr().out
    assert main(["render", str(scene), "-o", str(tmp_path / "b.exr"), "--integrator", "direct", "--spp", "1"]) == 0
    assert (tmp_path / "a.exr").is_file() and (tmp_path / "b.exr").is_file()


def test_scene_with_a_bad_pcbex_setting_is_refused_naming_it(tmp_path, capsys):
    data = tiny_scene_dict()
    data["integrator"] = {"name": "pcbex", "settings": {"surfel_sampler": "random"}}
    scene = write_scene(tmp_path, data=data)
    assert main(["render", str(scene), "-o", str(tmp_path / "a.exr")]) == 1
    err = capsys.readouterr().err
    assert "surfel_sampler" in err and "uniform, view" in err
    assert not (tmp_path / "a.exr").exists()


# ------------------------------------------------------------------------- refused renders


@pytest.mark.parametrize("name, what", [("nope", "unknown integrator"), ("PCB", "unknown integrator")])
def test_unavailable_integrator_is_refused_naming_the_available_ones(tmp_path, name, what):
    write_scene(tmp_path)
    res = run_lvox(tmp_path, "render", "scene.json", "-o", "out.exr", "--integrator", name)
    assert_clean_error(res, f"'{name}'", what, "available: direct, mc, pcb, pcbex")
    assert listing(tmp_path) == ["scene.json"]


def test_unknown_setting_is_refused_listing_the_settings(tmp_path):
    write_scene(tmp_path)
    res = run_lvox(tmp_path, "render", "scene.json", "-o", "out.exr", "--set", "spp2=3")
    assert_clean_error(res, "spp2", *integrator_settings("direct"))
    assert listing(tmp_path) == ["scene.json"]


@pytest.mark.parametrize("item, needle", [
    ("spp", "NAME=VALUE"),
    ("=3", "NAME=VALUE"),
    ("spp=abc", "setting 'spp' of integrator 'direct' is an int, got 'abc'"),
    ("spp=0", "spp"),
    ("spp=2.5", "spp"),
    ("step_size=nan", "step_size"),
    ("step_size=100", "step_size"),
])
def test_bad_set_values_are_refused(tmp_path, capsys, item, needle):
    scene = write_scene(tmp_path)
    assert main(["render", str(scene), "-o", str(tmp_path / "out.exr"), "--set", item]) == 1
    out, err = capsys.readouterr()
    assert err.startswith("lvox: error:") and needle in err, err
    assert "integrator direct" not in out  # refused before rendering
    assert listing(tmp_path) == ["scene.json"]


@pytest.mark.parametrize("flag, value", [("--width", "0"), ("--height", "20000"), ("--seed", "-1"),
                                         ("--threads", "-2"), ("--spp", "0")])
def test_bad_render_options_are_refused(tmp_path, capsys, flag, value):
    scene = write_scene(tmp_path)
    assert main(["render", str(scene), "-o", str(tmp_path / "out.exr"), flag, value]) == 1
    assert capsys.readouterr().err.startswith("lvox: error:")
    assert listing(tmp_path) == ["scene.json"]


def test_bmp_output_is_refused(tmp_path):
    write_scene(tmp_path)
    res = run_lvox(tmp_path, "render", "scene.json", "-o", "out.bmp")
    assert_clean_error(res, "out.bmp", ".exr", ".png")
    assert "integrator direct" not in res.stdout
    assert listing(tmp_path) == ["scene.json"]


def test_output_equal_to_the_scenes_obj_mesh_is_refused(tmp_path):
    obj = write_box_obj(tmp_path / "block.obj")
    before = obj.read_bytes()
    write_scene(tmp_path, obj="block.obj")
    assert main(["info", str(tmp_path / "scene.json")]) == 0  # the scene does read block.obj
    for spelling in ("block.obj", str(obj)):
        res = run_lvox(tmp_path, "render", "scene.json", "-o", spelling)
        assert_clean_error(res, "block.obj")
        assert obj.read_bytes() == before
        assert listing(tmp_path) == ["block.obj", "scene.json"]


@pytest.mark.parametrize("spelling", ["ct.tif", "./ct.tif", "sub/../ct.tif", "ABS", "link.tif"])
def test_output_equal_to_an_input_volume_is_refused(tmp_path, monkeypatch, capsys, spelling):
    # A raw volume may carry any extension, even an image one: the input check must catch it.
    raw = write_raw_cube(tmp_path / "ct.tif")
    before = raw.read_bytes()
    (tmp_path / "sub").mkdir()
    (tmp_path / "link.tif").symlink_to("ct.tif")
    write_scene(tmp_path, raw="ct.tif")
    monkeypatch.chdir(tmp_path)
    out = str(raw) if spelling == "ABS" else spelling
    assert main(["render", "scene.json", "-o", out]) == 1
    captured = capsys.readouterr()
    assert "overwrite an input" in captured.err, captured.err
    assert "integrator direct" not in captured.out  # refused before rendering
    assert raw.read_bytes() == before
    assert (tmp_path / "link.tif").is_symlink()
    assert listing(tmp_path) == ["ct.tif", "link.tif", "scene.json", "sub"]


def test_raw_volume_scene_renders_to_another_name(tmp_path):
    write_raw_cube(tmp_path / "ct.tif")
    write_scene(tmp_path, raw="ct.tif")
    res = run_lvox(tmp_path, "render", "scene.json", "-o", "render.tif")
    assert res.returncode == 0, res.stderr
    assert read_image(tmp_path / "render.tif")[0].shape == (TINY_H, TINY_W, 3)


@pytest.mark.parametrize("command, output", [
    ("render", "out.bmp"), ("render", "nosuch/out.exr"), ("render", "ct.tif"), ("render", "out"),
    ("demo", "nosuch/prefix"),
])
def test_bad_outputs_are_refused_before_rendering(tmp_path, monkeypatch, capsys, command, output):
    write_raw_cube(tmp_path / "ct.tif")
    write_scene(tmp_path, raw="ct.tif")
    monkeypatch.chdir(tmp_path)

    def no_render(*args, **kwargs):
        raise AssertionError("rendered before checking the output")

    monkeypatch.setattr(sys.modules["lvox.render"], "render", no_render)
    argv = ["render", "scene.json", "-o", output] if command == "render" else ["demo", "--out", output]
    assert main(argv) == 1
    assert capsys.readouterr().err.startswith("lvox: error:")
    assert listing(tmp_path) == ["ct.tif", "scene.json"]


def test_output_in_a_missing_folder_is_refused(tmp_path):
    write_scene(tmp_path)
    res = run_lvox(tmp_path, "render", "scene.json", "-o", "nosuch/out.exr")
    assert_clean_error(res, "nosuch")
    assert "integrator direct" not in res.stdout
    assert listing(tmp_path) == ["scene.json"]


def _mutated(change) -> str:
    data = tiny_scene_dict()
    change(data)
    return json.dumps(data)




@pytest.mark.parametrize("text, needle", [
    pytest.param('{"lvox_scene": 1, "camera": ', "invalid JSON", id="truncated-json"),
    pytest.param(b"\xff\xfegarbage", "not a text file", id="not-utf8"),
    pytest.param('["lvox_scene", 1]', "expected a JSON object", id="not-an-object"),
    pytest.param('{"film": {"width": 4, "height": 4}}', "lvox_scene", id="not-a-scene"),
    pytest.param(_mutated(lambda d: d.update(lvox_scene=2)), "newer lvox", id="newer-version"),
    pytest.param(_mutated(lambda d: d["camera"].update(fov_y=200)), "camera.fov_y", id="bad-field"),
    pytest.param(_mutated(lambda d: d.update(cameraa=d["camera"])), "cameraa", id="unknown-field"),
    pytest.param(_mutated(lambda d: d["meshes"][0]["source"].update(name="boxx")), "boxx", id="unknown-generator"),
    pytest.param(_mutated(lambda d: d["volumes"][0].update(transfer_function="bones")), "bones", id="unknown-preset"),
    pytest.param(_mutated(lambda d: d["integrator"]["settings"].update(spp2=3)), "spp2", id="unknown-setting"),
    pytest.param(_mutated(lambda d: d["volumes"][0]["source"]["params"].update(size=[8, 8])), "size",
                 id="volume-generator-params"),
    pytest.param(_mutated(lambda d: d["meshes"][0]["source"]["params"].update(size=[1, 2])), "size",
                 id="mesh-generator-params"),
    pytest.param(_mutated(lambda d: d["meshes"][0].update(source={"kind": "generator", "name": "homogeneous_box"})),
                 "volume, not a mesh", id="volume-generator-as-mesh"),
])
def test_broken_scene_file_is_reported_without_traceback(tmp_path, text, needle):
    (tmp_path / "broken.json").write_bytes(text if isinstance(text, bytes) else text.encode())
    res = run_lvox(tmp_path, "render", "broken.json", "-o", "out.exr")
    assert_clean_error(res, needle, "broken.json")
    assert listing(tmp_path) == ["broken.json"]


def test_missing_scene_and_missing_mesh_file_are_named(tmp_path):
    res = run_lvox(tmp_path, "render", "missing.json", "-o", "out.exr")
    assert_clean_error(res, "missing.json", "no such scene file")
    write_scene(tmp_path, obj="gone.obj")
    res = run_lvox(tmp_path, "render", "scene.json", "-o", "out.exr")
    assert_clean_error(res, "gone.obj")
    assert listing(tmp_path) == ["scene.json"]


def test_no_command_is_a_usage_error_for_the_console_script(capsys):
    # `lvox` alone prints usage; `python -m lvox` alone opens the app (tests/gui/test_app_start.py).
    with pytest.raises(SystemExit) as e:
        main([])
    assert e.value.code == 2 and "usage: lvox" in capsys.readouterr().err


@pytest.mark.parametrize("args", [["frobnicate"], ["render", "scene.json"], ["render", "-o", "x.exr"],
                                  ["render", "scene.json", "-o", "x.exr", "--spp", "many"]])
def test_bad_usage_exits_2(tmp_path, args):
    write_scene(tmp_path)
    res = subprocess.run([sys.executable, "-m", "lvox", *args], cwd=tmp_path, capture_output=True, text=True,
                         stdin=subprocess.DEVNULL, timeout=60)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "usage: lvox" in res.stderr and "Traceback" not in res.stderr
    assert listing(tmp_path) == ["scene.json"]


def test_errors_go_to_stderr_even_when_doctest_is_imported(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "doctest", types.ModuleType("doctest"))  # e.g. pytest --doctest-modules
    assert main(["info", str(tmp_path / "missing.json")]) == 1
    out, err = capsys.readouterr()
    assert out == "" and "no such scene file" in err


# ---------------------------------------------------------------- interrupted image writes


def _interrupting_write(real, fail_suffix: str):
    def write(tmp, spec, pixels):
        if Path(tmp).suffix.lower() == fail_suffix:
            Path(tmp).write_bytes(b"partial")  # a half-written file...
            raise KeyboardInterrupt  # ...when Ctrl-C arrives
        return real(tmp, spec, pixels)
    return write


def main_interruptible(argv: list[str]) -> int:
    """``main(argv)``, turning an escaped KeyboardInterrupt into a test failure (not a pytest abort)."""
    try:
        return main(argv)
    except KeyboardInterrupt:
        pytest.fail("KeyboardInterrupt escaped lvox.cli.main")


def test_ctrl_c_while_writing_keeps_the_old_output(tmp_path, monkeypatch, capsys):
    scene = write_scene(tmp_path)
    out = tmp_path / "out.exr"
    write_image(out, np.full((6, 8, 3), 0.5, np.float32))
    before = out.read_bytes()
    monkeypatch.setattr(lvox.io.image, "_oiio_write", _interrupting_write(lvox.io.image._oiio_write, ".exr"))
    assert main_interruptible(["render", str(scene), "-o", str(out)]) == 130
    assert "nothing was written" in capsys.readouterr().err
    assert out.read_bytes() == before
    assert listing(tmp_path) == ["out.exr", "scene.json"]


def test_ctrl_c_while_writing_demo_leaves_no_partial_output(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(lvox.io.image, "_oiio_write", _interrupting_write(lvox.io.image._oiio_write, ".exr"))
    prefix = tmp_path / "d"
    assert main_interruptible(["demo", "--out", str(prefix), "--width", "16", "--height", "12", "--spp", "1"]) == 130
    assert "nothing was written" in capsys.readouterr().err
    assert leftovers(tmp_path) == []
    assert listing(tmp_path) == []


# ------------------------------------------------------------------------------------ demo


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demo")
    res = run_lvox(folder, "demo", "--out", "pre", "--width", "64", "--height", "48", "--spp", "2",
                   "--save-scene", "demo.json")
    return folder, res


def test_demo_writes_png_and_exr(demo_run):
    folder, res = demo_run
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert listing(folder) == ["demo.json", "pre.exr", "pre.png"]
    for name in ("wrote demo.json", "wrote pre.png", "wrote pre.exr"):
        assert name in res.stdout
    assert png_header(folder / "pre.png") == (64, 48, 8, 2)
    image, aovs = read_image(folder / "pre.exr")
    assert image.shape == (48, 64, 3)
    assert np.isfinite(image).all() and image.max() > 0
    assert AOVS <= set(aovs)
    assert np.abs(read_image(folder / "pre.png")[0] - to_display(image)).max() <= 0.5 / 255 + 1e-6


def test_demo_prints_time_per_phase_and_counts(demo_run):
    _, res = demo_run
    out = res.stdout
    assert "64x48 pixels" in out
    time_line = next(line for line in out.splitlines() if line.startswith("time:"))
    for phase in ("load", "build", "render"):
        assert re.search(rf"\b{phase} \d+\.\d+ s", time_line), time_line
    assert count(out, "triangles") > 12
    assert count(out, "voxels") == 112 ** 3
    assert count(out, "camera_rays") == 64 * 48 * 2


def test_demo_saved_scene_is_the_demo_and_renders(demo_run, tmp_path):
    from lvox.demo import demo_scene
    from lvox.scene import Scene

    folder, _ = demo_run
    assert Scene.load(folder / "demo.json") == demo_scene()
    (tmp_path / "demo.json").write_bytes((folder / "demo.json").read_bytes())
    res = run_lvox(tmp_path, "render", "demo.json", "-o", "x.png", "--width", "32", "--height", "24", "--spp", "1")
    assert res.returncode == 0, res.stderr
    assert png_header(tmp_path / "x.png") == (32, 24, 8, 2)
    assert listing(tmp_path) == ["demo.json", "x.png"]


def test_info_on_the_demo_scene(demo_run):
    folder, _ = demo_run
    res = run_lvox(folder, "info", "demo.json")
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert "film 320x240" in out
    assert re.search(r"volume 'head': 112x112x112 int16 voxels, spacing \(2, 2, 2\) mm", out), out
    m = re.search(r"memory estimate for a render: (\d+\.\d) MiB", out)
    assert m, out
    assert float(m.group(1)) >= 112 ** 3 * 2 / 2 ** 20  # at least the int16 voxels


# ------------------------------------------------------------------------------------ info


def test_info_lists_lights_meshes_and_volumes(tmp_path, capsys):
    write_box_obj(tmp_path / "block.obj")
    scene = write_scene(tmp_path, obj="block.obj")
    assert main(["info", str(scene)]) == 0
    out = capsys.readouterr().out
    assert f"film {TINY_W}x{TINY_H}; integrator direct" in out
    assert "light quad: color [1.0, 1.0, 1.0] x intensity 5.0" in out
    assert "mesh 'block': file block.obj, 1 part(s), 12 triangles" in out
    assert "mesh 'floor': generator quad, 1 part(s), 2 triangles" in out
    assert ("volume 'cube': 8x8x8 int16 voxels, spacing (4, 4, 4) mm, HU 300..300" in out
            and "transfer function bone" in out), out
    assert "memory estimate for a render:" in out
    assert listing(tmp_path) == ["block.obj", "scene.json"]  # info writes nothing


def test_info_subprocess_and_missing_file(tmp_path):
    write_scene(tmp_path)
    res = run_lvox(tmp_path, "info", "scene.json")
    assert res.returncode == 0, res.stderr
    assert "mesh 'block': generator box, 1 part(s), 12 triangles" in res.stdout
    assert "volume 'cube': 8x8x8" in res.stdout
    res = run_lvox(tmp_path, "info", "missing.json")
    assert_clean_error(res, "missing.json", "no such scene file")
    (tmp_path / "broken.json").write_text("{")
    assert_clean_error(run_lvox(tmp_path, "info", "broken.json"), "broken.json", "invalid JSON")


# ---------------------------------------------------------------------------------- Ctrl-C


def _write_big_scene(folder: Path) -> Path:
    """The demo's head scene at 400x300 with enough samples to render for many seconds."""
    from datasets_synthetic.scenes import demo_scene_dict

    data = demo_scene_dict(400, 300)
    data["integrator"]["settings"]["spp"] = 1024  # ~100 s on 2 cores; it is interrupted long before
    return write_scene(folder, "big.json", data=data)


def _sigint_default():  # runs in the child: Python installs its Ctrl-C handler only if SIGINT isn't ignored
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _read_tty(fd: int, until: bytes | None = None, timeout: float = 60.0) -> bytes:
    """Reads the pty master until ``until`` shows up, the child closes it, or ``timeout``."""
    buf = b""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not (until is not None and until in buf):
        ready, _, _ = select.select([fd], [], [], 0.05)
        if not ready:
            if until is None:
                break
            continue
        try:
            chunk = os.read(fd, 4096)
        except OSError:  # EIO: the child has closed its side
            break
        if not chunk:
            break
        buf += chunk
    return buf


def _interrupt_render(folder: Path, *args) -> tuple[int, float, str, str]:
    """Starts ``lvox render`` with stderr on a pty (so the progress bar draws), waits until the bar
    shows the render is under way, sends SIGINT; returns (exit code, seconds to exit, tty text, stdout)."""
    pty = pytest.importorskip("pty")
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "lvox", "render", *args], cwd=folder, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=slave, preexec_fn=_sigint_default)
    os.close(slave)
    try:
        seen = _read_tty(master, until=b"ETA", timeout=90)
        assert b"render [" in seen and proc.poll() is None, seen  # rendering, not finished
        time.sleep(0.2)
        start = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=15)
        seconds = time.monotonic() - start
        seen += _read_tty(master)
        stdout = proc.stdout.read().decode(errors="replace")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        os.close(master)
    return code, seconds, seen.decode(errors="replace"), stdout


@pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX signals and a pty")
def test_ctrl_c_during_render_exits_130_and_writes_nothing(tmp_path):
    _write_big_scene(tmp_path)
    code, seconds, tty, stdout = _interrupt_render(tmp_path, "big.json", "-o", "out.exr")
    assert code == 130, tty
    assert seconds < 5
    assert "nothing was written" in tty and "Traceback" not in tty, tty
    assert "wrote" not in stdout
    assert listing(tmp_path) == ["big.json"]  # no out.exr, no .out.tmp-*


@pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX signals and a pty")
def test_ctrl_c_during_rerender_keeps_the_earlier_output(tmp_path):
    _write_big_scene(tmp_path)
    out = tmp_path / "out.exr"
    write_image(out, np.full((3, 4, 3), 0.25, np.float32), aovs={"alpha": np.ones((3, 4), np.float32)})
    before = out.read_bytes()
    code, seconds, tty, _ = _interrupt_render(tmp_path, "big.json", "-o", "out.exr")
    assert code == 130, tty
    assert seconds < 5
    assert "nothing was written" in tty
    assert out.read_bytes() == before
    assert listing(tmp_path) == ["big.json", "out.exr"]


# ---------------------------------------------------------------------------- progress bar


class FakeClock:
    def __init__(self, t: float = 1000.0):
        self.t = t

    def time(self) -> float:
        return self.t


@pytest.fixture
def clock(monkeypatch):
    """tqdm's clock, made ours (the bars read it through tqdm.std.time)."""
    import tqdm.std

    c = FakeClock()
    monkeypatch.setattr(tqdm.std, "time", c.time)
    return c


def test_progress_bar_draws_percent_and_eta(clock):
    out = io.StringIO()
    bar = ProgressBar(stream=out, delay=0, force=True, width=20)
    clock.t += 10.0
    assert bar(0.5) is True
    last = out.getvalue().rsplit("\r", 1)[1]
    assert last.startswith("render [") and " 50%" in last and "00:10" in last
    assert "ETA 00:10" in last  # 10 s for half: 10 s to go
    clock.t += 30.0
    bar(1.0)
    last = out.getvalue().rsplit("\r", 1)[1]
    assert "100%" in last and "00:40" in last and "ETA 00:00" in last
    bar.close()
    assert out.getvalue().endswith("\n")
    bar.close()  # a second close adds nothing
    assert out.getvalue().count("\n") == 1


def test_progress_bar_at_zero_has_unknown_eta(clock):
    out = io.StringIO()
    bar = ProgressBar(stream=out, delay=0, force=True)
    bar(0.0)
    assert "0%" in out.getvalue() and "ETA ?" in out.getvalue()


def test_progress_bar_draws_at_most_ten_times_a_second(clock):
    out = io.StringIO()
    bar = ProgressBar(stream=out, delay=0, force=True)
    drawn = out.getvalue().count("\r")
    clock.t += 0.2
    bar(0.1)
    assert out.getvalue().count("\r") == drawn + 1
    clock.t += 0.05
    bar(0.2)  # too soon
    assert out.getvalue().count("\r") == drawn + 1
    clock.t += 0.06
    bar(0.3)
    assert out.getvalue().count("\r") == drawn + 2
    bar.close()  # the end always draws
    assert "100%" not in out.getvalue() and "30%" in out.getvalue().rsplit("\r", 1)[1]


def test_progress_bar_waits_for_its_delay(clock):
    out = io.StringIO()
    bar = ProgressBar(stream=out, delay=0.5, force=True)
    clock.t += 0.4
    bar(0.3)
    assert out.getvalue() == ""
    clock.t += 0.2
    bar(0.4)
    assert "40%" in out.getvalue()


def test_progress_bar_is_silent_on_a_non_tty_stream():
    out = io.StringIO()
    bar = ProgressBar(stream=out, delay=0, force=False)
    assert bar(0.0) is True and bar(0.5) is True and bar(1.0) is True
    bar.close()
    assert out.getvalue() == ""


def test_progress_bar_draws_on_a_tty_without_force():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    out = Tty()
    bar = ProgressBar(stream=out, delay=0)
    bar(1.0)
    bar.close()
    assert "100%" in out.getvalue() and out.getvalue().endswith("\n")


def test_the_demo_under_the_sky(tmp_path):
    res = run_lvox(tmp_path, "demo", "--sky", "--out", "sky", "--width", "32", "--height", "24", "--spp", "1",
                   "--save-scene", "sky.json")
    assert res.returncode == 0, res.stderr
    scene = json.loads((tmp_path / "sky.json").read_text())
    assert [light["type"] for light in scene["lights"]] == ["environment"]
    image, _ = read_image(tmp_path / "sky.exr")
    # The room is lit by the sky alone (through the ceiling opening and the open front): not black.
    assert np.isfinite(image).all() and image.mean() > 0.05
