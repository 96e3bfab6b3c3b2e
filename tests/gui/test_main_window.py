"""The app in a real Qt window: opening data, slices, the transfer-function editor and the preview,
renders (cancel, completion, save), sessions, the raw dialog and errors."""

from __future__ import annotations

import time

import numpy as np
import pytest

# First: it skips this module, saying what to install, where Qt cannot open a window.
from qt_fixtures import HEAD_CT, _own_config, image_std, phantom_scene, save_screenshot, window  # noqa: F401, I001
from PySide6.QtCore import QPoint, Qt  # noqa: E402
from thread_clock import HAVE_SCHEDSTAT, GapMeter, threads_named  # noqa: E402


def _wait_render(qtbot, window, timeout=120_000):
    qtbot.waitUntil(lambda: window.render_panel.task is not None and window.render_panel.task.status != "running",
                    timeout=timeout)
    qtbot.wait(100)  # one more poll of the panel's timer


@pytest.mark.skipif(not HEAD_CT.is_dir(), reason="needs the shared head CT (../shared/data/vhf_head_ct)")
def test_opens_the_real_head_series_and_shows_slices_and_preview(window, qtbot):
    assert window.open_path(HEAD_CT), window.last_error
    qtbot.wait(300)
    vol = window.session.volume
    assert vol.dims == (512, 512, 234)
    axial = window.slice_views["axial"]
    assert axial.geometry_.count("axial") == 234
    assert axial.geometry_.labels("axial") == {"left": "R", "right": "L", "top": "A", "bottom": "P"}
    for view in window.slice_views.values():
        assert image_std(view.grab().toImage()) > 10, f"{view.view} looks blank"
    assert "downsampled 2x" in window.preview.note.text()
    assert image_std(window.preview.view.grab().toImage()) > 3
    save_screenshot(window, "head-ct-views")
    # A small GI render of the real scan, shown in the render tab.
    panel = window.render_panel
    panel.width_box.setValue(160)
    panel.height_box.setValue(120)
    window.tabs.setCurrentIndex(1)
    panel.start()
    _wait_render(qtbot, window, timeout=180_000)
    assert panel.task.status == "done", panel.task.error
    assert panel.task.result.stats["point_cloud"]["lvoxels"] > 0
    assert image_std(panel.view.grab().toImage()) > 3
    save_screenshot(window, "head-ct-render")


def test_opens_a_synthetic_phantom_and_the_crosshair_links_the_views(window, qtbot, phantom_scene):
    assert window.open_path(phantom_scene), window.last_error
    views = window.slice_views
    ax = views["axial"]
    target = ax.image_rect().center().toPoint() + QPoint(10, -8)
    ijk = ax.voxel_at(target)
    qtbot.mouseClick(ax, Qt.MouseButton.LeftButton, pos=target)
    assert ax.cursor == ijk
    assert views["coronal"].cursor == ijk and views["sagittal"].cursor == ijk
    assert views["coronal"].index == views["coronal"].geometry_.locate("coronal", ijk)[0]
    # Scrolling moves one view's slice only.
    before = views["sagittal"].index
    views["sagittal"].set_index(before + 3)
    assert views["sagittal"].index == before + 3 and views["axial"].cursor == ijk


