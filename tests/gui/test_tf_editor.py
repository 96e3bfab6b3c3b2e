"""The transfer-function editor on values that span a wide range: the axis follows the data's robust
range, zooms and pans, has labelled ticks, reads out the point under the mouse, and the panel's
numeric entry edits the session's function (one edit, one undo step) and follows it back."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

# First: it skips this module, saying what to install, where Qt cannot open a window.
from qt_fixtures import _own_config, phantom_scene, save_screenshot, window  # noqa: F401, I001
from PySide6.QtCore import QPoint, QPointF, Qt  # noqa: E402
from PySide6.QtGui import QWheelEvent  # noqa: E402
from PySide6.QtWidgets import QApplication  # noqa: E402

from lvox.model.session import Session, scene_around_volume  # noqa: E402
from lvox.transfer import TransferFunction  # noqa: E402
from lvox.volume import Volume  # noqa: E402

#: A function with one point far beyond any data (30 000 HU) and colour stops inside the data.
WIDE_TF = TransferFunction(name="wide", density_scale=1.0,
                           opacity=[(-1000.0, 0.0), (200.0, 0.1), (800.0, 0.6), (30_000.0, 1.0)],
                           color=[(-1000.0, 0.2, 0.1, 0.1), (300.0, 0.9, 0.5, 0.3), (1500.0, 1.0, 1.0, 0.9)])


def _wide_volume(seed=0):
    """Float values from -2000 to 63 536, almost all in -1000..2000 (air, tissue, bone)."""
    rng = np.random.default_rng(seed)
    hu = np.concatenate([np.full(6000, -1000.0), rng.uniform(-1000, 2000, 9000), rng.normal(40, 30, 9000)])
    hu = rng.permutation(hu)
    hu[:12], hu[12:24] = -2000.0, 63_536.0  # a few padding / saturated voxels at both ends
    return Volume.from_spacing(hu.reshape(24, 25, 40).astype(np.float32), (1.0, 1.0, 1.0))


@pytest.fixture
def panel(qtbot):
    from lvox.gui.tf_panel import TransferFunctionPanel

    session = Session()
    volume = _wide_volume()
    scene = scene_around_volume({"kind": "generator", "name": "shepp_logan_head"}, volume, tf="bone")
    session.set_scene(scene, volume)
    session.set_transfer_function(WIDE_TF)
    errors = []
    p = TransferFunctionPanel(session, errors.append)
    qtbot.addWidget(p)
    p.resize(520, 560)
    p.show()
    qtbot.waitExposed(p)
    p.errors = errors
    return p


def _wheel(widget, pos: QPoint, notches: float) -> None:
    global_pos = widget.mapToGlobal(pos)
    event = QWheelEvent(QPointF(pos), QPointF(global_pos), QPoint(0, 0), QPoint(0, int(120 * notches)),
                        Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier, Qt.ScrollPhase.NoScrollPhase, False)
    QApplication.sendEvent(widget, event)


def test_the_axis_shows_the_data_range_and_marks_points_beyond_it(panel):
    editor = panel.editor
    lo, hi = editor.hu_range
    assert -1200.0 < lo < -1000.0 and 2000.0 < hi < 2300.0, editor.hu_range  # not -2000 .. 63 536, nor 30 000
    assert editor.off_view_points() == ([], [3])
    edge = editor.point_position(3)
    assert edge.x() == editor.curve_rect().right()  # drawn at the edge, where it can be grabbed
    ticks = editor.hu_ticks()
    steps = {round(b[0] - a[0], 6) for a, b in pairwise(ticks)}
    assert len(ticks) >= 4 and len(steps) == 1 and steps.pop() in (250.0, 500.0, 1000.0), ticks
    assert all(label == f"{v:.0f}" for v, label in ticks)
    save_screenshot(panel, "tf-editor-wide-range")


def test_wheel_zooms_about_the_cursor_pan_moves_and_fit_goes_back(panel, qtbot):
    editor = panel.editor
    fitted = editor.hu_range
    r = editor.curve_rect()
    cursor = QPoint(int(r.left() + 0.3 * r.width()), int(r.center().y()))
    hu_under_cursor = editor.hu_of(cursor.x())
    _wheel(editor, cursor, 3)
    lo, hi = editor.hu_range
    assert hi - lo < 0.7 * (fitted[1] - fitted[0])
    assert editor.hu_of(cursor.x()) == pytest.approx(hu_under_cursor, abs=1e-6)
    ticks = editor.hu_ticks()
    assert ticks[0][0] >= lo and ticks[-1][0] <= hi and len(ticks) >= 3
    save_screenshot(panel, "tf-editor-zoomed")
    # An edit no longer refits a zoomed view.
    before_tf = panel.session.transfer_function
    editor.select("opacity", 1)
    panel.set_point_opacity(0.2)
    assert editor.hu_range == (lo, hi)
    # Middle-drag pans: dragging to the right shows lower HU.
    start, end = cursor, cursor + QPoint(80, 0)
    qtbot.mousePress(editor, Qt.MouseButton.MiddleButton, pos=start)
    qtbot.mouseMove(editor, end)
    qtbot.mouseRelease(editor, Qt.MouseButton.MiddleButton, pos=end)
    shift = 80 / r.width() * (hi - lo)
    assert editor.hu_range == pytest.approx((lo - shift, hi - shift), abs=1e-6)
    # Shift+drag pans too, and never moves a point.
    tf = panel.session.transfer_function
    grab = editor.point_position(1).toPoint()
    qtbot.mousePress(editor, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ShiftModifier, pos=grab)
    qtbot.mouseMove(editor, grab - QPoint(40, 0))
    qtbot.mouseRelease(editor, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ShiftModifier, pos=grab - QPoint(40, 0))
    assert panel.session.transfer_function is tf
    assert editor.hu_range[0] > lo - shift
    qtbot.mouseClick(panel.fit_button, Qt.MouseButton.LeftButton)
    assert editor.hu_range == fitted
    panel.session.set_transfer_function(before_tf)


def test_dragging_a_point_at_the_edge_up_keeps_its_hu(panel, qtbot):
    editor = panel.editor
    start = editor.point_position(3).toPoint()  # 30 000 HU, beyond the view
    end = start + QPoint(0, int(editor.curve_rect().height() * 0.4))
    qtbot.mousePress(editor, Qt.MouseButton.LeftButton, pos=start)
    qtbot.mouseMove(editor, end)
    qtbot.mouseRelease(editor, Qt.MouseButton.LeftButton, pos=end)
    hu, opacity = panel.session.transfer_function.opacity[3]
    assert hu == pytest.approx(30_000.0, abs=2.0) and opacity < 0.7
    panel.session.undo()
    assert panel.session.transfer_function == WIDE_TF


def test_numeric_entry_edits_the_model_and_follows_undo_and_presets(panel, qtbot):
    editor, session = panel.editor, panel.session
    assert not panel.point_opacity.isEnabled()  # nothing selected yet
    qtbot.mouseClick(editor, Qt.MouseButton.LeftButton, pos=editor.point_position(2).toPoint())
    assert editor.selected == ("opacity", 2)
    assert panel.point_hu.value() == 800.0 and panel.point_opacity.value() == pytest.approx(0.6)
    # View -> model: typing an opacity is one edit, one undo step.
    box = panel.point_opacity
    box.lineEdit().selectAll()
    qtbot.keyClicks(box.lineEdit(), "0.25")
    qtbot.keyClick(box.lineEdit(), Qt.Key.Key_Return)
    assert session.transfer_function.opacity[2] == (800.0, 0.25)
    # HU: kept between the neighbours (200 and 30 000).
    hu_box = panel.point_hu
    hu_box.lineEdit().selectAll()
    qtbot.keyClicks(hu_box.lineEdit(), "1234.5")
    qtbot.keyClick(hu_box.lineEdit(), Qt.Key.Key_Return)
    assert session.transfer_function.opacity[2] == (1234.5, 0.25)
    # Colour: the gradient at the point's HU, through a stop there.
    panel.set_point_color((0.0, 0.5, 1.0))
    assert editor.color_at(1234.5) == (0.0, 0.5, 1.0)
    assert "#0080ff" in panel.point_color.styleSheet()
    # Model -> view: undo brings the numbers back, one step at a time.
    session.undo()
    assert editor.color_at(1234.5) != (0.0, 0.5, 1.0)
    session.undo()
    assert panel.point_hu.value() == 800.0 and panel.point_opacity.value() == 0.25
    session.undo()  # three edits, three steps: back to the function exactly
    assert session.transfer_function == WIDE_TF and panel.point_opacity.value() == pytest.approx(0.6)
    session.undo()
    assert session.transfer_function.name == "bone"  # the scene's own, from before WIDE_TF
    session.redo()
    # A preset with fewer points: the selection stays valid or goes.
    panel.apply_preset(("builtin", "skin"))
    n = len(session.transfer_function.opacity)
    if editor.selected is None:
        assert not panel.point_hu.isEnabled()
    else:
        assert editor.selected[1] < n
        assert panel.point_hu.value() == session.transfer_function.opacity[editor.selected[1]][0]


def test_hovering_a_point_reads_out_its_hu_opacity_and_colour(panel, qtbot):
    editor = panel.editor
    qtbot.mouseMove(editor, editor.point_position(2).toPoint())
    qtbot.waitUntil(lambda: "point 3" in panel.readout.text(), timeout=2000)
    text = panel.readout.text()
    assert "800 HU" in text and "opacity 0.600" in text and "#" in text, text
    # A colour stop in the strip.
    qtbot.mouseMove(editor, editor.stop_position(1).toPoint())
    qtbot.waitUntil(lambda: "colour stop 2" in panel.readout.text(), timeout=2000)
    assert "300 HU" in panel.readout.text()
    # Empty space: the cursor's HU and the curve there.
    r = editor.curve_rect()
    empty = QPoint(int(editor.x_of(500.0)), int(r.top() + 0.1 * r.height()))
    qtbot.mouseMove(editor, empty)
    qtbot.waitUntil(lambda: "curve opacity" in panel.readout.text(), timeout=2000)
    hu = float(panel.readout.text().split(" HU")[0])
    assert abs(hu - 500.0) < 20.0
    qtbot.mouseMove(editor, editor.point_position(2).toPoint())
    qtbot.waitUntil(lambda: "point 3" in panel.readout.text(), timeout=2000)
    save_screenshot(panel, "tf-editor-readout")


def test_in_the_window_the_phantom_opens_on_its_range(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    panel = window.tf_panel
    lo, hi = panel.editor.hu_range
    assert -1200.0 < lo <= -1000.0 and 1100.0 <= hi < 1300.0, (lo, hi)  # the phantom: air .. skull (1100)
    _, right = panel.editor.off_view_points()
    assert right == [len(window.session.transfer_function.opacity) - 1]  # skin_and_bone's 3071 HU point
    qtbot.mouseClick(panel.editor, Qt.MouseButton.LeftButton, pos=panel.editor.point_position(4).toPoint())
    panel.set_point_opacity(0.33)
    assert window.session.transfer_function.opacity[4][1] == 0.33
    save_screenshot(window, "tf-editor-in-window")
