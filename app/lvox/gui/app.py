"""``lvox gui [PATH]``: starts the Qt application and opens the main window (and PATH, if given)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """Runs the app until its window closes; returns the exit code.

    Examples
    --------
    >>> main.__name__
    'main'
    """
    from PySide6.QtWidgets import QApplication

    from lvox.gui.main_window import MainWindow

    argv = list(sys.argv[1:] if argv is None else argv)
    app = QApplication.instance() or QApplication([sys.argv[0], *[a for a in argv if a.startswith("-")]])
    app.setApplicationName("lvox")
    app.setOrganizationName("lvox")
    window = MainWindow()
    window.show()
    paths = [a for a in argv if not a.startswith("-")]
    if paths:
        window.open_path(paths[0], wait=False)  # the window shows at once; the scan arrives when read
    return app.exec()
