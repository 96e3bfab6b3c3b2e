"""The 3D preview's frame cadence: coarse frames while the user drags, wheels or edits; the full-quality
frame only once they pause, drawn once, and cancelled by interaction that comes before it; coarse frames
only while a GI render runs. Frames are counted by kind (the preview counts every frame VTK draws,
whoever asked for it), not timed."""

from __future__ import annotations

import pytest

# First: it skips this module, saying what to install, where Qt cannot open a window.
from qt_fixtures import _own_config, image_std, phantom_scene, save_screenshot, window  # noqa: F401, I001
from PySide6.QtCore import QPoint, QPointF, Qt  # noqa: E402
from PySide6.QtGui import QWheelEvent  # noqa: E402
from PySide6.QtWidgets import QApplication  # noqa: E402

from lvox.gui.preview_panel import PAUSE_MS  # noqa: E402


@pytest.fixture
def panel(window, qtbot, phantom_scene):
    """The phantom opened and its first still drawn; the frame counts cleared."""
    assert window.open_path(phantom_scene), window.last_error
    panel = window.preview
    qtbot.waitUntil(lambda: not panel._pending_volume and panel.preview.frames["full"] >= 1, timeout=30_000)
    qtbot.waitUntil(lambda: not panel._still.isActive() and not panel._full.isActive(), timeout=10_000)
    panel.preview.frames.clear()
    return panel


def _drag(qtbot, view, steps=6, pause_ms=30):
    """A left-button drag across the view (a trackball rotation), ``pause_ms`` between moves."""
    c = view.rect().center()
    qtbot.mousePress(view, Qt.MouseButton.LeftButton, pos=c)
    for k in range(1, steps + 1):
        qtbot.mouseMove(view, c + QPoint(12 * k, 5 * k))
        qtbot.wait(pause_ms)
    end = c + QPoint(12 * steps, 5 * steps)
    qtbot.mouseRelease(view, Qt.MouseButton.LeftButton, pos=end)


def _wheel(view, forward=True):
    pos = QPointF(view.rect().center())
    delta = 120 if forward else -120
    event = QWheelEvent(pos, QPointF(view.mapToGlobal(pos.toPoint())), QPoint(0, 0), QPoint(0, delta),
                        Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier, Qt.ScrollPhase.NoScrollPhase, False)
    QApplication.sendEvent(view, event)


def _after_pause(qtbot, panel):
    """Waits past the pause and the still it starts, then a while longer (a second full frame would show)."""
    qtbot.waitUntil(lambda: panel.preview.frames["full"] >= 1, timeout=PAUSE_MS + 20_000)
    qtbot.wait(PAUSE_MS + 300)


