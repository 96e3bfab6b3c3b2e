"""``lvox bench gui``: the app's responsiveness on a real scan (the 234-slice head CT by default),
measured in a real window: folder chosen -> slices shown, a transfer-function edit -> the 3D preview
rendered, a rotation drag in the 3D preview -> each step's coarse frame (and, once it pauses, the medium
and full-quality still), window/level and slice scrolling -> redrawn, Render pressed -> the first coarse image.
Medians of several repeats; printed and written as JSON."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from lvox.atomic import write_text
from lvox.bench.timing import median_seconds


def _median_ms(fn, repeats: int) -> float:
    return 1000.0 * median_seconds(lambda k: fn(), repeats)[0]


def run(path: str | os.PathLike, out_dir: str | os.PathLike = "bench-gui", repeats: int = 5) -> dict:
    """Measures the app on the scan at ``path``; returns and writes ``gui.json`` in ``out_dir``.

    Examples
    --------
    >>> run.__doc__.split()[0]
    'Measures'
    """
    from PySide6.QtWidgets import QApplication

    from lvox.gui import qapp
    from lvox.gui.main_window import MainWindow
    from lvox.transfer import TransferFunction

    app = qapp()
    window = MainWindow()
    window.resize(1400, 900)
    window.show()
    QApplication.processEvents()

    # Folder chosen -> the three slice views painted.
    # As the Open dialog does: read on a thread, the window responsive meanwhile.
    start = time.perf_counter()
    window.open_path(path, wait=False)
    gaps, last = [], time.perf_counter()
    while window.loading is not None:
        QApplication.processEvents()
        time.sleep(0.005)
        now = time.perf_counter()
        gaps.append(now - last)
        last = now
    if window.session.volume is None:
        raise RuntimeError(window.last_error)
    for view in window.slice_views.values():
        view.repaint()
    open_ms = 1000.0 * (time.perf_counter() - start)
    longest_freeze_ms = 1000.0 * max(gaps, default=0.0)
    QApplication.processEvents()  # the 3D preview loads the scan once the slices are up
    window.preview._still.stop()
    preview_ms = 1000.0 * (time.perf_counter() - start)
    window.preview.preview.render(interactive=False)

    # A transfer-function edit -> the preview's lookup tables updated and the frame rendered.
    session = window.session
    tf = session.transfer_function
    k = max(range(len(tf.opacity)), key=lambda i: tf.opacity[i][1])
    toggle = [0.5, 0.9]

    def edit():
        pts = [tuple(p) for p in session.transfer_function.opacity]
        toggle.reverse()
        pts[k] = (pts[k][0], toggle[0])
        # The preview draws its coarse (interactive) frame synchronously inside the edit.
        session.set_transfer_function(TransferFunction(**{**tf.model_dump(), "opacity": pts}), record=False)
        QApplication.processEvents()

    tf_ms = _median_ms(edit, repeats)
    window.preview._still.stop()
    still_ms = _median_ms(lambda: window.preview.preview.render(interactive=False), max(1, repeats // 2))
    medium_ms = _median_ms(lambda: window.preview.preview.render(quality="medium"), max(1, repeats // 2))

    # A rotation drag in the 3D view: VTK draws each step's frame inside the mouse move, at coarse quality;
    # the still waits for the pause after the release.
    from PySide6.QtCore import QPoint, Qt
    from PySide6.QtTest import QTest

    from lvox.gui.preview_panel import PAUSE_MS

    view, frames = window.preview.view, window.preview.preview.frames
    centre, offset = view.rect().center(), [0]
    frames.clear()
    QTest.mousePress(view, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, centre)

    vtk_frames = []  # of each step: the seconds of the VTK frame itself (the rest: Qt's events)

    def drag_step():
        offset[0] += 6
        QTest.mouseMove(view, centre + QPoint(offset[0], offset[0] // 3))
        QApplication.processEvents()
        vtk_frames.append(window.preview.preview.frame_seconds.get("coarse", float("nan")))

    drag_ms = _median_ms(drag_step, max(repeats, 5))
    import statistics

    drag_vtk_ms = 1000.0 * statistics.median(vtk_frames)
    QTest.mouseRelease(view, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier,
                       centre + QPoint(offset[0], offset[0] // 3))
    drag_frames = dict(frames)
    released = time.perf_counter()
    while frames["full"] == 0 and time.perf_counter() - released < 120:
        QApplication.processEvents()
        time.sleep(0.005)
    pause_to_still_ms = 1000.0 * (time.perf_counter() - released)

    # Window/level drag step and slice scroll -> the views repainted.
    levels = [40.0, 60.0]

    def window_level():
        levels.reverse()
        session.set_window(400.0, levels[0])
        for view in window.slice_views.values():
            view.repaint()

    wl_ms = _median_ms(window_level, repeats)
    axial = window.slice_views["axial"]
    step = [1]

    def scroll():
        step[0] = -step[0]
        axial.set_index(axial.index + step[0])
        axial.repaint()

    scroll_ms = _median_ms(scroll, repeats)

    # Render pressed -> the first (coarse) image shown.
    window.tabs.setCurrentIndex(1)
    panel = window.render_panel
    start = time.perf_counter()
    panel.start()
    while panel.view.qimage is None and panel.task.status == "running":
        QApplication.processEvents()
        time.sleep(0.005)
    first_ms = 1000.0 * (time.perf_counter() - start)
    panel.cancel()
    panel.task.wait(30)
    results = {"path": str(path), "dims": list(session.volume.dims), "preview_note": window.preview.preview.note,
               "open_to_slices_ms": open_ms, "open_to_preview_ms": preview_ms,
               "longest_ui_freeze_while_reading_ms": longest_freeze_ms, "tf_edit_to_preview_ms": tf_ms,
               "full_quality_preview_frame_ms": still_ms, "medium_preview_frame_ms": medium_ms,
               "rotate_drag_frame_ms": drag_ms, "rotate_drag_vtk_frame_ms": drag_vtk_ms,
               "frames_during_drag": drag_frames, "pause_ms": PAUSE_MS,
               "release_to_full_quality_frame_ms": pause_to_still_ms, "window_level_redraw_ms": wl_ms,
               "slice_scroll_redraw_ms": scroll_ms, "render_to_first_image_ms": first_ms, "repeats": repeats,
               "targets_ms": {"open_to_slices": 3000, "tf_edit_to_preview": 100, "rotate_drag_frame": 100,
                              "window_level_redraw": 30,
                              "slice_scroll_redraw": 30, "render_to_first_image": 2000}}
    window.preview.view.close()
    window.close()
    app.processEvents()
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    write_text(Path(out_dir) / "gui.json", json.dumps(results, indent=1))
    return results


def summary(results: dict) -> str:
    """One line per measurement against its target.

    Examples
    --------
    >>> print(summary({"dims": [2, 2, 2], "preview_note": "", "open_to_slices_ms": 1.0, "targets_ms":
    ...     {"open_to_slices": 3000}, "path": "p"}).splitlines()[1])
    open_to_slices: 1 ms (target 3000 ms): met
    """
    lines = [f"{results['path']} ({'x'.join(map(str, results['dims']))}) {results['preview_note']}".rstrip()]
    for name, target in results["targets_ms"].items():
        value = results[f"{name}_ms"]
        lines.append(f"{name}: {value:.0f} ms (target {target} ms): {'met' if value <= target else 'NOT met'}")
    return "\n".join(lines)
