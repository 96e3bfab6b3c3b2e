"""The volume's clip in the app (issue 17 item 2): the Volume menu turns the crop box on at the volume's bounds;
dragging a crop-box edge or a clip plane's line in a slice view moves it in the model on release; the 3D
preview's volume mapper is cut by the model's clip, its handles follow the model; a render after a drag is
dark where the cut part was; window/level drags away from the edges still work."""

from __future__ import annotations

import numpy as np
import pytest

# First: it skips this module, saying what to install, where Qt cannot open a window.
from qt_fixtures import _own_config, phantom_scene, save_screenshot, window  # noqa: F401, I001
from PySide6.QtCore import QPoint, QPointF, Qt  # noqa: E402


def _point(p: QPointF) -> QPoint:
    return QPoint(round(p.x()), round(p.y()))


def _drag(qtbot, view, start: QPoint, end: QPoint, steps: int = 4) -> None:
    qtbot.mousePress(view, Qt.MouseButton.LeftButton, pos=start)
    for k in range(1, steps + 1):
        qtbot.mouseMove(view, start + (end - start) * (k / steps))
    qtbot.mouseRelease(view, Qt.MouseButton.LeftButton, pos=end)


def _open_with_box(window, phantom_scene):
    window.open_path(phantom_scene)
    window.clip_menu.crop_box.trigger()  # the menu, as a user would
    return window.session


def test_the_crop_box_starts_at_the_volume_bounds(window, phantom_scene):
    session = _open_with_box(window, phantom_scene)
    lo, hi = session.volume.world_bounds()
    box = session.clip().box
    assert np.allclose(box.min, lo) and np.allclose(box.max, hi)
    assert window.clip_menu.crop_box.isChecked() and session.dirty
    window.clip_menu.crop_box.trigger()
    assert session.clip() is None and not window.clip_menu.crop_box.isChecked()


@pytest.mark.parametrize("view_name, face, axis", [("axial", "x max", 0), ("coronal", "z max", 2),
                                                   ("sagittal", "y min", 1)])
def test_dragging_a_slice_edge_moves_that_face(window, qtbot, phantom_scene, view_name, face, axis):
    session = _open_with_box(window, phantom_scene)
    view = window.slice_views[view_name]
    qtbot.waitUntil(lambda: face in view.clip_overlay()["box"], timeout=5000)
    before = session.clip().box
    a, b = view.clip_overlay()["box"][face]
    # Grab 2 px inside the edge, a quarter along it (away from the edge's orientation letter).
    grab = QPointF(a.x() + 0.25 * (b.x() - a.x()), a.y() + 0.25 * (b.y() - a.y()))
    inward = QPointF(view.image_rect().center().x() - grab.x(), view.image_rect().center().y() - grab.y())
    inward = QPointF(np.sign(inward.x()) if abs(b.y() - a.y()) > abs(b.x() - a.x()) else 0.0,
                     np.sign(inward.y()) if abs(b.x() - a.x()) >= abs(b.y() - a.y()) else 0.0)
    start = _point(grab + inward * 2)
    assert view.clip_item_at(QPointF(start)) == ("box", face)
    pixels = 30
    end = start + _point(inward * pixels)
    w0 = session.window
    _drag(qtbot, view, start, end)
    after = session.clip().box
    moved = np.asarray(after.max if face.endswith("max") else after.min) - np.asarray(
        before.max if face.endswith("max") else before.min)
    # Screen "inward" is towards lower values for a max face; the mm through the view's pixel scale.
    expected = pixels * view.mm_per_pixel()
    assert moved[axis] == pytest.approx(-expected if face.endswith("max") else expected, abs=1e-6)
    assert np.count_nonzero(moved) == 1  # only that face moved
    assert session.window == w0  # an edge drag is no window/level drag
    # The other views redraw their overlay from the model.
    other = window.slice_views["axial" if view_name != "axial" else "coronal"]
    assert other.shown_clip() == session.clip()


