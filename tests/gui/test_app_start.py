"""`lvox gui PATH` and `python -m lvox` start the app (the window is closed again at once)."""

from __future__ import annotations

import sys
import time

from qt_fixtures import _own_config, phantom_scene  # noqa: F401 (fixtures)


def test_lvox_gui_opens_a_scene_and_returns_when_the_window_closes(qapp, phantom_scene):
    from PySide6.QtCore import QTimer
    from PySide6.QtWidgets import QApplication

    from lvox.cli import main

    seen = {}
    start = time.monotonic()

    def close_once_open():
        # The scene opens after the window shows, at the machine's pace: wait for it (up to 60 s).
        windows = [w for w in QApplication.topLevelWidgets() if w.objectName() == "lvox-main" and w.isVisible()]
        seen["title"] = windows[0].windowTitle() if windows else None
        if seen["title"] == "lvox: phantom.json" or time.monotonic() - start > 60:
            for w in windows:
                w.close()
            if not windows:  # never shown: end the event loop rather than hang
                QApplication.instance().quit()
        else:
            QTimer.singleShot(100, close_once_open)

    QTimer.singleShot(100, close_once_open)
    assert main(["gui", str(phantom_scene)]) == 0
    assert seen["title"] == "lvox: phantom.json"


def test_python_dash_m_lvox_without_arguments_is_the_app(monkeypatch):
    import runpy

    calls = []
    monkeypatch.setattr(sys, "argv", ["lvox"])
    monkeypatch.setattr("lvox.cli.main", lambda argv=None: calls.append(argv) or 0)
    try:
        runpy.run_module("lvox", run_name="__main__")
    except SystemExit as e:
        assert e.code == 0
    assert calls == [["gui"]]
