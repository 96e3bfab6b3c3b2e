"""The raw dialog in a real Qt window: a folder of headerless slices as the Stanford archive ships them
(big-endian int16 with -2000 padding, numbered files, notes beside them), a file of it, typed dims, and
the sidecar written only once the volume has opened."""

from __future__ import annotations

import numpy as np
import pytest

from qt_fixtures import _own_config, save_screenshot, window  # noqa: F401, I001


def _slice_folder(folder, n=12, side=64, dtype=">i2", padding=-2000, notes=True):
    """Slices 1..n of a smooth ball in padding, as the Stanford bunny's folder holds them."""
    folder.mkdir()
    rng = np.random.default_rng(7)
    y, x = np.mgrid[:side, :side]
    for z in range(n):
        r = np.hypot(x - side / 2, y - side / 2) / (side / 3)
        plane = np.where(r < 1, 900 * (1 - r) + 100 + z, padding) + rng.integers(-3, 4, (side, side))
        (folder / str(z + 1)).write_bytes(plane.astype(dtype).tobytes())
    if notes:
        (folder / "README.txt").write_text("a bunny, 12 slices")
        (folder / "load.par").write_text("w 64 h 64")
    return folder


def _drive(dialogs, spacing=None):
    """An ask_raw that builds the real dialog, types ``spacing`` if given, and answers what it shows
    (no exec: nothing to click)."""
    def ask(path):
        from lvox.gui.raw_dialog import RawDialog

        dialog = RawDialog(path)
        dialogs.append(dialog)
        for box, v in zip(dialog.spacing, spacing or ()):
            box.setValue(v)
        return dialog.data_path, dialog.options()
    return ask


def test_a_folder_of_big_endian_slices_opens_with_guessed_layout(window, qtbot, tmp_path):
    from lvox.io.raw import read_sidecar, sidecar_path

    folder = _slice_folder(tmp_path / "bunny")
    dialogs = []
    window.ask_raw = _drive(dialogs, spacing=(0.5, 0.5, 2.5))
    assert window.open_path(folder), window.last_error  # a raw slice folder asks, not a banner with dims=
    dialog = dialogs[0]
    qtbot.addWidget(dialog)
    assert dialog.is_folder and not dialog.dims[2].isEnabled()  # nz is the file count
    assert dialog.current_dims() == (64, 64, 12)
    assert (dialog.dtype.currentText(), dialog.endian.currentText()) == ("int16", "big")
    assert "README.txt" in dialog.source_label.text() and "load.par" in dialog.source_label.text()
    assert dialog.preview_range[0] == pytest.approx(-2000, abs=5)  # the padding, read signed
    assert not dialog.preview.pixmap().isNull()
    vol = window.session.volume
    assert vol.dims == (64, 64, 12)
    assert float(vol.hu.min()) >= -2003 and float(vol.hu.max()) < 1100  # not 63 536: signed, big-endian
    side = read_sidecar(folder)  # remembered once it opened
    assert side["dtype"] == "int16" and side["endian"] == "big" and tuple(side["dims"]) == (64, 64, 12)
    assert tuple(side["spacing"]) == (0.5, 0.5, 2.5) and np.allclose(vol.spacing, (0.5, 0.5, 2.5))
    assert sidecar_path(folder).name == "bunny.json"
    dialog.show()
    qtbot.waitExposed(dialog)
    save_screenshot(dialog, "raw-dialog-slice-folder")
    # Read wrongly (little-endian), the same slice is noise: the preview's range says so.
    dialog.endian.setCurrentText("little")
    assert dialog.preview_range[1] - dialog.preview_range[0] > 10_000


def test_a_failed_open_writes_no_sidecar_and_the_answer_is_asked_again(window, tmp_path):
    from lvox.io.raw import sidecar_path

    folder = _slice_folder(tmp_path / "bunny", n=4)
    asked = []

    def wrong(path):
        asked.append(path)
        return {"dims": (60, 60, 4), "dtype": "int16", "endian": "big"}  # 60x60 slices: not 8192 bytes

    window.ask_raw = wrong
    assert not window.open_path(folder)
    assert "8192" in window.last_error and window.banner.isVisible()
    assert not sidecar_path(folder).exists()
    assert not window.open_path(folder) and len(asked) == 2  # nothing remembered: asked again


