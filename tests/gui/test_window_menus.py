"""The window's menus and notices, what Slicer and ParaView users look for: a notice naming the files an
open skipped, an auto window, screenshots of any view, and shortcuts listed where the user looks."""

from __future__ import annotations

import numpy as np

from qt_fixtures import _own_config, image_std, phantom_scene, save_screenshot, window  # noqa: F401, I001
from PySide6.QtGui import QImage  # noqa: E402


def _series_with_strays(folder):
    from datasets_synthetic.dicom_series import write_ct_series

    z, y, x = np.mgrid[:12, :24, :24]
    hu = np.where((x - 12) ** 2 + (y - 12) ** 2 < 64, 300 + 10 * z, -1000).astype(np.int16)
    write_ct_series(folder, hu, spacing=(1.0, 1.0, 2.0))
    (folder / "notes.txt").write_text("scanned on a Tuesday")
    (folder / "scout.jpg").write_bytes(b"\xff\xd8\xff\xe0" + bytes(200))
    return hu


def test_a_notice_names_the_files_an_open_skipped(window, tmp_path, phantom_scene):
    folder = tmp_path / "series"
    folder.mkdir()
    _series_with_strays(folder)
    assert window.open_path(folder), window.last_error
    assert window.session.volume.dims == (24, 24, 12)
    assert window.notice.isVisible() and not window.banner.isVisible()
    text = window.notice.text()
    assert "skipped 2 files that are not DICOM" in text and "notes.txt" in text and "scout.jpg" in text
    save_screenshot(window, "notice-skipped-files")
    assert window.open_path(phantom_scene)  # a clean open clears it
    assert not window.notice.isVisible()


def test_the_auto_button_windows_by_the_histogram(window, phantom_scene):
    from lvox.model.windowing import auto_window

    window.open_path(phantom_scene)
    window.session.set_window(80.0, 40.0)
    window.auto_window_button.click()
    assert (window.session.window, window.session.level) == auto_window(window.session.volume.hu)
    # The phantom's tissue (skin, brain, skull) lies within -1000..2000 HU: the window spans part of it.
    assert 100.0 < window.session.window < 3000.0 and -900.0 < window.session.level < 1500.0
    assert window.window_presets.currentText() == "custom"


def test_any_view_exports_as_a_png_of_what_it_shows(window, tmp_path, phantom_scene):
    from lvox.gui.main_window import EXPORTABLE_VIEWS

    window.open_path(phantom_scene)
    for name in EXPORTABLE_VIEWS:
        path = window.export_view(name, tmp_path / f"{name}.png")
        image = QImage(str(path))
        assert not image.isNull(), name
        assert not list(tmp_path.glob(".*")), "a partial (hidden temporary) file was left behind"
    axial = QImage(str(tmp_path / "axial.png"))
    view = window.slice_views["axial"]
    assert (axial.width(), axial.height()) == (view.width(), view.height())
    assert image_std(axial) > 10  # the slice, not a blank widget
    shot = QImage(str(tmp_path / "3D view.png"))
    assert image_std(shot) > 3  # the volume rendered by VTK, not a black OpenGL widget
    path = window.export_view("window", tmp_path / "no_suffix")
    assert path.name == "no_suffix.png" and path.is_file()


def test_the_shortcuts_are_in_the_menus_and_the_help(window, qtbot, phantom_scene):
    actions = {a.text().replace("&", ""): a for m in window.menuBar().actions() if m.menu()
               for a in m.menu().actions()}
    assert actions["Render"].shortcut().toString() == "Ctrl+R"
    assert actions["Keyboard and mouse…"].shortcut().toString() == "F1"
    text = window.keys_text()
    for expected in ("Page Up", "Ctrl+R: Render > Render", "Ctrl+E", "Double click", "Ctrl+Shift+O"):
        assert expected in text, expected
    window.open_path(phantom_scene)
    actions["Render"].trigger()  # the menu's Render starts what the button starts
    assert window.render_panel.task is not None and window.render_panel.task.status in ("running", "done")
    window.render_panel.cancel()


def _truncate(path):
    path.write_bytes(path.read_bytes()[:-100])


def test_a_series_with_a_broken_end_slice_loads_without_it_when_the_user_agrees(window, qtbot, tmp_path):
    folder = tmp_path / "series"
    folder.mkdir()
    hu = _series_with_strays(folder)
    _truncate(folder / "slice_0011.dcm")
    assert not window.open_path(folder)
    assert "slice_0011.dcm" in window.last_error and "truncated" in window.last_error
    assert window.banner_action.isVisible() and window.banner_action.text() == "Try without slice_0011.dcm"
    save_screenshot(window, "banner-load-without")
    window.banner_action.click()  # the user agrees
    qtbot.waitUntil(lambda: window.loading is None, timeout=30_000)
    vol = window.session.volume
    assert vol is not None and vol.dims == (24, 24, 11), window.last_error
    assert np.array_equal(vol.hu, hu[:11])  # the other slices, as written
    assert "left out 1 file as asked: slice_0011.dcm" in window.notice.text()
    assert not window.banner.isVisible()
    # The scene remembers what was left out: a render reads the same 11 slices.
    source = window.session.to_scene().volumes[0].source
    assert source.exclude == ["slice_0011.dcm"]


def test_leaving_out_a_middle_slice_is_refused_at_the_gap(window, qtbot, tmp_path):
    folder = tmp_path / "series"
    folder.mkdir()
    _series_with_strays(folder)
    _truncate(folder / "slice_0005.dcm")
    assert not window.open_path(folder)
    window.banner_action.click()
    qtbot.waitUntil(lambda: window.loading is None, timeout=30_000)
    assert window.session.volume is None
    assert "missing" in window.last_error and "invent anatomy" in window.last_error  # the loader's reason, shown
    assert not window.banner_action.isVisible()  # nothing more to offer: the gap is no broken file
