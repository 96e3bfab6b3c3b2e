"""Fixtures of the GUI tests: a real MainWindow under Xvfb (pytest-xvfb starts one; CI installs ``xvfb``), driven by
pytest-qt; skipped, with the packages that would enable them, where Qt cannot open a window. Screenshots of what the tests saw go to build/test-artifacts/gui/ for people to look at."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("PySide6", reason="the app needs PySide6 (pip install 'lvox[gui]')")
pytest.importorskip("pytestqt", reason="GUI tests need pytest-qt")
pytest.importorskip("pyvistaqt", reason="the 3D preview needs pyvistaqt")

from lvox.gui.display import display_problem  # noqa: E402

# Qt aborts the whole test run where it cannot open a window: find out first, in a child process.
# (pytest-xvfb has set DISPLAY by now where Xvfb is installed.)
if display_problem():
    pytest.skip(f"the app's window tests need a display: {display_problem()}", allow_module_level=True)

# The window tests use the Qt-composited 3D view (pyvistaqt's QOpenGLWidget). The app's native VTK
# window holds an X connection of its own that outlives pytest-xvfb's server (stopped before the
# interpreter exits), and Xlib ends such a process with a fatal I/O error; test_native_view.py runs
# the native view in a process that exits before its server.
import os  # noqa: E402

os.environ.setdefault("LVOX_PREVIEW_WIDGET", "opengl")

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "build" / "test-artifacts" / "gui"
HEAD_CT = ROOT.parent / "shared" / "data" / "vhf_head_ct"


@pytest.fixture(autouse=True)
def _own_config(tmp_path, monkeypatch):
    monkeypatch.setenv("LVOX_CONFIG_DIR", str(tmp_path / "config"))


@pytest.fixture
def window(qtbot):
    from lvox.gui.main_window import MainWindow

    w = MainWindow()
    qtbot.addWidget(w)
    w.resize(1400, 900)
    w.show()
    qtbot.waitExposed(w)
    yield w
    if w.render_panel.task is not None:
        w.render_panel.task.cancel()
        w.render_panel.task.wait(10)
    if w.preview is not None:
        w.preview.view.close()


@pytest.fixture
def phantom_scene(tmp_path):
    """A scene file with a synthetic CT head phantom (a generator volume), small enough for fast renders."""
    path = tmp_path / "phantom.json"
    path.write_text(json.dumps({
        "lvox_scene": 1, "film": {"width": 64, "height": 48},
        "camera": {"position": [0.0, -400.0, 40.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0], "fov_y": 40},
        "lights": [{"type": "directional", "direction": [0.3, 0.8, -0.5], "intensity": 3.0}],
        "volumes": [{"name": "phantom", "source": {"kind": "generator", "name": "shepp_logan_head",
                                                   "params": {"size": [48, 48, 40]}},
                     "transfer_function": "skin_and_bone"}],
        "meshes": [{"name": "floor", "source": {"kind": "generator", "name": "quad", "params": {"size": [1000, 1000]}},
                    "transform": {"rotate": [90.0, 0.0, 0.0], "translate": [0.0, 0.0, -45.0]}}],
        "integrator": {"name": "pcbex"}}))
    return path


def save_screenshot(widget, name: str) -> Path:
    """Saves a screenshot of ``widget`` as an artifact and checks it is not blank."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    from lvox.gui.qimage import grab  # with the native 3D view's pixels, which Qt's grab() leaves black

    image = grab(widget).toImage()
    assert image.save(str(path)), path
    assert image_std(image) > 1.0, f"{path} is blank"
    return path


def image_std(qimage) -> float:
    """Standard deviation of a QImage's pixels (a blank widget has ~0)."""
    from PySide6.QtGui import QImage

    img = qimage.convertToFormat(QImage.Format.Format_RGB888)
    a = np.frombuffer(img.constBits(), np.uint8, img.sizeInBytes()).reshape(img.height(), img.bytesPerLine())
    return float(a[:, : 3 * img.width()].std())
