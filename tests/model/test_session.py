"""The app's model without Qt: opening data, transfer-function undo/redo, saving the session as a
scene that loads back identically, autosave, recent files, render settings and background renders."""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import pytest

from lvox.errors import LoadError, SceneError, SettingsError
from lvox.model.render_settings import QUALITY, RenderSettings
from lvox.model.render_task import RenderTask
from lvox.model.session import Session
from lvox.model.user_files import add_recent, recent_files, recovery_path
from lvox.transfer import preset


@pytest.fixture(autouse=True)
def config_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("LVOX_CONFIG_DIR", str(tmp_path / "config"))
    return tmp_path / "config"


@pytest.fixture
def phantom(tmp_path):
    """A small NRRD-free raw phantom with a sidecar: a dense ball in water."""
    from lvox.io.raw import save_sidecar

    n = 24
    z, y, x = np.mgrid[:n, :n, :n] - (n - 1) / 2
    hu = np.where(x**2 + y**2 + z**2 < 64, 800, 0).astype(np.int16)
    path = tmp_path / "ball.raw"
    path.write_bytes(hu.tobytes())
    save_sidecar(path, dims=(n, n, n), dtype="int16", spacing=(2.0, 2.0, 2.0))
    return path


def _events(session):
    seen = []
    for name in ("scene_changed", "volume_changed", "tf_changed", "window_changed", "render_settings_changed"):
        getattr(session, name).connect(lambda name=name: seen.append(name))
    return seen


def test_opening_a_volume_builds_a_scene_around_it(phantom):
    s = Session()
    seen = _events(s)
    s.open(phantom)
    assert s.volume.dims == (24, 24, 24)
    assert s.scene.volumes[0].source.path == str(phantom.resolve())
    assert s.transfer_function.name == "skin_and_bone"
    assert {"scene_changed", "volume_changed", "tf_changed"} <= set(seen)
    lo, hi = s.volume.world_bounds()
    centre = (lo + hi) / 2
    assert np.allclose(s.scene.camera.look_at, centre)
    assert s.scene.camera.position[1] < lo[1]  # in front of the patient (anterior is -y)


def test_a_failed_open_leaves_the_session_as_it_was(phantom, tmp_path):
    s = Session()
    s.open(phantom)
    before = s.scene
    bad = tmp_path / "bad.nrrd"
    bad.write_text("not an nrrd at all")
    with pytest.raises(LoadError, match="bad.nrrd"):
        s.open(bad)
    assert s.scene is before and s.volume.dims == (24, 24, 24)


def test_transfer_function_undo_redo_and_drag_commit(phantom):
    s = Session()
    s.open(phantom)
    first = s.transfer_function
    s.set_transfer_function(preset("bone"))
    s.set_transfer_function(preset("lung"), record=False)  # a drag in progress
    s.set_transfer_function(preset("skin"), record=False)
    s.commit_transfer_function(preset("bone"))
    assert s.transfer_function.name == "skin"
    s.undo()
    assert s.transfer_function.name == "bone"
    s.undo()
    assert s.transfer_function == first
    s.redo()
    s.redo()
    assert s.transfer_function.name == "skin"


def test_session_saves_as_a_scene_and_loads_back_identically(phantom, tmp_path):
    s = Session()
    s.open(phantom)
    tf = preset("bone")
    s.set_transfer_function(tf.model_copy(update={"density_scale": 0.123}))
    s.set_camera((10.0, -200.0, 30.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 33.0)
    s.set_render_settings(RenderSettings("mc", "final", 64, 48, {"spp": 8}))
    (tmp_path / "out").mkdir()
    path = s.save(tmp_path / "out" / "session.json")
    t = Session()
    t.open(path)
    assert t.transfer_function == s.transfer_function
    assert t.scene.camera == s.scene.camera
    assert (t.render.integrator, t.render.width, t.render.height) == ("mc", 64, 48)
    assert t.render.settings()["spp"] == 8
    assert t.to_scene() == s.to_scene()
    assert np.array_equal(t.volume.hu, s.volume.hu)


def test_autosave_writes_the_recovery_file(phantom):
    s = Session()
    assert s.autosave() is None  # nothing to save yet
    s.open(phantom)
    s.set_transfer_function(preset("lung"))
    path = s.autosave()
    assert path == recovery_path()
    data = json.loads(path.read_text())
    assert data["volumes"][0]["transfer_function"]["name"] == "lung"


def test_recent_files_newest_first_and_only_existing(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text("{}")
    b.write_text("{}")
    add_recent(a)
    add_recent(b)
    add_recent(a)
    assert recent_files() == [str(a.resolve()), str(b.resolve())]
    b.unlink()
    assert recent_files() == [str(a.resolve())]


def test_render_settings_are_validated_and_every_preset_is_valid():
    from lvox.integrators import validate_settings

    with pytest.raises(SettingsError, match="available: direct, mc, pcb, pcbex"):
        RenderSettings("path")
    with pytest.raises(SettingsError, match="qualities"):
        RenderSettings("mc", "ultra")
    for quality, per in QUALITY.items():
        for integrator, settings in per.items():
            assert validate_settings(integrator, settings) is not None, (quality, integrator)


def test_to_scene_without_data_is_a_clear_error():
    with pytest.raises(SceneError, match="open a scan"):
        Session().to_scene()


def test_a_render_task_gives_a_coarse_image_then_the_final_one(phantom):
    s = Session()
    s.open(phantom)
    s.set_render_settings(RenderSettings("pcbex", "preview", 48, 36))
    task = RenderTask(s.to_scene(), "pcbex", s.render.settings(), threads=1)
    assert task.wait(120)
    assert task.status == "done", task.error
    assert task.image.shape == (36, 48, 3) and np.isfinite(task.image).all()
    assert task.first_image_seconds is not None and task.first_image_seconds <= task.result.total_seconds + 5
    assert task.result.integrator == "pcbex"


def test_a_render_task_cancels_promptly(phantom):
    s = Session()
    s.open(phantom)
    task = RenderTask(s.to_scene(), "mc", {"spp": 100000, "pass_spp": 1, "max_depth": 2}, coarse=False)
    time.sleep(0.3)
    start = time.monotonic()
    task.cancel()
    assert task.wait(10)
    assert task.status == "cancelled"
    assert time.monotonic() - start < 5


def test_a_failing_render_reports_instead_of_raising(phantom):
    s = Session()
    s.open(phantom)
    task = RenderTask(s.to_scene(), "mc", {"no_such_setting": 1}, coarse=False)
    assert task.wait(30)
    assert task.status == "failed" and "no_such_setting" in task.error


def test_the_model_never_imports_qt():
    import subprocess

    code = ("import sys, lvox.model.session, lvox.model.render_task, lvox.model.slices, lvox.model.user_files; "
            "print(any(m.startswith(('PySide6', 'vtk', 'pyvista')) for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_render_task_shows_each_progressive_pass(phantom):
    s = Session()
    s.open(phantom)
    s.set_render_settings(RenderSettings("mc", "preview", 96, 72))
    task = RenderTask(s.to_scene(), "mc", {"spp": 48, "pass_spp": 4, "max_depth": 2}, coarse=False, threads=1)
    seen = []
    while not task.wait(0.02):
        if task.passes and (not seen or seen[-1][0] != task.passes):
            seen.append((task.passes, task.image))
    assert task.status == "done", task.error
    assert seen, "no pass was shown before the render finished"
    assert [p for p, _ in seen] == sorted({p for p, _ in seen})