def test_window_level_drag_away_from_the_edges_and_a_click_on_one(window, qtbot, phantom_scene):
    session = _open_with_box(window, phantom_scene)
    ax = window.slice_views["axial"]
    c = ax.image_rect().center().toPoint()
    assert ax.clip_item_at(QPointF(c)) is None
    w0, l0, box0 = session.window, session.level, session.clip().box
    _drag(qtbot, ax, c, c + QPoint(40, 20))
    assert session.window > w0 and session.level > l0 and session.clip().box == box0
    # A click (no drag) on an edge still moves the crosshair.
    a, b = ax.clip_overlay()["box"]["x min"]
    on_edge = QPoint(round(a.x()) + 1, round(0.3 * a.y() + 0.7 * b.y()))
    qtbot.mouseClick(ax, Qt.MouseButton.LeftButton, pos=on_edge)
    assert ax.cursor == ax.voxel_at(QPointF(on_edge)) and session.clip().box == box0


def test_dragging_a_clip_plane_line_moves_it_along_its_normal(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    session = window.session
    window.clip_menu.add_plane.trigger()
    plane = session.clip().planes[0]
    assert plane.normal == (0.0, 1.0, 0.0)  # keeps the posterior half
    ax = window.slice_views["axial"]
    a, b = ax.clip_overlay()["planes"][0]
    assert abs(a.y() - b.y()) < 1e-6  # y is down the axial view: a horizontal line
    start = QPoint(round(0.3 * a.x() + 0.7 * b.x()), round(a.y()) + 1)
    assert ax.clip_item_at(QPointF(start)) == ("plane", 0)
    _drag(qtbot, ax, start, start + QPoint(0, 25))
    moved = np.asarray(session.clip().planes[0].point) - np.asarray(plane.point)
    assert moved[1] == pytest.approx(25 * ax.mm_per_pixel(), abs=1e-6) and moved[0] == moved[2] == 0
    assert session.clip().planes[0].normal == plane.normal


def test_the_3d_preview_is_cut_by_the_model_clip_and_follows_it(window, qtbot, phantom_scene):
    session = _open_with_box(window, phantom_scene)
    qtbot.waitUntil(lambda: window.preview.preview.volume_actor is not None, timeout=10000)
    qtbot.waitUntil(lambda: not window.preview._pending_volume, timeout=10000)
    preview = window.preview

    def same(a, b):
        return len(a) == len(b) and all(np.allclose(x, y, atol=1e-9) for x, y in zip(a, b))

    assert same(preview.preview.clipping_planes(), session.clip().half_spaces())
    lo, hi = session.volume.world_bounds()
    # Model -> view: a clip set elsewhere (as a loaded scene's) cuts the mapper and moves the handles.
    session.set_clip({"box": {"min": [lo[0], lo[1], lo[2]], "max": [0.0, hi[1], hi[2]]},
                      "planes": [{"point": [0.0, 0.0, 5.0], "normal": [0.0, 0.0, -1.0]}]})
    assert same(preview.preview.clipping_planes(), session.clip().half_spaces())
    widgets = preview.clip_widgets
    assert widgets.box_widget is not None and len(widgets.plane_widgets) == 1
    assert np.allclose(widgets.box()[1], (0.0, hi[1], hi[2]), atol=1e-6)
    assert np.allclose(widgets.planes()[0][0], (0, 0, 5)) and np.allclose(widgets.planes()[0][1], (0, 0, -1))
    # ... and the slice views redraw theirs.
    assert window.slice_views["axial"].clip_overlay()["box"]["x max"][0].x() == pytest.approx(
        window.slice_views["axial"].image_rect().center().x(), abs=1.0)
    # Widgets -> model: the end of a handle's drag sets the session's clip.
    widgets.box_widget.GetRepresentation().PlaceWidget([lo[0], -10.0, lo[1], hi[1], lo[2], hi[2]])
    widgets._ended()
    assert session.clip().box.max[0] == pytest.approx(-10.0)
    assert same(preview.preview.clipping_planes(), session.clip().half_spaces())
    session.reset_clip()
    assert preview.preview.clipping_planes() == [] and widgets.box_widget is None and not widgets.plane_widgets


def test_a_render_after_the_drag_is_dark_where_the_cut_part_was(window, qtbot, phantom_scene):
    import lvox

    session = _open_with_box(window, phantom_scene)
    ax = window.slice_views["axial"]
    a, b = ax.clip_overlay()["box"]["x max"]  # the patient's left, on the right of the axial view
    start = QPoint(round(a.x()) - 2, round(0.3 * a.y() + 0.7 * b.y()))
    end = QPoint(round(ax.image_rect().center().x()), start.y())
    _drag(qtbot, ax, start, end)
    assert session.clip().box.max[0] == pytest.approx(0.0, abs=2 * ax.mm_per_pixel())

    def render(scene):
        data = scene.to_dict()
        data["meshes"], data["film"] = [], {"width": 48, "height": 36}
        data["camera"] = {"position": [0.0, -170.0, 0.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0],
                          "fov_y": 40}  # from the front (-y), the phantom filling half the film
        data["integrator"] = {"name": "direct", "settings": {"spp": 2}}
        return np.asarray(lvox.render(lvox.Scene.from_dict(data), seed=1, threads=2).image)[..., :3].mean(axis=2)

    clipped = render(session.to_scene())
    session.reset_clip()
    whole = render(session.to_scene())
    # The camera looks from the front (-y): the patient's left (+x) is the image's right half.
    w = whole.shape[1]
    right, left = (slice(None), slice(w // 2 + 2, None)), (slice(None), slice(None, w // 2 - 2))
    assert whole[right].mean() > 0.2 * whole[left].mean() > 0  # the uncut phantom shows on both sides
    assert clipped[right].mean() < 0.05 * whole[right].mean()  # dark where the cut part was
    assert clipped[left].mean() == pytest.approx(whole[left].mean(), rel=0.25)  # the rest as before


def test_screenshots_of_the_clip_in_the_slices_and_the_3d_view(window, qtbot, phantom_scene):
    session = _open_with_box(window, phantom_scene)
    lo, hi = session.volume.world_bounds()
    session.set_clip({"box": {"min": [lo[0] + 8, lo[1] + 6, lo[2] + 4], "max": [hi[0] - 6, hi[1] - 10, hi[2] - 8]},
                      "planes": [{"point": [0.0, 0.0, 0.0], "normal": [0.6, 0.8, 0.0]}]})
    session.set_camera((-140.0, -230.0, 110.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 40.0)  # near, from front left
    qtbot.waitUntil(lambda: window.preview.preview.volume_actor is not None, timeout=10000)
    window.preview.preview.render()
    for name, view in window.slice_views.items():
        save_screenshot(view, f"clip_slice_{name}")
        overlay = view.clip_overlay()
        assert overlay["box"]
    assert window.slice_views["axial"].clip_overlay()["planes"]
    save_screenshot(window.preview.view, "clip_3d_view")
    save_screenshot(window, "clip_window")


def test_dragging_the_3d_box_handle_sets_the_model_when_the_drag_ends(window, qtbot, phantom_scene):
    session = _open_with_box(window, phantom_scene)
    qtbot.waitUntil(lambda: not window.preview._pending_volume, timeout=10000)
    session.set_camera((0.0, -300.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 40.0)  # from the front
    view, preview = window.preview.view, window.preview.preview
    preview.render()
    renderer = view.renderer

    def display(point):
        renderer.SetWorldPoint(*point, 1.0)
        renderer.WorldToDisplay()
        return renderer.GetDisplayPoint()[:2]

    box0 = session.clip().box
    (x0, y0), (x1, y1) = display((box0.max[0], 0.0, 0.0)), display((box0.max[0] - 30.0, 0.0, 0.0))
    iren = view.iren.interactor  # VTK's own events, as the native view gets them from the mouse
    iren.SetEventInformation(int(x0), int(y0), 0, 0)
    iren.MouseMoveEvent()
    iren.LeftButtonPressEvent()
    for t in (0.25, 0.5, 0.75, 1.0):
        iren.SetEventInformation(int(x0 + t * (x1 - x0)), int(y0 + t * (y1 - y0)), 0, 0)
        iren.MouseMoveEvent()
    assert session.clip().box == box0  # during the drag: the view only
    assert preview.clipping_planes()[0][3] == pytest.approx(box0.max[0] - 30.0, abs=2.0)
    iren.LeftButtonReleaseEvent()
    box = session.clip().box
    assert box.max[0] == pytest.approx(box0.max[0] - 30.0, abs=2.0)
    assert box.min == box0.min and box.max[1:] == box0.max[1:]
    assert window.slice_views["axial"].shown_clip().box == box  # the slices follow the model
