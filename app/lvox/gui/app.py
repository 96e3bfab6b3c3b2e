"""``lvox gui [PATH]``: starts the Qt application and opens the main window (and PATH, if given)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    """Runs the app until its window closes; returns the exit code (2, with a message on stderr,
    when Qt cannot open a window here: no display, or system libraries missing).

    Examples
    --------
    >>> main.__name__
    'main'
    """
    from PySide6.QtWidgets import QApplication

    from lvox.gui.display import display_problem

    argv = list(sys.argv[1:] if argv is None else argv)
    if QApplication.instance() is None:
        problem = display_problem()  # Qt would abort the process where it cannot open a window
        if problem:
            print(f"lvox gui: {problem}", file=sys.stderr)
            return 2
    from lvox.gui.main_window import MainWindow

    app = QApplication.instance() or QApplication([sys.argv[0], *[a for a in argv if a.startswith("-")]])
    app.setApplicationName("lvox")
    app.setOrganizationName("lvox")
    window = MainWindow()
    window.show()
    paths = [a for a in argv if not a.startswith("-")]
    if paths:
        window.open_path(paths[0], wait=False)  # the window shows at once; the scan arrives when read
    return app.exec()
