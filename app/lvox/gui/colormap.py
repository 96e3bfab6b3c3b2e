"""A colour scale bar (legend): a title, the ramp of colours and ticks with their values, for the
FLIP error map of the compare view and the lvoxel colouring of the 3D preview."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from PySide6.QtCore import QRect, QRectF, Qt
from PySide6.QtGui import QColor, QPainter
from PySide6.QtWidgets import QSizePolicy, QWidget

from lvox.gui.qimage import to_qimage


def tick_label(value: float) -> str:
    """A tick's text: three significant digits, no trailing zeros.

    Examples
    --------
    >>> [tick_label(v) for v in (0.0, 0.25, 1.0, 0.000123456, 1234.5)]
    ['0', '0.25', '1', '0.000123', '1.23e+03']
    """
    return f"{value:.3g}"


class ColorBar(QWidget):
    """A horizontal scale: ``title`` on the left, then the colours from ``lo`` (left) to ``hi``
    (right) with a tick and its value under each of ``ticks``.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> import numpy as np
    >>> bar = ColorBar("error"); bar.set_scale(np.zeros((2, 3), np.uint8), 0.0, 1.0, [0.0, 0.5, 1.0])
    >>> bar.tick_labels()
    ['0', '0.5', '1']
    """

    RAMP_HEIGHT, TICK_LENGTH, MARGIN = 14, 4, 6

    def __init__(self, title: str = "", parent=None) -> None:
        super().__init__(parent)
        self.title = title
        self.colors = np.zeros((1, 3), np.uint8)
        self.lo, self.hi = 0.0, 1.0
        self.ticks: list[float] = [0.0, 1.0]
        self._ramp = None
        self.setToolTip(title)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        self.setFixedHeight(self.RAMP_HEIGHT + self.TICK_LENGTH + self.fontMetrics().height() + 2 * self.MARGIN)
        self.setMinimumWidth(160)

    def set_scale(self, colors: np.ndarray, lo: float, hi: float, ticks: Sequence[float] | None = None,
                  title: str | None = None) -> None:
        """Shows ``colors`` ((N, 3) uint8, ``lo``'s first) between the values ``lo`` and ``hi``, with
        ticks at ``ticks`` (default: both ends), and a new title if given.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> bar = ColorBar(); bar.set_scale(np.zeros((4, 3), np.uint8), 2.0, 5.0, title="t")
        >>> bar.tick_labels(), bar.title
        (['2', '5'], 't')
        """
        self.colors = np.ascontiguousarray(colors, np.uint8).reshape(-1, 3)
        self.lo, self.hi = float(lo), float(hi)
        self.ticks = [self.lo, self.hi] if ticks is None else [float(t) for t in ticks]
        if title is not None:
            self.title = title
        self.setToolTip(self.title)
        self._ramp = to_qimage(self.colors[None])  # one row; drawn stretched
        self.update()

    def tick_labels(self) -> list[str]:
        """The texts under the ticks, left to right.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> ColorBar().tick_labels()
        ['0', '1']
        """
        return [tick_label(t) for t in self.ticks]

    def _title_width(self) -> int:
        # At most 40% of the width, elided beyond (the tooltip has it whole): the ramp keeps the rest.
        if not self.title:
            return 0
        return min(self.fontMetrics().horizontalAdvance(self.title) + 14, int(0.4 * self.width()))

    def ramp_rect(self) -> QRect:
        """Where the colours are drawn: right of the title, inside the margins.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> bar = ColorBar(""); bar.resize(300, bar.height()); r = bar.ramp_rect()
        >>> r.left() > 0 and r.right() < 300
        True
        """
        fm = self.fontMetrics()
        # Room for half a tick label at each end, so the end labels stay inside the widget.
        half_label = max(fm.horizontalAdvance(s) for s in self.tick_labels() or ["0"]) // 2 + 2
        left = self.MARGIN + max(self._title_width(), half_label)
        right = self.width() - self.MARGIN - half_label
        return QRect(left, self.MARGIN, max(right - left, 1), self.RAMP_HEIGHT)

    def paintEvent(self, event) -> None:  # noqa: N802
        p = QPainter(self)
        ramp = self.ramp_rect()
        fm = self.fontMetrics()
        text = self.palette().windowText().color()
        p.setPen(text)
        if self.title:
            title = fm.elidedText(self.title, Qt.TextElideMode.ElideRight, self._title_width())
            p.drawText(QRect(self.MARGIN, self.MARGIN, ramp.left() - self.MARGIN, self.RAMP_HEIGHT),
                       Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignVCenter, title)
        if self._ramp is not None:
            p.drawImage(QRectF(ramp), self._ramp)
        p.setPen(QColor(128, 128, 128))
        p.drawRect(ramp.adjusted(-1, -1, 0, 0))  # a frame just outside the colours
        p.setPen(text)
        span = self.hi - self.lo
        for value, label in zip(self.ticks, self.tick_labels()):
            frac = (value - self.lo) / span if span > 0 else 0.0
            x = ramp.left() + round(min(max(frac, 0.0), 1.0) * (ramp.width() - 1))
            p.drawLine(x, ramp.bottom() + 1, x, ramp.bottom() + self.TICK_LENGTH)
            w = fm.horizontalAdvance(label)
            p.drawText(QRect(x - w // 2 - 1, ramp.bottom() + self.TICK_LENGTH + 1, w + 2, fm.height()),
                       Qt.AlignmentFlag.AlignCenter, label)
