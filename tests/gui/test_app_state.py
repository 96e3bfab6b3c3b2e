"""What the app keeps and shows between actions: a cancelled render leaves the view, the stats and "Save
image" on the last finished render; a saved session comes back as it was (File > Recent, window/level,
crosshair, quality); and nothing moves under the mouse when texts and settings change."""

from __future__ import annotations

import numpy as np
import pytest

from qt_fixtures import _own_config, phantom_scene, save_screenshot, window  # noqa: F401, I001
from PySide6.QtGui import QImage  # noqa: E402


def _pixels(qimage) -> np.ndarray:
    img = qimage.convertToFormat(QImage.Format.Format_RGB888)
    a = np.frombuffer(img.constBits(), np.uint8, img.sizeInBytes()).reshape(img.height(), img.bytesPerLine())
    return a[:, : 3 * img.width()].reshape(img.height(), img.width(), 3).copy()


def _wait(qtbot, panel, timeout=120_000):
    qtbot.waitUntil(lambda: panel.task is not None and panel.task.status != "running", timeout=timeout)
    qtbot.wait(100)


def test_after_a_cancel_what_is_shown_is_what_is_saved(window, qtbot, phantom_scene, tmp_path):
    from lvox.gui.image_view import display_bytes
    from lvox.io.image import read_image

    window.open_path(phantom_scene)
    panel = window.render_panel
    window.tabs.setCurrentIndex(1)
    panel.integrator.setCurrentText("direct")
    panel.settings_form.set_value("spp", 2)
    panel.start()
    _wait(qtbot, panel)
    done = panel.last_done
    assert done.status == "done" and panel.save_image_button.text() == "Save image…"
    stats = panel.stats.toPlainText()
    # A long render, shown as it refines, then cancelled.
    panel.integrator.setCurrentText("mc")
    panel.settings_form.set_value("spp", 200000)
    panel.settings_form.set_value("pass_spp", 1)
    panel.start()
    qtbot.waitUntil(lambda: panel.task.image is not None and panel.view.qimage is not None and
                    panel.shown_task is panel.task, timeout=60_000)
    qtbot.wait(200)
    assert panel.save_image_button.text() == "Save last finished image…"  # it says what it would save
    assert "direct" in panel.save_image_button.toolTip()
    panel.cancel()
    _wait(qtbot, panel, timeout=10_000)
    assert panel.task.status == "cancelled"
    assert "showing the last finished render (direct" in panel.status.text()
    assert panel.shown_task is done and panel.save_image_button.text() == "Save image…"
    assert np.array_equal(_pixels(panel.view.qimage), display_bytes(done.image, panel.exposure.value()))
    assert panel.stats.toPlainText() == stats
    panel.save_image(str(tmp_path / "saved.exr"))
    assert np.allclose(read_image(tmp_path / "saved.exr")[0], done.image, atol=1e-3)
    save_screenshot(window, "render-after-cancel")