def test_a_drag_draws_coarse_frames_and_one_full_frame_after_the_pause(panel, qtbot, window):
    frames, view = panel.preview.frames, panel.view
    camera_before = window.session.scene.camera.position
    _drag(qtbot, view)
    assert frames["coarse"] >= 3, dict(frames)  # VTK drew the drag, at coarse quality
    assert frames["full"] == 0 and frames["medium"] == 0, dict(frames)
    assert panel._still.isActive()  # the still waits for the pause
    assert window.session.scene.camera.position != camera_before  # the drag moved the render camera
    save_screenshot(view, "preview-during-drag")  # (a repaint, and the one it schedules: coarse frames)
    qtbot.wait(50)
    coarse = frames["coarse"]
    qtbot.wait(PAUSE_MS // 3)
    assert frames["full"] == 0  # not paused long enough yet
    _after_pause(qtbot, panel)
    assert frames["full"] == 1, dict(frames)
    assert frames["coarse"] == coarse  # the echo of the moved camera drew nothing more
    assert not panel._still.isActive() and not panel._full.isActive()
    assert panel.preview.quality == "full"
    path = save_screenshot(view, "preview-after-pause")
    assert image_std(view.grab().toImage()) > 3, path


def test_drags_with_gaps_shorter_than_the_pause_never_draw_a_full_frame(panel, qtbot):
    frames, view = panel.preview.frames, panel.view
    # Each drag takes longer than the pause, and the gaps between them are more than half of it: a pause
    # timed from the press, or not restarted at the release, would fire.
    for _ in range(3):
        _drag(qtbot, view, steps=3, pause_ms=PAUSE_MS // 2)
        qtbot.wait(PAUSE_MS * 3 // 5)
    assert frames["full"] == 0 and frames["medium"] == 0, dict(frames)
    _after_pause(qtbot, panel)
    assert frames["full"] == 1, dict(frames)


def test_wheel_zooms_draw_coarse_frames_until_the_pause(panel, qtbot):
    frames, view = panel.preview.frames, panel.view
    distance = panel.preview.plotter.camera.distance
    for forward in (True, True, False, True):
        _wheel(view, forward)
        qtbot.wait(40)
    assert panel.preview.plotter.camera.distance != distance
    assert frames["coarse"] >= 4 and frames["full"] == 0 and frames["medium"] == 0, dict(frames)
    _after_pause(qtbot, panel)
    assert frames["full"] == 1, dict(frames)


def test_interaction_cancels_a_pending_full_frame(panel, qtbot):
    frames, view = panel.preview.frames, panel.view
    panel.preview.frame_seconds["full"] = 5.0  # as on a real scan: a slow full frame gets a medium one first
    panel._draw_still()  # the pause ended: the medium frame is drawn, the full one due STEP_MS later
    assert frames["medium"] == 1 and panel._full.isActive()
    _wheel(view)  # the user goes on before it
    assert not panel._full.isActive() and panel._still.isActive()
    assert panel.preview.quality == "coarse"
    qtbot.wait(PAUSE_MS // 3)
    assert frames["full"] == 0, dict(frames)
    _after_pause(qtbot, panel)
    # One still for the pause after the wheel: its medium frame, then its full one.
    assert frames["full"] == 1 and frames["medium"] == 2, dict(frames)


def test_a_fast_full_frame_needs_no_medium_one(panel, qtbot):
    frames = panel.preview.frames
    panel.preview.frame_seconds["full"] = 0.01
    panel.request_render(True)  # an edit
    _after_pause(qtbot, panel)
    assert frames["full"] == 1 and frames["medium"] == 0, dict(frames)


def test_a_tf_edit_draws_a_coarse_frame_at_once_and_the_still_after_the_pause(panel, qtbot, window):
    from lvox.transfer import TransferFunction

    frames = panel.preview.frames
    tf = window.session.transfer_function
    for scale in (0.8, 0.6, 0.4):
        window.session.set_transfer_function(TransferFunction(**{**tf.model_dump(), "density_scale": scale}),
                                             record=False)
        assert frames["full"] == 0
        qtbot.wait(PAUSE_MS // 4)
    assert frames["coarse"] >= 3, dict(frames)
    _after_pause(qtbot, panel)
    assert frames["full"] == 1, dict(frames)


def test_a_change_during_a_drag_waits_for_the_pause(panel, qtbot):
    frames, view = panel.preview.frames, panel.view
    c = view.rect().center()
    qtbot.mousePress(view, Qt.MouseButton.LeftButton, pos=c)
    qtbot.mouseMove(view, c + QPoint(15, 0))
    panel.request_render(False)  # e.g. an overlay toggled mid-drag: shown coarse, the still still waits
    qtbot.wait(PAUSE_MS + 200)  # the button is still down: no pause
    assert frames["full"] == 0 and frames["medium"] == 0, dict(frames)
    qtbot.mouseRelease(view, Qt.MouseButton.LeftButton, pos=c + QPoint(15, 0))
    _after_pause(qtbot, panel)
    assert frames["full"] == 1, dict(frames)


def test_during_a_gi_render_only_coarse_frames_are_drawn(panel, qtbot):
    frames, view = panel.preview.frames, panel.view
    panel.busy = lambda: True
    _drag(qtbot, view)
    qtbot.wait(2 * PAUSE_MS + 300)
    assert frames["full"] == 0 and frames["medium"] == 0 and frames["coarse"] >= 3, dict(frames)
    assert panel._still_owed
    panel.busy = lambda: False
    panel.render_stopped()
    _after_pause(qtbot, panel)
    assert frames["full"] == 1 and not panel._still_owed, dict(frames)
