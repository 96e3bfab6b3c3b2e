"""The app's 3D view as users on X11 get it: VTK's native child window (see lvox.viz.qt_view). Run in
a child process under its own X server (xvfb-run), which it exits before the server goes: the
window tests in this folder use the Qt-composited view instead (see qt_fixtures.py)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

pytest.importorskip("PySide6", reason="the app needs PySide6 (pip install 'lvox[gui]')")
pytest.importorskip("pyvistaqt", reason="the 3D preview needs pyvistaqt")
if shutil.which("xvfb-run") is None:
    pytest.skip("the native 3D view test needs an X server: Debian package xvfb (xvfb-run)", allow_module_level=True)

CHILD = r"""
import json, os, sys, time
os.environ.pop("LVOX_PREVIEW_WIDGET", None)
from lvox.gui import qapp
app = qapp()
from lvox.gui.main_window import MainWindow
from lvox.gui.qimage import grab
import numpy as np
w = MainWindow(); w.resize(1200, 800); w.show()
for _ in range(10): app.processEvents(); time.sleep(0.02)
assert w.open_path(sys.argv[1]), w.last_error
for _ in range(60): app.processEvents(); time.sleep(0.05)
view = w.preview.view
image = grab(w).toImage()
top_left = view.mapTo(w, view.rect().topLeft())
pixels = [image.pixelColor(top_left.x() + x, top_left.y() + y).value()
          for x in range(0, view.width(), 7) for y in range(0, view.height(), 7)]
before = w.slice_views["axial"].grab().toImage()
w.session.set_window(200.0, 300.0)
app.processEvents()
after = w.slice_views["axial"].grab().toImage()
print(json.dumps({"native": bool(getattr(view, "native", False)), "std": float(np.std(pixels)),
                  "max": max(pixels), "wl_changed": before != after}))
view.close(); w.close(); app.processEvents()
"""


def test_the_native_3d_view_shows_the_volume_and_exits_cleanly(tmp_path):
    scene = tmp_path / "phantom.json"
    scene.write_text(json.dumps({
        "lvox_scene": 1, "film": {"width": 64, "height": 48},
        "camera": {"position": [0.0, -400.0, 40.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0]},
        "lights": [{"type": "directional", "direction": [0.3, 0.8, -0.5], "intensity": 3.0}],
        "volumes": [{"source": {"kind": "generator", "name": "shepp_logan_head", "params": {"size": [48, 48, 40]}}}]}))
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    out = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1600x1200x24", sys.executable, "-B", str(script),
                          str(scene)], capture_output=True, text=True, timeout=300,
                         env={**__import__("os").environ, "LVOX_CONFIG_DIR": str(tmp_path / "config")})
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["native"], "the 3D view is not VTK's native window here"
    assert result["std"] > 5 and result["max"] > 60, result  # the volume is drawn, not black
    assert result["wl_changed"], "window/level did not repaint the slice"