def test_a_cancel_before_anything_finished_says_nothing_can_be_saved(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    panel = window.render_panel
    panel.integrator.setCurrentText("mc")
    panel.settings_form.set_value("spp", 200000)
    panel.settings_form.set_value("pass_spp", 1)
    panel.start()
    qtbot.waitUntil(lambda: panel.task.image is not None, timeout=60_000)
    panel.cancel()
    _wait(qtbot, panel, timeout=10_000)
    assert "nothing finished to save" in panel.status.text()
    assert not panel.save_image_button.isEnabled()


def test_a_saved_session_comes_back_as_it_was(window, qtbot, phantom_scene, tmp_path):
    from lvox.model.user_files import recent_files
    from lvox.scene import Scene

    window.open_path(phantom_scene)
    window.render_panel.quality.setCurrentText("final")
    window.session.set_window(123.0, -45.0)
    window.set_cursor(5, 7, 9)
    path = tmp_path / "session.json"
    assert window.render_panel.save_scene(str(path)), window.last_error
    assert str(path) in recent_files()
    recent = [a.text() for a in window.recent_menu.actions()]
    assert str(path) in recent  # File > Recent lists it at once
    saved = Scene.load(path)
    assert saved.app.quality == "final" and saved.app.cursor == (5, 7, 9)
    assert window.session.to_scene().app is None  # a render's scene carries no view state
    # Something else is shown, then the saved scene is opened again.
    window.session.set_window(400.0, 40.0)
    window.render_panel.quality.setCurrentText("preview")
    window.set_cursor(1, 1, 1)
    assert window.open_path(path), window.last_error
    assert (window.session.window, window.session.level) == (123.0, -45.0)
    assert window.slice_views["axial"].cursor == (5, 7, 9) and window.session.cursor == (5, 7, 9)
    r = window.session.render
    assert r.quality == "final" and r.overrides == {}  # not "preview" plus a JSON override
    assert window.render_panel.quality.currentText() == "final"
    assert window.window_presets.currentText() == "custom"


def test_a_window_beyond_hu_values_still_saves_and_renders(window, phantom_scene, tmp_path):
    window.open_path(phantom_scene)
    window.session.set_window(1.6e8, 8e7)  # auto window on a float or uint32 scan that is not in HU
    assert window.render_panel.save_scene(str(tmp_path / "s.json")), window.last_error
    assert window.session.to_scene().app is None


def test_a_cursor_outside_the_scan_falls_back_to_its_middle(window, phantom_scene, tmp_path):
    import json

    data = json.loads(phantom_scene.read_text())
    data["app"] = {"cursor": [500, 2, 3]}  # saved for another scan
    path = tmp_path / "other.json"
    path.write_text(json.dumps(data))
    assert window.open_path(path), window.last_error
    nx, ny, nz = window.session.volume.dims
    assert window.session.cursor == (nx // 2, ny // 2, nz // 2)


def test_the_window_preset_box_follows_the_window(window, qtbot, phantom_scene):
    from PySide6.QtCore import QPoint, Qt

    window.open_path(phantom_scene)
    window.session.set_window(1800.0, 400.0)
    assert window.window_presets.currentText() == "bone"
    ax = window.slice_views["axial"]
    c = ax.image_rect().center().toPoint()
    qtbot.mousePress(ax, Qt.MouseButton.LeftButton, pos=c)
    qtbot.mouseMove(ax, c + QPoint(30, 10))
    qtbot.mouseRelease(ax, Qt.MouseButton.LeftButton, pos=c + QPoint(30, 10))
    assert window.session.window != 1800.0
    assert window.window_presets.currentText() == "custom"  # no longer says "bone"
    window.window_presets.setCurrentText("lung")
    window.window_presets.activated.emit(window.window_presets.currentIndex())
    assert (window.session.window, window.session.level) == (1500.0, -600.0)


def test_the_render_button_stays_put_when_the_quality_or_integrator_changes(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    window.tabs.setCurrentIndex(1)
    panel = window.render_panel
    qtbot.wait(50)

    def place():
        return panel.render_button.mapTo(panel, panel.render_button.rect().center())

    before = place()
    for integrator, quality in (("pcbex", "final"), ("mc", "final"), ("direct", "preview"), ("pcbex", "preview")):
        panel.integrator.setCurrentText(integrator)
        panel.quality.setCurrentText(quality)
        qtbot.wait(30)
        assert place() == before, f"the Render button moved at {integrator}/{quality}"
    panel.status.setText("a long status " * 12)
    qtbot.wait(30)
    assert place() == before


def test_the_view_grid_keeps_its_columns_when_a_text_grows(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    qtbot.wait(100)
    widths = [window.slice_views[v].width() for v in ("axial", "coronal", "sagittal")]
    assert window.preview is not None
    window.preview.cloud_info.setText("1,234,567 surfels, 9,876,543 lvoxels, " * 8)
    qtbot.wait(100)
    assert [window.slice_views[v].width() for v in ("axial", "coronal", "sagittal")] == widths
    assert abs(window.slice_views["axial"].width() - window.slice_views["coronal"].width()) <= 2
    pytest.importorskip("pyvistaqt")
    save_screenshot(window, "views-long-cloud-info")
