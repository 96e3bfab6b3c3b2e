"""A widget that shows a linear HDR image at an exposure, scaled to fit, and reports clicked pixels."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QRectF, Qt, Signal
from PySide6.QtGui import QColor, QPainter
from PySide6.QtWidgets import QWidget

from lvox.gui.qimage import to_qimage
from lvox.io.image import to_display


def fit_rect(width: float, height: float, content_width: float, content_height: float) -> QRectF:
    """The largest rectangle of the content's aspect that fits a width x height area, centred in it.

    Examples
    --------
    >>> fit_rect(200, 200, 100, 50).getRect()
    (0.0, 50.0, 200.0, 100.0)
    """
    s = min(width / content_width, height / content_height)
    w, h = content_width * s, content_height * s
    return QRectF((width - w) / 2, (height - h) / 2, w, h)


def display_bytes(image: np.ndarray, exposure: float) -> np.ndarray:
    """Linear RGB -> sRGB uint8 at ``exposure`` stops (the same mapping as saved PNGs).

    Examples
    --------
    >>> import numpy as np
    >>> display_bytes(np.ones((1, 1, 3)), 0.0).tolist()
    [[[255, 255, 255]]]
    """
    return (np.clip(to_display(np.nan_to_num(image), exposure), 0, 1) * 255 + 0.5).astype(np.uint8)


class ImageView(QWidget):
    """Shows one image; ``pixel_clicked(x, y)`` gives film coordinates of a click.
    
    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> ImageView("nothing yet").placeholder
    'nothing yet'
    """

    pixel_clicked = Signal(int, int)

    def __init__(self, placeholder: str = "", parent=None) -> None:
        super().__init__(parent)
        self.placeholder = placeholder
        self.qimage = None
        self.setMinimumSize(200, 150)

    def set_bytes(self, rgb: np.ndarray | None) -> None:
        """Shows an (H, W, 3) uint8 image (None: the placeholder).
        
        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> v = ImageView(); v.set_bytes(np.zeros((3, 4, 3), np.uint8)); v.qimage.width()
        4
        """
        self.qimage = None if rgb is None else to_qimage(rgb)
        self.update()

    def image_rect(self) -> QRectF:
        """Where the image is drawn: as large as fits, centred, at its own aspect.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> v = ImageView(); v.resize(200, 200); v.set_bytes(np.zeros((50, 100, 3), np.uint8))
        >>> v.image_rect().getRect()
        (0.0, 50.0, 200.0, 100.0)
        """
        if self.qimage is None:
            return QRectF()
        return fit_rect(self.width(), self.height(), self.qimage.width(), self.qimage.height())

    def paintEvent(self, event) -> None:  # noqa: N802
        p = QPainter(self)
        p.fillRect(self.rect(), QColor(20, 20, 22))
        if self.qimage is None:
            p.setPen(QColor(150, 150, 150))
            p.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, self.placeholder)
            return
        p.drawImage(self.image_rect(), self.qimage)

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        r = self.image_rect()
        if self.qimage is not None and r.contains(event.position()):
            x = int((event.position().x() - r.left()) / r.width() * self.qimage.width())
            y = int((event.position().y() - r.top()) / r.height() * self.qimage.height())
            self.pixel_clicked.emit(x, y)
