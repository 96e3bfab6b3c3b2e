"""One slice view (axial, coronal or sagittal): the windowed slice at its true aspect, the linked
crosshair, orientation letters, and mouse control (wheel: slice; left drag: window/level; click:
move the crosshair)."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QPainter, QPen
from PySide6.QtWidgets import QWidget

from lvox.gui.image_view import fit_rect
from lvox.gui.qimage import to_qimage
from lvox.model.windowing import drag_window, window_to_uint8


class SliceView(QWidget):
    """Draws one view of the session's scan; the crosshair voxel is shared by the three views.

    Signals: ``cursor_moved(i, j, k)`` on a click; ``hovered(text)`` with the voxel and HU under the mouse.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> import numpy as np
    >>> from lvox.model.session import Session
    >>> from lvox.model.slices import SliceGeometry
    >>> from lvox.volume import Volume
    >>> s = Session(); s.volume = Volume.from_spacing(np.arange(60, dtype=np.int16).reshape(3, 4, 5))
    >>> view = SliceView(s, "axial"); view.resize(200, 200)
    >>> view.set_geometry(SliceGeometry(s.volume.world_from_voxel, s.volume.hu.shape))
    >>> view.index  # the middle slice
    1
    """

    cursor_moved = Signal(int, int, int)
    hovered = Signal(str)

    def __init__(self, session, view: str, parent=None) -> None:
        super().__init__(parent)
        self.session, self.view = session, view
        self.geometry_ = None
        self.index = 0
        self.cursor = (0, 0, 0)
        self._image = None
        self._press = None
        self._dragged = False
        self.setMinimumSize(160, 160)
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.WheelFocus)
        self.setAccessibleName(f"{view} slice")
        self.setStyleSheet("background: black")

    # ----------------------------------------------------------------------------- state

    def set_geometry(self, geometry) -> None:
        """A new scan: its slice geometry; the view goes to the middle slice.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> from lvox.model.session import Session
        >>> from lvox.model.slices import SliceGeometry
        >>> from lvox.volume import Volume
        >>> s = Session(); s.volume = Volume.from_spacing(np.arange(60, dtype=np.int16).reshape(3, 4, 5))
        >>> view = SliceView(s, "axial"); view.resize(200, 200)
        >>> view.set_geometry(SliceGeometry(s.volume.world_from_voxel, s.volume.hu.shape))
        >>> view.geometry_.count("axial")
        3
        """
        self.geometry_ = geometry
        self.index = geometry.count(self.view) // 2 if geometry else 0
        self.refresh()

    def set_cursor(self, ijk) -> None:
        """Moves the crosshair (and this view to the crosshair's slice).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> from lvox.model.session import Session
        >>> from lvox.model.slices import SliceGeometry
        >>> from lvox.volume import Volume
        >>> s = Session(); s.volume = Volume.from_spacing(np.arange(60, dtype=np.int16).reshape(3, 4, 5))
        >>> view = SliceView(s, "axial"); view.resize(200, 200)
        >>> view.set_geometry(SliceGeometry(s.volume.world_from_voxel, s.volume.hu.shape))
        >>> view.set_cursor((4, 3, 2)); view.index
        2
        """
        self.cursor = tuple(int(v) for v in ijk)
        if self.geometry_ is not None:
            self.index = self.geometry_.locate(self.view, self.cursor)[0]
        self.refresh()

    def set_index(self, index: int) -> None:
        """Shows slice ``index`` (clamped).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> from lvox.model.session import Session
        >>> from lvox.model.slices import SliceGeometry
        >>> from lvox.volume import Volume
        >>> s = Session(); s.volume = Volume.from_spacing(np.arange(60, dtype=np.int16).reshape(3, 4, 5))
        >>> view = SliceView(s, "axial"); view.resize(200, 200)
        >>> view.set_geometry(SliceGeometry(s.volume.world_from_voxel, s.volume.hu.shape))
        >>> view.set_index(99); view.index
        2
        """
        if self.geometry_ is None:
            return
        self.index = int(np.clip(index, 0, self.geometry_.count(self.view) - 1))
        self.refresh()

    def refresh(self) -> None:
        """Re-windows the current slice and repaints.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> from lvox.model.session import Session
        >>> from lvox.model.slices import SliceGeometry
        >>> from lvox.volume import Volume
        >>> s = Session(); s.volume = Volume.from_spacing(np.arange(60, dtype=np.int16).reshape(3, 4, 5))
        >>> view = SliceView(s, "axial"); view.resize(200, 200)
        >>> view.set_geometry(SliceGeometry(s.volume.world_from_voxel, s.volume.hu.shape))
        >>> s.set_window(10, 20); view.set_index(0); view._image.pixelColor(0, 0).red()  # HU 0: black
        0
        """
        vol = self.session.volume
        if vol is None or self.geometry_ is None:
            self._image = None
        else:
            plane = self.geometry_.slice(vol.hu, self.view, self.index)
            self._image = to_qimage(window_to_uint8(plane, self.session.window, self.session.level))
        self.update()

    # ----------------------------------------------------------------------------- drawing

    def image_rect(self) -> QRectF:
        """Where the slice is drawn: as large as fits, at the scan's true pixel aspect.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> from lvox.model.session import Session
        >>> from lvox.model.slices import SliceGeometry
        >>> from lvox.volume import Volume
        >>> s = Session(); s.volume = Volume.from_spacing(np.arange(60, dtype=np.int16).reshape(3, 4, 5))
        >>> view = SliceView(s, "axial"); view.resize(200, 200)
        >>> view.set_geometry(SliceGeometry(s.volume.world_from_voxel, s.volume.hu.shape))
        >>> view.image_rect().getRect()
        (0.0, 20.0, 200.0, 160.0)
        """
        if self._image is None:
            return QRectF()
        row_mm, col_mm = self.geometry_.pixel_mm(self.view)
        return fit_rect(self.width(), self.height(), self._image.width() * col_mm, self._image.height() * row_mm)

    def paintEvent(self, event) -> None:  # noqa: N802 - Qt's name
        p = QPainter(self)
        p.fillRect(self.rect(), QColor(0, 0, 0))
        if self._image is None:
            p.setPen(QColor(150, 150, 150))
            p.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, f"{self.view}\n(open a scan)")
            return
        rect = self.image_rect()
        p.drawImage(rect, self._image)
        _, row, col = self.geometry_.locate(self.view, self.cursor)
        sx = rect.width() / self._image.width()
        sy = rect.height() / self._image.height()
        x, y = rect.left() + (col + 0.5) * sx, rect.top() + (row + 0.5) * sy
        p.setPen(QPen(QColor(255, 200, 0, 160), 1))
        p.drawLine(QPointF(rect.left(), y), QPointF(rect.right(), y))
        p.drawLine(QPointF(x, rect.top()), QPointF(x, rect.bottom()))
        p.setPen(QColor(255, 255, 120))
        labels = self.geometry_.labels(self.view)
        m = 4
        p.drawText(QRectF(m, 0, self.width() - 2 * m, self.height()), Qt.AlignmentFlag.AlignLeft |
                   Qt.AlignmentFlag.AlignVCenter, labels["left"])
        p.drawText(QRectF(m, 0, self.width() - 2 * m, self.height()), Qt.AlignmentFlag.AlignRight |
                   Qt.AlignmentFlag.AlignVCenter, labels["right"])
        p.drawText(QRectF(0, m, self.width(), self.height() - 2 * m), Qt.AlignmentFlag.AlignHCenter |
                   Qt.AlignmentFlag.AlignTop, labels["top"])
        p.drawText(QRectF(0, m, self.width(), self.height() - 2 * m), Qt.AlignmentFlag.AlignHCenter |
                   Qt.AlignmentFlag.AlignBottom, labels["bottom"])
        p.setPen(QColor(200, 200, 200))
        p.drawText(QRectF(m, m, self.width(), 20), Qt.AlignmentFlag.AlignLeft,
                   f"{self.view} {self.index + 1}/{self.geometry_.count(self.view)}   "
                   f"W {self.session.window:.0f} L {self.session.level:.0f}")

    # ----------------------------------------------------------------------------- mouse

    def voxel_at(self, pos) -> tuple[int, int, int] | None:
        """The voxel under a widget position (None outside the image).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> from lvox.model.session import Session
        >>> from lvox.model.slices import SliceGeometry
        >>> from lvox.volume import Volume
        >>> s = Session(); s.volume = Volume.from_spacing(np.arange(60, dtype=np.int16).reshape(3, 4, 5))
        >>> view = SliceView(s, "axial"); view.resize(200, 200)
        >>> view.set_geometry(SliceGeometry(s.volume.world_from_voxel, s.volume.hu.shape))
        >>> from PySide6.QtCore import QPointF
        >>> view.voxel_at(QPointF(199, 179)), view.voxel_at(QPointF(5, 5))
        ((4, 3, 1), None)
        """
        rect = self.image_rect()
        if self._image is None or not rect.contains(pos):
            return None
        col = int((pos.x() - rect.left()) / rect.width() * self._image.width())
        row = int((pos.y() - rect.top()) / rect.height() * self._image.height())
        col = min(max(col, 0), self._image.width() - 1)
        row = min(max(row, 0), self._image.height() - 1)
        return self.geometry_.voxel(self.view, self.index, row, col)

    def wheelEvent(self, event) -> None:  # noqa: N802
        steps = event.angleDelta().y() // 120 or (1 if event.angleDelta().y() > 0 else -1)
        self.set_index(self.index + steps)

    def mousePressEvent(self, event) -> None:  # noqa: N802
        if event.button() == Qt.MouseButton.LeftButton:
            self._press = (event.position(), self.session.window, self.session.level)
            self._dragged = False

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        pos = event.position()
        ijk = self.voxel_at(pos)
        if ijk is not None and self.session.volume is not None:
            i, j, k = ijk
            hu = float(self.session.volume.hu[k, j, i])
            self.hovered.emit(f"{self.view}: voxel ({i}, {j}, {k})  {hu:.0f} HU")
        if self._press is not None:
            start, window, level = self._press
            dx, dy = pos.x() - start.x(), pos.y() - start.y()
            if abs(dx) + abs(dy) > 3:
                self._dragged = True
            if self._dragged:
                self.session.set_window(*drag_window(window, level, dx, dy))

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        if self._press is not None and not self._dragged:
            ijk = self.voxel_at(event.position())
            if ijk is not None:
                self.cursor_moved.emit(*ijk)
        self._press = None
