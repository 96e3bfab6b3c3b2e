"""numpy images to QImage (copied, so the array may change afterwards)."""

from __future__ import annotations

import numpy as np
from PySide6.QtGui import QImage


def to_qimage(image: np.ndarray) -> QImage:
    """A QImage of an (H, W) gray or (H, W, 3) RGB uint8 array.

    Examples
    --------
    >>> import numpy as np
    >>> to_qimage(np.zeros((2, 3), np.uint8)).size().toTuple()
    (3, 2)
    """
    a = np.ascontiguousarray(image, dtype=np.uint8)
    h, w = a.shape[:2]
    if a.ndim == 2:
        return QImage(a.data, w, h, w, QImage.Format.Format_Grayscale8).copy()
    if a.shape[2] != 3:
        raise ValueError(f"expected (H, W) or (H, W, 3), got {a.shape}")
    return QImage(a.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()


def grab(widget):
    """``widget.grab()`` (a QPixmap) with the pixels of the native 3D views inside it painted in: Qt's
    own grab leaves them black (VTK draws them in windows of their own, see :mod:`lvox.viz.qt_view`).

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> from PySide6.QtWidgets import QLabel
    >>> grab(QLabel("x")).isNull()
    False
    """
    from PySide6.QtCore import QPoint, QRect
    from PySide6.QtGui import QPainter
    from PySide6.QtWidgets import QWidget

    pixmap = widget.grab()
    if getattr(widget, "native", False) is True:
        return pixmap
    views = [w for w in widget.findChildren(QWidget)
             if getattr(w, "native", False) is True and w.isVisibleTo(widget) and w.isVisible()]
    if views:
        painter = QPainter(pixmap)
        for view in views:
            # Into the view's rectangle in logical pixels: its frame is in device pixels, and on a
            # scaled screen (HiDPI) drawing it at its own size would cover the window.
            painter.drawPixmap(QRect(view.mapTo(widget, QPoint(0, 0)), view.size()), view.grab())
        painter.end()
    return pixmap
