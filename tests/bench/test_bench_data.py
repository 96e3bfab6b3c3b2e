"""A benchmark never swaps its data silently: a missing shared scan stops it with an error that says where
lvox looked and how to point it elsewhere, a stand-in happens only when asked for and is named as one, and
every result records the data it really used."""

from __future__ import annotations

import pytest

from lvox.bench import presets, scenes
from lvox.bench.provenance import data_summary, describe_path, scene_data
from lvox.cli import main
from lvox.errors import MissingDataError


@pytest.fixture
def no_shared_data(tmp_path, monkeypatch):
    empty = tmp_path / "nothing-here"
    empty.mkdir()
    monkeypatch.setenv("LVOX_SHARED_DATA", str(empty))
    return empty


@pytest.mark.parametrize("build", [lambda: scenes.atrium_bunny(8, 6), lambda: scenes.ct_head(8, 8),
                                   lambda: presets.atrium_head(8, 6, 8), lambda: presets.atrium(8, 6),
                                   lambda: presets.thesis(8, 6)],
                         ids=["atrium_bunny", "ct_head", "atrium_head", "atrium preset", "thesis preset"])
def test_a_missing_scan_is_an_error_saying_where_lvox_looked(no_shared_data, build):
    with pytest.raises(MissingDataError) as e:
        build()
    message = str(e.value)
    assert str(no_shared_data) in message and "LVOX_SHARED_DATA" in message and "stand-in" in message


def test_a_stand_in_only_when_asked_and_named_as_one(no_shared_data):
    scene = scenes.atrium_bunny(8, 6, stand_in=True)
    assert scene.volumes[0].name == "sphere-stand-in" and scene.volumes[0].source.kind == "generator"
    assert scenes.ct_head(8, 8, stand_in=True).volumes[0].name == "head-phantom-stand-in"
    assert presets.atrium_head(8, 6, 8, stand_in=True).volumes[0].name == "sphere-stand-in"
    assert [bs.name for bs in presets.atrium(8, 6, stand_in=True).scenes] == ["atrium-sphere-stand-in"]
    assert all(bs.name.endswith("-stand-in") for bs in presets.thesis(8, 6, stand_in=True).scenes)
    data = scene_data(scene)
    volume = next(d for d in data if d["role"] == "volume")
    assert volume["stand_in"] and "stand-in for a missing scan" in data_summary(data)


def test_the_cli_stops_on_a_missing_scan_and_writes_nothing(no_shared_data, tmp_path, capsys):
    out = tmp_path / "bench-out"
    assert main(["bench", "--preset", "atrium", "--out", str(out), "--width", "8", "--height", "6"]) == 1
    err = capsys.readouterr().err
    assert "LVOX_SHARED_DATA" in err and "--stand-in" in err and str(no_shared_data) in err
    assert not out.exists()


def test_lvox_shared_data_points_elsewhere(tmp_path, monkeypatch):
    folder = tmp_path / "data" / "stanford_bunny_ct_half"
    folder.mkdir(parents=True)
    raw = folder / "bunny_256x256x180_int16be.raw"
    raw.write_bytes(b"\0" * 16)  # only its presence matters here; nothing is loaded
    monkeypatch.setenv("LVOX_SHARED_DATA", str(tmp_path / "data"))
    scene = scenes.atrium_bunny(8, 6)
    assert scene.volumes[0].name == "bunny" and scene.volumes[0].source.path == str(raw)
    facts = next(d for d in scene_data(scene) if d["role"] == "volume")
    assert facts["bytes"] == 16 and facts["files"] == 1 and not facts["stand_in"]


def test_describe_path_hashes_a_folder_by_name_and_content(tmp_path):
    (tmp_path / "b.dcm").write_bytes(b"2")
    (tmp_path / "a.dcm").write_bytes(b"1")
    first = describe_path(tmp_path)
    assert first["files"] == 2 and first["bytes"] == 2
    (tmp_path / "a.dcm").write_bytes(b"3")
    assert describe_path(tmp_path)["sha256"] != first["sha256"]
    assert describe_path(tmp_path / "missing")["exists"] is False
