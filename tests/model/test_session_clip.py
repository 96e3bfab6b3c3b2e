"""The session's clip (issue 17 item 2), without Qt: set, validated, defaulted to the volume's bounds, added and
removed planes, saved with the scene and loaded back, and what the render sees."""

from __future__ import annotations

import numpy as np
import pytest

from lvox.errors import SceneError
from lvox.model.session import Session, scene_around_volume
from lvox.scene import MAX_CLIP_PLANES, Clip, Scene
from lvox.volume import Volume


@pytest.fixture(autouse=True)
def config_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("LVOX_CONFIG_DIR", str(tmp_path / "config"))


@pytest.fixture
def session():
    # A placed volume: 10 x 8 x 6 voxels of 2 x 1 x 3 mm, moved by a transform (the clip is in world mm after it).
    volume = Volume.from_spacing(np.zeros((6, 8, 10), np.int16), (2.0, 1.0, 3.0), (-9.0, -3.5, -7.5))
    s = Session()
    s.set_scene(scene_around_volume({"kind": "generator", "name": "shepp_logan_head",
                                     "params": {"size": [10, 8, 6]}}, volume))
    events = []
    s.scene_changed.connect(lambda: events.append("scene"))
    s.events = events
    return s


def test_no_clip_at_first_and_none_without_a_scene(session):
    assert session.clip() is None and Session().clip() is None and Session().clip_bounds() is None
    assert session.clip(volume=3) is None


def test_the_crop_box_defaults_to_the_volume_world_bounds(session):
    lo, hi = session.volume.world_bounds()
    session.dirty = False
    session.set_clip_box(True)
    box = session.clip().box
    assert np.allclose(box.min, lo) and np.allclose(box.max, hi)
    assert session.events == ["scene"] and session.dirty
    # Turning it on again keeps a moved box; off removes it (and an empty clip is no clip).
    session.set_clip({"box": {"min": list(lo), "max": [0.0, hi[1], hi[2]]}})
    session.set_clip_box(True)
    assert session.clip().box.max[0] == 0.0
    session.set_clip_box(False)
    assert session.clip() is None and session.to_scene().volumes[0].clip is None


def test_set_clip_replaces_validates_and_keeps_the_rest(session):
    clip = Clip(box={"min": [-5, -2, -3], "max": [5, 2, 3]}, planes=[{"point": [0, 0, 0], "normal": [1, 0, 0]}])
    session.set_clip(clip)
    assert session.clip() == clip
    assert session.scene.volumes[0].transfer_function == "skin_and_bone"  # the rest of the entry stays
    before = session.clip()
    for bad in ({"box": {"min": [1, 0, 0], "max": [0, 1, 1]}},  # min above max
                {"planes": [{"point": [0, 0, 0], "normal": [0, 0, 0]}]},  # no normal
                {"planes": [{"point": [0, 0, 0], "normal": [1, 0, 0]}] * (MAX_CLIP_PLANES + 1)}):
        with pytest.raises(SceneError):
            session.set_clip(bad)
        assert session.clip() == before  # a bad clip changes nothing
    with pytest.raises(SceneError):
        session.set_clip(None, volume=1)  # no such volume
    with pytest.raises(SceneError):
        Session().set_clip(None)
    session.set_clip(None)
    assert session.clip() is None


def test_planes_are_added_through_the_centre_and_removed(session):
    lo, hi = session.volume.world_bounds()
    session.add_clip_plane()
    session.add_clip_plane(normal=(0, 0, -2))
    session.add_clip_plane(point=(1, 2, 3), normal=(1, 1, 0))
    planes = session.clip().planes
    assert np.allclose(planes[0].point, (lo + hi) / 2) and planes[0].normal == (0.0, 1.0, 0.0)
    assert planes[1].normal == (0.0, 0.0, -2.0) and planes[2].point == (1.0, 2.0, 3.0)
    session.remove_clip_plane(0)
    assert [p.normal for p in session.clip().planes] == [(0.0, 0.0, -2.0), (1.0, 1.0, 0.0)]
    session.remove_clip_plane()
    session.remove_clip_plane()
    assert session.clip() is None
    session.remove_clip_plane()  # nothing left: nothing happens
    session.set_clip_box(True)
    session.add_clip_plane()
    session.reset_clip()
    assert session.clip() is None and len(session.events) == 9


def test_the_clip_is_saved_and_loads_back(session, tmp_path):
    session.set_clip({"box": {"min": [-4, -2, -6], "max": [4, 3, 6]}, "planes": [{"point": [0, 1, 0],
                                                                                 "normal": [0, -1, 0]}]})
    path = session.save(tmp_path / "cut.json")
    assert not session.dirty
    loaded = Session()
    loaded.set_scene(Scene.load(path))
    assert loaded.clip() == session.clip()
    # What the render gets: the session as a scene, cut.
    assert session.to_scene().volumes[0].clip.half_spaces() == session.clip().half_spaces()
