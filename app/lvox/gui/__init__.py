"""The Qt app (PySide6): the only package that imports Qt. It watches :mod:`lvox.model`; the 3D
preview and the point-cloud overlays come from :mod:`lvox.viz`. Start it with ``lvox gui [PATH]``
or ``python -m lvox``."""

from __future__ import annotations

import os


def qapp():
    """The running QApplication, or a new one (drawing off screen when there is no display, as in
    scripts and doctests).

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
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        app = QApplication(["lvox"])
    return app