def test_a_file_of_a_slice_folder_offers_the_whole_folder(qtbot, tmp_path):
    from lvox.gui.raw_dialog import RawDialog

    folder = _slice_folder(tmp_path / "bunny", n=6)
    dialog = RawDialog(folder / "3")
    qtbot.addWidget(dialog)
    assert dialog.whole_folder.isChecked() and "6 slices" in dialog.whole_folder.text()
    assert dialog.data_path == folder and dialog.current_dims() == (64, 64, 6)
    dialog.whole_folder.setChecked(False)  # one slice only
    assert dialog.data_path == folder / "3" and dialog.current_dims()[2] != 6
    assert dialog.dims_fit()


def test_two_volumes_side_by_side_are_not_taken_for_slices(qtbot, tmp_path):
    from lvox.gui.raw_dialog import RawDialog

    for name in ("scan1.raw", "scan2.raw"):
        (tmp_path / name).write_bytes(np.zeros(32 ** 3, "<i2").tobytes())
    dialog = RawDialog(tmp_path / "scan1.raw")
    qtbot.addWidget(dialog)
    assert not dialog.whole_folder.isChecked()  # offered, not chosen: two files may be two scans
    assert dialog.data_path == tmp_path / "scan1.raw" and dialog.current_dims() == (32, 32, 32)


def test_reopening_keeps_the_sidecar_fields_the_dialog_does_not_show(window, tmp_path):
    from lvox.io.raw import read_sidecar, save_sidecar

    path = tmp_path / "cube.raw"
    path.write_bytes(np.full(16 ** 3, 500, "<i2").tobytes())
    save_sidecar(path, dims=(16, 16, 16), dtype="int16", origin=(10.0, 20.0, 30.0), slope=2.0)
    window.ask_raw = _drive([])
    assert window.open_raw(path, wait=True), window.last_error
    side = read_sidecar(path)
    assert side["origin"] == (10.0, 20.0, 30.0) and side["slope"] == 2.0


def test_a_slice_folder_without_slices_is_an_error_in_the_banner(window, tmp_path):
    folder = tmp_path / "notes"
    folder.mkdir()
    (folder / "README.txt").write_text("no data here")
    window.ask_raw = _drive([])
    assert not window.open_raw(folder)
    assert "no slice files" in window.last_error and window.banner.isVisible()


def test_typed_dims_survive_a_type_change_while_they_fit(qtbot, tmp_path):
    from lvox.gui.raw_dialog import RawDialog

    path = tmp_path / "scan.raw"
    path.write_bytes(np.zeros(32 * 32 * 32, np.int16).tobytes())
    dialog = RawDialog(path)
    qtbot.addWidget(dialog)
    assert dialog.proposals.itemData(0) == (32, 32, 32) and dialog.current_dims() == (32, 32, 32)
    for box, v in zip(dialog.dims, (64, 32, 16)):
        box.setValue(v)
    assert dialog.dims_typed
    dialog.dtype.setCurrentText("uint16")  # the same size per value: the typed dims still fit
    assert dialog.current_dims() == (64, 32, 16) and dialog.note.text() == ""
    dialog.dtype.setCurrentText("uint8")  # twice the values: they no longer fit, and the dialog says so
    assert dialog.current_dims() == dialog.proposals.itemData(0) != (64, 32, 16)
    assert "64 x 32 x 16" in dialog.note.text() and "do not fit" in dialog.note.text()
    for box, v in zip(dialog.dims, (10, 10, 10)):
        box.setValue(v)
    ok = dialog.buttons.button(dialog.buttons.StandardButton.Ok)
    assert not ok.isEnabled() and "do not fit" in dialog.preview.text()


def test_the_menu_opens_a_slice_folder(window):
    texts = [a.text() for a in window.menuBar().actions()[0].menu().actions()]
    assert "Open raw s&lice folder…" in texts
