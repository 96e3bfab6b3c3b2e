"""The compare view's FLIP error map in FLIP's magma with its scale bar, and the legend of the 3D
preview's lvoxel colouring, in the real window."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

# First: it skips this module, saying what to install, where Qt cannot open a window.
from qt_fixtures import _own_config, phantom_scene, save_screenshot, window  # noqa: F401, I001
from PySide6.QtGui import QImage  # noqa: E402

from lvox.gui.colormap import tick_label  # noqa: E402
from lvox.model.colormap import MAGMA, apply_colormap, colormap_indices  # noqa: E402


def _rgb(qimage: QImage) -> np.ndarray:
    img = qimage.convertToFormat(QImage.Format.Format_RGB888)
    a = np.frombuffer(img.constBits(), np.uint8, img.sizeInBytes()).reshape(img.height(), img.bytesPerLine())
    return a[:, : 3 * img.width()].reshape(img.height(), img.width(), 3).copy()


def _fake_render(image: np.ndarray, integrator: str, seconds: float):
    return SimpleNamespace(image=image, integrator=integrator, result=SimpleNamespace(total_seconds=seconds))


def _renders_differing_in_a_square():
    """Two 64 x 64 grey renders, the same but for a 16 x 16 square: black in A, white in B."""
    a = np.full((64, 64, 3), 0.18, np.float32)
    b = a.copy()
    a[24:40, 24:40] = 0.0
    b[24:40, 24:40] = 1.0
    return a, b


def _ramp_ends(bar) -> tuple[np.ndarray, np.ndarray]:
    """The colours drawn at the left and right end of a ColorBar's ramp, mid-height."""
    rgb = _rgb(bar.grab().toImage())
    r = bar.ramp_rect()
    y = r.center().y()
    return rgb[y, r.left()], rgb[y, r.right()]


# ----------------------------------------------------------------------------- the magma table


def test_the_magma_table_is_the_one_flip_paints_with():
    flip_evaluator = pytest.importorskip("flip_evaluator")
    # A black reference against a grey ramp: errors over most of [0, 1], painted by FLIP itself.
    ref = np.zeros((32, 256, 3), np.float32)
    test = np.ascontiguousarray(np.broadcast_to(np.linspace(0, 1, 256, dtype=np.float32)[None, :, None], ref.shape))
    error, _, _ = flip_evaluator.evaluate(ref, test, "LDR", applyMagma=False)
    painted, _, _ = flip_evaluator.evaluate(ref, test, "LDR", applyMagma=True)
    ours = apply_colormap(error[..., 0]).astype(int)
    theirs = np.round(np.asarray(painted) * 255).astype(int)
    assert len(np.unique(colormap_indices(error[..., 0]))) > 100  # many entries checked, not a few
    assert np.abs(ours - theirs).max() <= 1


def test_the_magma_table_matches_matplotlibs_where_it_is_installed():
    matplotlib = pytest.importorskip("matplotlib")
    reference = np.round(matplotlib.colormaps["magma"](np.arange(256))[:, :3] * 255)
    assert np.abs(MAGMA.astype(int) - reference).max() <= 1
    # Dark to bright: magma's luminance rises all along.
    luminance = MAGMA @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(luminance) > -0.5)  # up to the rounding to bytes
    assert luminance[-1] - luminance[0] > 200


# ----------------------------------------------------------------------------- the FLIP map


