"""The presets' contact sheet: one labelled tile per preset, from the API and from ``lvox presets sheet``."""

from __future__ import annotations

import numpy as np
import pytest

import lvox
from lvox import cli
from lvox.contact_sheet import assemble, contact_sheet, draw_text, label_height, render_tiles, tile_layout
from lvox.errors import LvoxError
from lvox.scene import Scene

pytestmark = pytest.mark.timeout(300)

W, H = 32, 24


def _tiny_scene() -> Scene:
    return Scene.from_dict({
        "lvox_scene": 1, "film": {"width": W, "height": H},
        "camera": {"position": [0, -400, 60], "look_at": [0, 0, 0], "up": [0, 0, 1], "fov_y": 35},
        "background": [0.02, 0.02, 0.025],
        "lights": [{"type": "directional", "direction": [0.3, 0.8, -0.5], "intensity": 3.0}],
        "volumes": [{"source": {"kind": "generator", "name": "shepp_logan_head",
                                "params": {"size": [32, 32, 32], "spacing": [6, 6, 6], "supersample": 1}}}],
        "seed": 3})


@pytest.fixture(scope="module")
def sheet(tmp_path_factory):
    out = tmp_path_factory.mktemp("sheet") / "presets.png"
    contact_sheet(_tiny_scene(), out, width=W, height=H, spp=1, threads=2)
    return out


def _read(path) -> np.ndarray:
    import OpenImageIO as oiio

    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)[..., :3]


def test_one_tile_per_preset(sheet):
    names = lvox.preset_names()
    cols, rows = tile_layout(len(names))
    image = _read(sheet)
    lh = label_height(W)
    assert image.shape == (rows * (H + lh), cols * W, 3)
    tiles = [image[r * (H + lh):r * (H + lh) + H, c * W:(c + 1) * W] for r in range(rows) for c in range(cols)]
    tiles = tiles[:len(names)]
    for t in tiles:
        assert t.max() > 0.05  # something was rendered in every tile
    # every preset looks different from every other
    for i in range(len(tiles)):
        for j in range(i + 1, len(tiles)):
            assert np.abs(tiles[i] - tiles[j]).mean() > 1e-3, (names[i], names[j])
    # each label strip has its name written in it (white pixels), and the names differ
    strips = [image[r * (H + lh) + H:(r + 1) * (H + lh), c * W:(c + 1) * W]
              for r in range(rows) for c in range(cols)][:len(names)]
    assert all(s.max() > 0.9 for s in strips)
    assert len({s.tobytes() for s in strips}) == len(names)


def test_the_tiles_follow_the_presets_order_and_size():
    tiles = render_tiles(_tiny_scene(), width=8, height=6, spp=1, presets=["bone", "lung"], threads=2)
    assert [n for n, _, _ in tiles] == ["bone", "lung"] and all(im.shape == (6, 8, 3) for _, im, _ in tiles)


def test_assemble_and_the_font():
    sheet = assemble([("a", np.zeros((6, 8, 3), np.float32))] * 5, columns=2)
    assert sheet.shape == (3 * (6 + label_height(8)), 16, 3)
    im = np.zeros((5, 4, 3), np.float32)
    draw_text(im, 0, 0, "_")
    assert im[4, :3, 0].tolist() == [1, 1, 1] and im[:4].max() == 0


def test_an_unknown_preset_is_refused_before_rendering(tmp_path):
    with pytest.raises(LvoxError, match="'nope'"):
        contact_sheet(_tiny_scene(), tmp_path / "s.png", width=8, height=6, presets=["nope"])
    assert not list(tmp_path.iterdir())


def test_api_refuses_a_missing_output_folder(tmp_path):
    bad = tmp_path / "missing" / "s.png"
    with pytest.raises(LvoxError) as info:
        contact_sheet(_tiny_scene(), bad, width=8, height=6)
    assert str(tmp_path / "missing") in str(info.value)


def test_cli_refuses_a_bad_output_folder(tmp_path, capsys):
    bad = tmp_path / "no_such_folder" / "sheet.png"
    assert cli.main(["presets", "sheet", str(bad), "--size", "8x6"]) == 1
    err = capsys.readouterr().err
    assert "no_such_folder" in err and "does not exist" in err and "Traceback" not in err
    assert not (tmp_path / "no_such_folder").exists()


@pytest.mark.parametrize("args, expected", [(["--size", "8by6"], "--size"), (["--size", "0x6"], "--size"),
                                            (["--spp", "0"], "--spp"), (["--scan", "/no/such/scan"], "/no/such/scan")])
def test_cli_refuses_bad_options_with_a_clear_message(tmp_path, capsys, args, expected):
    assert cli.main(["presets", "sheet", str(tmp_path / "s.png"), *args]) == 1
    assert expected in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_writes_a_sheet_of_a_scene_file(tmp_path, capsys):
    scene = _tiny_scene().save(tmp_path / "tiny.json")
    out = tmp_path / "sheet.png"
    assert cli.main(["presets", "sheet", str(out), "--scan", str(scene), "--size", "8x6", "--spp", "1",
                     "--columns", "6", "--threads", "2"]) == 0
    assert "wrote" in capsys.readouterr().out
    cols, rows = tile_layout(len(lvox.preset_names()), 6)
    assert _read(out).shape == (rows * (6 + label_height(8)), cols * 8, 3)
