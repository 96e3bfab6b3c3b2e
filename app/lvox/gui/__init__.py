"""The Qt app (PySide6): the only package that imports Qt. It watches :mod:`lvox.model`; the 3D
preview and the point-cloud overlays come from :mod:`lvox.viz`. Start it with ``lvox gui [PATH]``
or ``python -m lvox``."""

from __future__ import annotations

import os


def qapp():
    """The running QApplication, or a new one (drawing off screen when Qt cannot open a window here,
    as in scripts and doctests on a server; see :func:`lvox.gui.display.display_problem`).

    Examples
    --------
    >>> type(qapp()).__name__
    'QApplication'
    >>> qapp() is qapp()
    True
    """
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance()
    if app is None:
        from lvox.gui.display import display_problem

        if display_problem() is not None:  # Qt would abort the process: draw off screen instead
            os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        app = QApplication(["lvox"])
    return app