def test_the_flip_map_is_magma_with_a_scale_bar(window, qtbot):
    pytest.importorskip("flip_evaluator")
    view = window.compare
    window.tabs.setCurrentIndex(2)
    a, b = _renders_differing_in_a_square()
    view.set_render("A", _fake_render(a, "pcbex", 1.5))
    view.set_render("B", _fake_render(b, "mc", 12.0))
    assert not view.flip_bar.isVisible()  # side by side: no scale
    view.mode.setCurrentText("FLIP error map")
    assert view.flip_bar.isVisible()
    qtbot.wait(50)

    # The info keeps both times and gains nothing odd; the mean is the map's mean.
    text = view.info.text()
    assert "A: pcbex 1.5 s" in text and "B: mc 12.0 s" in text
    assert f"mean FLIP(A, B) = {view.flip_mean:.4f}" in text and 0 < view.flip_mean < 0.5

    shown = _rgb(view.right.qimage)
    assert shown.shape == (64, 64, 3)
    fm = view._flip_map
    # In the square, A and B differ most: magma's bright end, the very entry of the error there.
    centre = int(colormap_indices(fm[32, 32]))
    assert centre >= 230
    assert shown[32, 32].tolist() == MAGMA[centre].tolist()
    assert shown[32, 32].mean() > 180 and shown[32, 32, 2] > 150  # pale yellow, not grey
    # Far from it, nothing differs: magma's dark end (black with a touch of blue), not grey.
    assert fm[2, 2] == 0.0 and shown[2, 2].tolist() == MAGMA[0].tolist() == [0, 0, 4]
    assert shown[60, 5].tolist() == MAGMA[0].tolist()
    # The whole map is FLIP's own picture of the error.
    from flip_evaluator import evaluate
    from lvox.io.image import to_display

    painted, _, _ = evaluate(np.ascontiguousarray(to_display(b, 0.0), np.float32),
                             np.ascontiguousarray(to_display(a, 0.0), np.float32), "LDR", applyMagma=True)
    assert np.abs(shown.astype(int) - np.round(np.asarray(painted) * 255)).max() <= 1

    # The scale bar: magma from 0 to 1, five ticks, titled.
    bar = view.flip_bar
    assert bar.title == "FLIP error"
    assert bar.tick_labels() == ["0", "0.25", "0.5", "0.75", "1"]
    assert (bar.lo, bar.hi) == (0.0, 1.0)
    left, right = _ramp_ends(bar)
    assert np.abs(left.astype(int) - MAGMA[0]).max() <= 2 and np.abs(right.astype(int) - MAGMA[255]).max() <= 2
    # Under the map, inside the window.
    assert bar.geometry().top() >= view.right.geometry().bottom()
    assert view.right.geometry().left() <= bar.geometry().left() < view.right.geometry().right()
    save_screenshot(view, "compare_flip_magma")

    view.mode.setCurrentText("wipe")
    assert not view.flip_bar.isVisible()
    view.mode.setCurrentText("side by side")
    assert not view.flip_bar.isVisible()


def test_renders_of_different_sizes_show_no_flip_scale(window):
    view = window.compare
    window.tabs.setCurrentIndex(2)
    view.set_render("A", _fake_render(np.zeros((8, 8, 3), np.float32), "pcbex", 1.0))
    view.set_render("B", _fake_render(np.zeros((8, 10, 3), np.float32), "mc", 1.0))
    view.mode.setCurrentText("FLIP error map")
    assert view.right.qimage is None and not view.flip_bar.isVisible()
    assert "different sizes: no FLIP" in view.info.text()


# ----------------------------------------------------------------------------- the lvoxel legend


def test_the_lvoxel_colouring_has_a_legend_with_its_range(window, qtbot, phantom_scene):
    from lvox.viz import overlays

    window.open_path(phantom_scene)
    preview = window.preview
    assert not preview.lvoxel_legend.isVisible()
    preview.build_cloud()
    assert preview.wait_for_cloud(120)
    assert not preview.lvoxel_legend.isVisible()  # lvoxels not shown yet
    preview.show_lvoxels.setChecked(True)
    legend = preview.lvoxel_legend
    assert legend.isVisible() and "lvoxels" in preview.preview.overlay_actors

    lv = preview.cloud.lvoxels()
    density = overlays.lvoxel_values(lv, "density")
    assert len(density) > 10 and density.min() < density.max()  # a range worth a legend
    assert "density" in legend.title
    assert legend.lo == pytest.approx(density.min()) and legend.hi == pytest.approx(density.max())
    assert 0.0 <= legend.lo < legend.hi <= 1.0
    assert legend.tick_labels() == [tick_label(density.min()), tick_label(density.max())]
    # The ends of the ramp are the colours of the least and the most dense lvoxel, as drawn.
    colours = overlays.lvoxel_points(lv, "density")["rgb"]
    assert colours[np.argmin(density)].tolist() == legend.colors[0].tolist()
    assert colours[np.argmax(density)].tolist() == legend.colors[-1].tolist()
    qtbot.wait(50)
    left, right = _ramp_ends(legend)
    assert np.abs(left.astype(int) - legend.colors[0]).max() <= 2
    assert np.abs(right.astype(int) - legend.colors[-1]).max() <= 2
    # Under the 3D view, not over it.
    assert legend.geometry().top() >= preview.view.geometry().bottom()
    assert legend.ramp_rect().width() > 0.5 * legend.width()  # the title leaves the colours room
    save_screenshot(window, "lvoxel_density_legend")

    preview.lvoxel_color.setCurrentText("light")
    light = overlays.lvoxel_values(lv, "light")
    assert legend.isVisible() and "light" in legend.title
    assert legend.lo == pytest.approx(light.min()) and legend.hi == pytest.approx(light.max())
    assert legend.tick_labels() == [tick_label(light.min()), tick_label(light.max())]
    save_screenshot(preview, "lvoxel_light_legend")

    preview.show_lvoxels.setChecked(False)
    assert not legend.isVisible()