def test_window_level_by_drag_and_by_preset(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    ax = window.slice_views["axial"]
    w0, l0 = window.session.window, window.session.level
    before = ax._image.copy()
    c = ax.image_rect().center().toPoint()
    qtbot.mousePress(ax, Qt.MouseButton.LeftButton, pos=c)
    qtbot.mouseMove(ax, c + QPoint(40, 20))
    qtbot.mouseRelease(ax, Qt.MouseButton.LeftButton, pos=c + QPoint(40, 20))
    assert window.session.window > w0 and window.session.level > l0
    assert ax._image != before
    window.window_presets.setCurrentText("bone")
    window.window_presets.activated.emit(window.window_presets.currentIndex())
    assert (window.session.window, window.session.level) == (1800.0, 400.0)


def test_dragging_a_tf_point_changes_the_model_and_the_preview(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    editor = window.tf_panel.editor
    tf0 = window.session.transfer_function
    index = max(range(len(tf0.opacity)), key=lambda i: tf0.opacity[i][1])  # the most opaque point
    start = editor.point_position(index).toPoint()
    opacity_fn = window.preview.preview.opacity_function
    probe = tf0.opacity[index][0]
    before = opacity_fn.GetValue(probe)
    end = start + QPoint(0, int(editor.curve_rect().height() * 0.5))
    qtbot.mousePress(editor, Qt.MouseButton.LeftButton, pos=start)
    qtbot.mouseMove(editor, end)
    qtbot.mouseRelease(editor, Qt.MouseButton.LeftButton, pos=end)
    tf1 = window.session.transfer_function
    assert tf1.opacity[index][1] < tf0.opacity[index][1] - 0.2
    assert opacity_fn.GetValue(probe) < before  # the preview's VTK opacity followed at once
    save_screenshot(window.tf_panel, "tf-editor")
    # One drag is one undo step.
    window.session.undo()
    assert window.session.transfer_function == tf0
    window.session.redo()
    assert window.session.transfer_function == tf1


def test_adding_and_deleting_points_and_the_density_scale(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    editor = window.tf_panel.editor
    n = len(window.session.transfer_function.opacity)
    r = editor.curve_rect()
    pos = QPoint(int(r.left() + 0.93 * r.width()), int(r.top() + 0.5 * r.height()))
    qtbot.mouseDClick(editor, Qt.MouseButton.LeftButton, pos=pos)
    assert len(window.session.transfer_function.opacity) == n + 1
    added = min(range(n + 1), key=lambda i: abs(editor.point_position(i).x() - pos.x()))
    qtbot.mouseClick(editor, Qt.MouseButton.RightButton, pos=editor.point_position(added).toPoint())
    assert len(window.session.transfer_function.opacity) == n
    window.tf_panel.density.setValue(0.5)
    assert window.session.transfer_function.density_scale == 0.5
    window.tf_panel.save_as_preset("my ct")
    assert window.tf_panel.presets.findText("my ct (mine)") >= 0


def test_a_render_can_be_cancelled_and_the_ui_stays_responsive(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    # Opening a scan puts its volume into the 3D preview on the UI thread once (0.3-0.5 s of VTK work on
    # software OpenGL); that is the open's cost, not the render's, so let it finish before measuring.
    qtbot.waitUntil(lambda: window.preview is None or not window.preview._pending_volume, timeout=20_000)
    qtbot.wait(600)  # and the full-quality frame that follows it
    panel = window.render_panel
    panel.integrator.setCurrentText("mc")
    panel.settings_form.set_value("spp", 200000)
    panel.settings_form.set_value("pass_spp", 1)
    panel.start()
    # Judged by what the UI thread did and waited for, not by wall-clock gaps, which a busy machine
    # stretches (see tests/thread_clock.py). Mesa's llvmpipe threads rasterize the 3D preview for it.
    gl_threads = lambda: threads_named("llvmpipe")  # noqa: E731
    meter = GapMeter(holders=[panel.task._thread.native_id], helpers=gl_threads)
    start = time.monotonic()
    while time.monotonic() - start < 1.0:
        qtbot.wait(20)
        meter.holders = [panel.task._thread.native_id, *gl_threads()]
        meter.tick(0.020)
    if HAVE_SCHEDSTAT:
        busiest, blocked = meter.worst("work"), meter.worst("blocked")
        # Its own work in one go: a full-quality VTK frame (0.3 s of CPU on software OpenGL) would be
        # felt; during a render the preview draws coarse frames only.
        assert busiest.work < 0.25, f"the UI thread worked {busiest.work:.2f} s without a break ({busiest})"
        assert blocked.blocked < 0.25, f"the UI thread waited {blocked.blocked:.2f} s on another thread ({blocked})"
    assert panel.task.status == "running"
    t0 = time.monotonic()
    qtbot.mouseClick(panel.cancel_button, Qt.MouseButton.LeftButton)
    _wait_render(qtbot, window, timeout=10_000)
    assert panel.task.status == "cancelled" and time.monotonic() - t0 < 5
    assert panel.status.text().startswith("cancelled")


def test_a_render_completes_shows_stats_and_saves(window, qtbot, phantom_scene, tmp_path):
    window.open_path(phantom_scene)
    panel = window.render_panel
    window.tabs.setCurrentIndex(1)
    panel.start()
    _wait_render(qtbot, window)
    assert panel.task.status == "done", panel.task.error
    assert "point cloud" in panel.stats.toPlainText()
    assert image_std(panel.view.grab().toImage()) > 3
    save_screenshot(window, "gi-render")
    panel.save_image(str(tmp_path / "out.exr"))
    panel.save_image(str(tmp_path / "out.png"))
    from lvox.io.image import read_image

    assert np.allclose(read_image(tmp_path / "out.exr")[0], panel.last_done.image, atol=1e-3)
    assert (tmp_path / "out.png").stat().st_size > 0
    # Compare: the same render as A and B has no error.
    window.compare.set_render("A", panel.last_done)
    window.compare.set_render("B", panel.last_done)
    assert window.compare.flip_mean == 0.0


def test_the_denoise_box_cleans_every_image_and_shows_its_time(window, qtbot, phantom_scene):
    pytest.importorskip("pyoidn", reason="the denoise box needs Intel Open Image Denoise (pip install pyoidn)")
    window.open_path(phantom_scene)
    panel = window.render_panel
    window.tabs.setCurrentIndex(1)
    panel.integrator.setCurrentText("mc")
    assert panel.denoise.isEnabled()
    panel.denoise.setChecked(True)
    assert window.session.render.denoise and window.session.render.settings()["denoise"] == "oidn"
    panel.settings_form.set_value("spp", 256)  # passes last longer than the 0.1 s poll
    panel.settings_form.set_value("pass_spp", 4)
    panel.start()
    denoised_while_running = []
    while panel.task.status == "running":
        qtbot.wait(30)
        if panel.task.stage == "final" and panel.task.image is not None and panel.task.denoise_seconds > 0:
            denoised_while_running.append("denoised in" in panel.status.text())
    _wait_render(qtbot, window)
    assert panel.task.status == "done", panel.task.error
    result = panel.task.result
    assert "color_noisy" in result.aovs and result.stats["denoise"]["previews"] >= 1
    assert "of which denoising" in panel.status.text()
    assert not denoised_while_running or any(denoised_while_running)
    # The saved scene keeps the box: it reloads checked.
    assert window.session.to_scene().integrator.settings["denoise"] == "oidn"
    save_screenshot(window, "denoised-render")


def test_session_saves_and_reloads_identically(window, qtbot, phantom_scene, tmp_path):
    window.open_path(phantom_scene)
    editor = window.tf_panel.editor
    editor.move_opacity_point(1, window.session.transfer_function.opacity[1][0] + 10.0, 0.42)
    window.session.set_camera((5.0, -300.0, 60.0), (0.0, 0.0, 10.0), (0.0, 0.0, 1.0), 35.0)
    window.render_panel.integrator.setCurrentText("mc")
    path = window.session.save(tmp_path / "session.json")
    saved = window.session.to_scene(with_view=True)
    assert window.open_path(path)
    assert window.session.to_scene(with_view=True) == saved
    assert window.session.transfer_function.opacity[1][1] == pytest.approx(0.42)
    assert window.render_panel.integrator.currentText() == "mc"
    assert window.preview.preview.camera()[0] == pytest.approx((5.0, -300.0, 60.0))


def test_a_raw_file_opens_through_the_dialog(window, tmp_path):
    path = tmp_path / "cube.raw"
    path.write_bytes(np.full(32**3, 500, np.int16).tobytes())
    window.ask_raw = lambda p: {"dims": (32, 32, 32), "dtype": "int16", "spacing": (1.0, 1.0, 1.0)}
    assert window.open_path(path), window.last_error
    assert window.session.volume.dims == (32, 32, 32)


def test_a_bad_file_shows_an_error_and_the_window_survives(window, qtbot, phantom_scene, tmp_path):
    window.open_path(phantom_scene)
    before = window.session.scene
    bad = tmp_path / "broken.nrrd"
    bad.write_bytes(b"NRRD0004\ntype: int16\ndimension: 3\nsizes: 10 10\n\n")
    assert not window.open_path(bad)
    assert "broken.nrrd" in window.last_error and window.banner.isVisible()
    assert window.session.scene is before
    # Still usable: the next good file opens and clears the banner.
    assert window.open_path(phantom_scene)
    assert not window.banner.isVisible()


def test_overlays_of_the_point_cloud(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    preview = window.preview
    preview.build_cloud()
    assert preview.wait_for_cloud(120)
    preview.show_surfels.setChecked(True)
    preview.show_lvoxels.setChecked(True)
    preview.show_nodes.setChecked(True)
    assert {"lvoxels", "nodes"} <= set(preview.preview.overlay_actors)
    scene = preview.cloud_scene
    g = preview.show_gather(scene.film.width // 2, scene.film.height - 3)  # on the floor
    assert g and len(g["kinds"]) == 64 and "gather" in preview.preview.overlay_actors
    save_screenshot(window, "overlays")


def test_autosave_and_recovery_restore_the_session(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    window.tf_panel.density.setValue(0.25)
    window.autosave_timer.timeout.emit()  # what the timer does every minute
    from lvox.gui.main_window import MainWindow

    fresh = MainWindow(preview_3d=False)  # as after a crash and a restart
    qtbot.addWidget(fresh)
    assert fresh.open_recovery(), fresh.last_error
    assert fresh.session.transfer_function.density_scale == 0.25
    assert fresh.session.to_scene(with_view=True) == window.session.to_scene(with_view=True)


def test_a_dropped_file_opens(window, qtbot, phantom_scene):
    from PySide6.QtCore import QMimeData, QPointF, QUrl
    from PySide6.QtGui import QDropEvent

    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(phantom_scene))])
    event = QDropEvent(QPointF(50, 50), Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                       Qt.KeyboardModifier.NoModifier)
    window.dropEvent(event)
    qtbot.waitUntil(lambda: window.loading is None, timeout=30_000)
    assert window.session.scene is not None and window.windowTitle() == "lvox: phantom.json"


def test_clicking_the_render_before_a_cloud_says_what_to_do(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    window.render_panel.view.pixel_clicked.emit(3, 4)
    assert "build the point cloud" in window.statusBar().currentMessage()


def test_a_folder_of_two_series_asks_which_one(window, tmp_path):
    from datasets_synthetic.dicom_series import write_ct_series

    folder = tmp_path / "study"
    hu = np.zeros((6, 16, 16), np.int16)
    write_ct_series(folder / "a", hu, series_uid="1.2.826.0.1.1", description="head")
    write_ct_series(folder / "b", hu[:4, :8, :8] + 300, series_uid="1.2.826.0.1.2", description="scout")
    offered = []

    def choose(series):
        offered.extend(s.description for s in series)
        return next(s.uid for s in series if s.description == "scout")

    window.choose_series = choose
    assert window.open_path(folder), window.last_error
    assert sorted(offered) == ["head", "scout"]
    assert window.session.volume.dims == (8, 8, 4)
    assert window.session.scene.volumes[0].source.series == "1.2.826.0.1.2"
    window.choose_series = lambda series: None  # cancelled: nothing changes
    before = window.session.scene
    assert not window.open_path(folder)
    assert window.session.scene is before


def test_opening_on_a_thread_keeps_the_window_responsive(window, qtbot, phantom_scene, tmp_path):
    assert window.open_path(phantom_scene, wait=False)
    assert window.loading is not None  # returned before the data was read
    qtbot.waitUntil(lambda: window.loading is None, timeout=30_000)
    assert window.session.volume is not None and window.windowTitle() == "lvox: phantom.json"
    # A failure on the thread lands in the banner, like a failure in the foreground.
    bad = tmp_path / "broken.nii"
    bad.write_bytes(b"\0" * 100)
    assert window.open_path(bad, wait=False)
    qtbot.waitUntil(lambda: window.loading is None, timeout=30_000)
    assert "broken.nii" in window.last_error and window.banner.isVisible()
    assert window.windowTitle() == "lvox: phantom.json"


def test_compare_two_different_renders_with_a_wipe_and_flip(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    panel = window.render_panel
    for integrator, which in (("pcbex", "A"), ("direct", "B")):
        panel.integrator.setCurrentText(integrator)
        panel.start()
        _wait_render(qtbot, window)
        assert panel.task.status == "done", panel.task.error
        window.compare.set_render(which, panel.last_done)
    view = window.compare
    assert view.flip_mean is not None and view.flip_mean > 0  # direct has no bounce light: they differ
    text = view.info.text()
    assert "A: pcbex" in text and "B: direct" in text and "mean FLIP" in text
    window.tabs.setCurrentIndex(2)
    view.mode.setCurrentText("wipe")
    view.slider.setValue(250)
    left = view.left.qimage
    assert left.width() == 64 and view.slider.isVisible() and not view.right.isVisible()
    assert left.pixelColor(16, 20).getRgb()[:3] == (255, 255, 255)  # the seam at a quarter of the width
    view.mode.setCurrentText("FLIP error map")
    assert view.right.qimage is not None
    save_screenshot(window.compare, "compare")


def test_a_failed_render_shows_the_error_and_the_session_survives(window, qtbot, tmp_path):
    path = tmp_path / "cube.raw"
    path.write_bytes(np.full(16**3, 500, np.int16).tobytes())
    window.ask_raw = lambda p: {"dims": (16, 16, 16), "dtype": "int16"}
    assert window.open_path(path)
    path.unlink()  # the scan disappears after it was opened: the render must read it again and cannot
    window.render_panel.start()
    _wait_render(qtbot, window)
    assert window.render_panel.task.status == "failed"
    assert "cube.raw" in window.last_error and window.banner.isVisible()
    assert window.session.volume.dims == (16, 16, 16)  # still open, slices still there
    assert window.render_panel.status.text().startswith("failed")


def test_the_settings_form_is_built_from_the_integrators_specs(window, qtbot, phantom_scene):
    from PySide6.QtWidgets import QCheckBox, QComboBox, QDoubleSpinBox, QSpinBox

    from lvox.integrators import integrator_settings

    window.open_path(phantom_scene)
    panel, form = window.render_panel, window.render_panel.settings_form
    specs = integrator_settings("pcbex")
    # Model -> view: every setting has its editor, at the preview preset's value or the default.
    assert form.value("gather_samples") == 32 and form.value("lvoxel_size") == specs["lvoxel_size"]["default"]
    assert isinstance(form.editor("volume_indirect"), QComboBox) and isinstance(form.editor("lvoxel_adaptive"), QCheckBox)
    assert isinstance(form.editor("spp"), QSpinBox) and isinstance(form.editor("cluster_cut"), QDoubleSpinBox)
    assert (form.editor("gather_spacing").minimum(), form.editor("gather_spacing").maximum()) == (0, 64)
    assert [form.editor("volume_indirect").itemText(i) for i in range(2)] == specs["volume_indirect"]["choices"]
    assert specs["gather_refine"]["doc"] in form.editor("gather_refine").toolTip()
    # View -> model: a typed value is an override of the preset, checked by the registry.
    editor = form.editor("gather_samples")
    editor.lineEdit().selectAll()
    qtbot.keyClicks(editor.lineEdit(), "16")
    qtbot.keyClick(editor.lineEdit(), Qt.Key.Key_Return)
    assert window.session.render.overrides == {"gather_samples": 16}
    assert window.session.render.settings()["gather_samples"] == 16
    form.set_value("volume_indirect", "gather")
    assert window.session.render.overrides == {"gather_samples": 16, "volume_indirect": "gather"}
    form.reset_button.click()
    assert window.session.render.overrides == {} and form.value("gather_samples") == 32
    # Another integrator shows its own settings only: pcb has no lvoxels.
    panel.integrator.setCurrentText("pcb")
    assert window.session.render.integrator == "pcb"
    assert "lvoxel_size" not in form._editors and "gather_samples" in form._editors
    window.tabs.setCurrentIndex(1)  # the render tab, where the form is
    save_screenshot(window, "settings-form")
