"""A slice view on its own, in a real Qt window: paging with the keys, the scale bar, the ruler, the overlay
texts' layout and backing, and the auto window (issue 18)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

# First: it skips this module, saying what to install, where Qt cannot open a window.
from qt_fixtures import _own_config, image_std, save_screenshot  # noqa: F401, I001
from PySide6.QtCore import QPoint, QPointF, QRectF, Qt  # noqa: E402
from PySide6.QtGui import QFontMetricsF, QImage  # noqa: E402

from lvox.gui.slice_view import SCALE_BAR_MM, SliceView  # noqa: E402
from lvox.model.session import Session  # noqa: E402
from lvox.model.slices import VIEWS, SliceGeometry  # noqa: E402
from lvox.model.windowing import auto_window  # noqa: E402
from lvox.volume import Volume  # noqa: E402

SPACING = (0.5, 0.5, 2.5)  # x, y, z mm: thick slices, as many CTs
SHAPE = (16, 40, 48)  # nz, ny, nx: 40 x 20 x 24 mm (z, y, x)
# Physical (across, down) extent of each view of SHAPE at SPACING [mm], worked out by hand.
EXTENT_MM = {"axial": (24.0, 20.0), "coronal": (24.0, 40.0), "sagittal": (20.0, 40.0)}


def _view(qtbot, hu, spacing=SPACING, view="axial", size=(600, 400)):
    session = Session()
    session.volume = Volume.from_spacing(np.asarray(hu), spacing=spacing)
    widget = SliceView(session, view)
    qtbot.addWidget(widget)
    widget.resize(*size)
    widget.show()
    qtbot.waitExposed(widget)
    widget.set_geometry(SliceGeometry(session.volume.world_from_voxel, session.volume.hu.shape))
    session.window_changed.connect(widget.refresh)  # what MainWindow does for its views
    return session, widget


def _noise(seed=0, shape=SHAPE):
    return np.random.default_rng(seed).integers(-200, 1200, size=shape).astype(np.int16)


def _pixels(image: QImage) -> np.ndarray:
    img = image.convertToFormat(QImage.Format.Format_RGB888)
    a = np.frombuffer(img.constBits(), np.uint8, img.sizeInBytes()).reshape(img.height(), img.bytesPerLine())
    return a[:, : 3 * img.width()].reshape(img.height(), img.width(), 3).copy()


def _crop(pixels, rect: QRectF):
    r = rect.toAlignedRect()
    return pixels[r.top(): r.bottom() + 1, r.left(): r.right() + 1]


# ----------------------------------------------------------------------------- keys


def test_keys_page_the_slices_and_stop_at_the_ends(qtbot):
    _, view = _view(qtbot, _noise(), view="sagittal")
    n = view.geometry_.count("sagittal")
    assert n == 48 and view.page_step() == 5  # 10 % of 48, rounded
    qtbot.keyClick(view, Qt.Key.Key_Home)
    assert view.index == 0
    qtbot.keyClick(view, Qt.Key.Key_Down)  # before the first slice: stays
    assert view.index == 0
    qtbot.keyClick(view, Qt.Key.Key_Up)
    assert view.index == 1
    qtbot.keyClick(view, Qt.Key.Key_PageUp)
    assert view.index == 6
    qtbot.keyClick(view, Qt.Key.Key_PageDown)
    qtbot.keyClick(view, Qt.Key.Key_PageDown)  # past the first: clamped
    assert view.index == 0
    qtbot.keyClick(view, Qt.Key.Key_End)
    assert view.index == n - 1
    qtbot.keyClick(view, Qt.Key.Key_PageUp)
    assert view.index == n - 1
    # Model -> view: the overlay says which slice it shows.
    view.set_index(11)
    assert view._layout()[1]["slice"][1] in (["sagittal 12/48"], ["sagittal", "12/48"])


def test_a_click_gives_the_view_the_keyboard(qtbot):
    from PySide6.QtWidgets import QApplication, QHBoxLayout, QLineEdit, QWidget

    box = QWidget()
    qtbot.addWidget(box)
    row = QHBoxLayout(box)
    other = QLineEdit()
    row.addWidget(other)
    session = Session()
    session.volume = Volume.from_spacing(_noise(), spacing=SPACING)
    view = SliceView(session, "axial")
    row.addWidget(view)
    box.resize(600, 300)
    box.show()
    box.activateWindow()
    qtbot.waitActive(box)
    view.set_geometry(SliceGeometry(session.volume.world_from_voxel, session.volume.hu.shape))
    other.setFocus()
    qtbot.waitUntil(other.hasFocus)  # the window's activation arrives asynchronously
    before = view.index
    qtbot.mouseClick(view, Qt.MouseButton.LeftButton, pos=view.image_rect().center().toPoint())
    assert view.hasFocus()
    qtbot.keyClick(QApplication.focusWidget(), Qt.Key.Key_Up)  # where the keyboard now goes
    assert view.index == before + 1


# ----------------------------------------------------------------------------- scale bar


@pytest.mark.parametrize("size", [(600, 400), (160, 160)])
@pytest.mark.parametrize("name", VIEWS)
def test_the_scale_bar_is_as_long_as_its_label_says(qtbot, name, size):
    _, view = _view(qtbot, _noise(1), view=name, size=size)
    mm, bar = view.scale_bar()
    rect = view.image_rect()
    across_mm, down_mm = EXTENT_MM[name]
    # Pixels per mm from the image's height: the bar runs across, so this checks the true aspect too.
    px_per_mm = rect.height() / down_mm
    assert rect.width() / across_mm == pytest.approx(px_per_mm)
    assert mm in SCALE_BAR_MM
    assert bar.width() == pytest.approx(mm * px_per_mm)
    assert 0.12 <= bar.width() / rect.width() <= 0.33  # about a fifth of the image: the nearest round length
    # What is drawn: a run of white pixels of that length on the bar's middle row.
    pixels = _pixels(view.grab().toImage())
    y = int(bar.center().y())
    white = np.flatnonzero((pixels[y] == 255).all(axis=1))
    white = white[(white >= bar.left() - 1) & (white <= bar.right() + 1)]
    assert abs(len(white) - bar.width()) <= 2


def test_the_scale_bar_picks_the_expected_round_length(qtbot):
    # Axial at 600x400: 24 x 20 mm at 20 px/mm is 480 px wide; a fifth is 96 px, 4.8 mm: the bar is 5 mm.
    _, view = _view(qtbot, _noise(2), view="axial", size=(600, 400))
    assert view.scale_bar()[0] == 5 and view.scale_bar()[1].width() == pytest.approx(100)
    # A scan ten times as large (5 mm voxels) shows 50 mm.
    _, big = _view(qtbot, _noise(2), spacing=(5.0, 5.0, 25.0), view="axial", size=(600, 400))
    assert big.scale_bar()[0] == 50


# ----------------------------------------------------------------------------- ruler


def test_the_ruler_measures_in_mm_with_the_true_spacing(qtbot):
    session, view = _view(qtbot, _noise(3), view="sagittal", size=(600, 400))
    rect = view.image_rect()  # 20 x 40 mm at 10 px/mm
    assert rect.getRect() == (200.0, 0.0, 200.0, 400.0)
    window = (session.window, session.level)
    # Right drag of (60, 80) px: 6 mm across (12 columns of 0.5 mm), 8 mm down (3.2 rows of 2.5 mm).
    start = QPoint(220, 50)
    qtbot.mousePress(view, Qt.MouseButton.RightButton, pos=start)
    qtbot.mouseMove(view, start + QPoint(30, 40))
    qtbot.mouseMove(view, start + QPoint(60, 80))
    qtbot.mouseRelease(view, Qt.MouseButton.RightButton, pos=start + QPoint(60, 80))
    assert view.ruler_mm() == pytest.approx(10.0)
    assert view._layout()[1]["ruler"][1] in (["ruler 10.0 mm"], ["10.0 mm"])
    assert (session.window, session.level) == window  # measuring is not windowing
    save_screenshot(view, "slice-view-ruler-sagittal-600x400")
    # It stays while paging; Shift + left drag draws the next one, vertical: 150 px, 15 mm.
    qtbot.keyClick(view, Qt.Key.Key_Up)
    assert view.ruler_mm() == pytest.approx(10.0)
    start = QPoint(300, 100)
    qtbot.mousePress(view, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ShiftModifier, start)
    qtbot.mouseMove(view, start + QPoint(0, 150))
    qtbot.mouseRelease(view, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ShiftModifier, start + QPoint(0, 150))
    assert view.ruler_mm() == pytest.approx(15.0)
    assert (session.window, session.level) == window
    qtbot.keyClick(view, Qt.Key.Key_Escape)
    assert view.ruler_mm() is None and "ruler" not in view.overlay_rects()


def test_the_ruler_on_the_axial_view(qtbot):
    _, view = _view(qtbot, _noise(4), view="axial", size=(600, 400))  # 24 x 20 mm at 20 px/mm
    start = QPoint(100, 100)
    qtbot.mousePress(view, Qt.MouseButton.RightButton, pos=start)
    qtbot.mouseMove(view, start + QPoint(120, 160))
    qtbot.mouseRelease(view, Qt.MouseButton.RightButton, pos=start + QPoint(120, 160))
    assert view.ruler_mm() == pytest.approx(10.0)  # 200 px
    # A right click without a drag draws no ruler.
    qtbot.mouseClick(view, Qt.MouseButton.RightButton, pos=start)
    assert view.ruler_mm() is None


# ----------------------------------------------------------------------------- overlay texts


def _long_texts_volume():
    # 300 sagittal slices and a wide window with a negative level: the longest texts of the three views.
    return np.random.default_rng(5).integers(-1000, 2000, size=(20, 24, 300)).astype(np.int16)


@pytest.mark.parametrize("size", [(160, 160), (600, 400), (160, 600), (600, 160)])
@pytest.mark.parametrize("name", VIEWS)
def test_overlay_texts_never_overlap(qtbot, name, size):
    session, view = _view(qtbot, _long_texts_volume(), spacing=(0.5, 0.5, 2.5), view=name, size=size)
    session.set_window(1800, -600)
    view.set_index(view.geometry_.count(name) - 2)
    view.ruler = (QPointF(1, 1), QPointF(10, 12))  # its length shows too
    font, blocks, scale = view._layout()
    rects = view.overlay_rects()
    assert {"left", "right", "top", "bottom", "slice", "window", "ruler", "scale"} <= set(rects)
    for (a, ra), (b, rb) in itertools.combinations(rects.items(), 2):
        assert not ra.intersects(rb), f"{name} at {size}: {a} {ra.getRect()} overlaps {b} {rb.getRect()}"
    inside = QRectF(view.rect())
    for a, r in rects.items():
        assert inside.contains(r), f"{name} at {size}: {a} {r.getRect()} leaves the view"
    # Each text fits its backing, measured with the font it is drawn in.
    metrics = QFontMetricsF(font)
    for a, (backing, lines, _, _) in blocks.items():
        assert metrics.height() * len(lines) <= backing.height()
        assert all(metrics.horizontalAdvance(line) <= backing.width() for line in lines), (a, lines)
    assert metrics.horizontalAdvance(scale[1]) <= scale[0].width()
    assert font.pixelSize() >= 7
    if size == (160, 160):
        save_screenshot(view, f"slice-view-long-texts-{name}-160")


def test_text_reads_on_a_white_image(qtbot):
    # An isotropic scan at a square size fills the whole view: every text lies on white bone.
    session, view = _view(qtbot, np.full((24, 24, 24), 2000, np.int16), spacing=(1.0, 1.0, 1.0),
                          view="sagittal", size=(160, 160))
    pixels = _pixels(view.grab().toImage())
    rects = view.overlay_rects()
    covered = np.zeros(pixels.shape[:2], bool)
    for name, rect in rects.items():
        block = _crop(pixels, rect).astype(float)
        luma = block.mean(axis=2)
        assert luma.mean() < 150, f"{name}: the backing does not darken the bone ({luma.mean():.0f})"
        assert luma.max() - luma.min() > 100, f"{name}: no text to be seen on its backing"
        r = rect.toAlignedRect()
        covered[r.top(): r.bottom() + 1, r.left(): r.right() + 1] = True
    # Away from the texts and the crosshair the image is white indeed.
    assert (pixels[~covered].mean(axis=1) > 240).mean() > 0.9
    save_screenshot(view, "slice-view-white-sagittal-160")
    session.set_window(1800, -600)
    view.resize(600, 400)
    save_screenshot(view, "slice-view-white-sagittal-600x400")


def test_screenshots_of_the_three_views_at_the_minimum_size(qtbot):
    # A bright synthetic head-like scan: a skull (1000 HU) shell around brain (40 HU).
    z, y, x = np.mgrid[:16, :40, :48]
    r = np.sqrt(((x - 24) / 22) ** 2 + ((y - 20) / 18) ** 2 + ((z - 8) / 7.5) ** 2)
    hu = np.where(r < 0.85, 40, np.where(r < 1.0, 1000, -1000)).astype(np.int16)
    for name in VIEWS:
        session, view = _view(qtbot, hu, view=name, size=(160, 160))
        session.set_window(400, 40)
        assert image_std(view.grab().toImage()) > 10
        save_screenshot(view, f"slice-view-{name}-160")


# ----------------------------------------------------------------------------- auto window


def test_auto_window_spans_the_tissue_not_the_air():
    rng = np.random.default_rng(7)
    tissue = rng.normal(40.0, 10.0, 29_800)
    metal = np.full(200, 3000.0)  # under 1 % of the tissue: a robust window ignores it
    hu = np.concatenate([np.full(70_000, -1000.0), tissue, metal])
    rng.shuffle(hu)
    window, level = auto_window(hu.reshape(10, 100, 100))
    # The 2nd and 98th percentiles of the non-air voxels are the tissue's 2.01st and 98.66th (the metal is
    # the top 0.67 %): 40 + 10 * (-2.05, +2.21) HU, so a window of 42.6 HU at 40.8 HU, nowhere near the metal.
    assert window == pytest.approx(42.6, abs=1.5) and level == pytest.approx(40.8, abs=1.0)
    # Sampled at a stride, a large scan gives nearly the same window.
    assert auto_window(hu, max_samples=20_000)[0] == pytest.approx(window, abs=3)


def test_key_a_sets_the_auto_window(qtbot):
    rng = np.random.default_rng(8)
    hu = np.full(SHAPE, -1000, np.int16)
    hu[4:12, 10:30, 10:38] = rng.normal(300.0, 50.0, (8, 20, 28)).astype(np.int16)
    session, view = _view(qtbot, hu, view="coronal")
    before = view._image.copy()
    qtbot.keyClick(view, Qt.Key.Key_A)
    assert session.window == pytest.approx(205, abs=8) and session.level == pytest.approx(300, abs=5)
    assert view._image != before  # the view followed the session
    assert view._layout()[1]["window"][1][0].startswith(f"W {session.window:.0f}")
