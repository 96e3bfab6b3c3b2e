"""The transfer-function editor: the scan's HU histogram (log scale) behind the piecewise-linear
opacity curve, and the colour gradient below it.

Mouse: drag a point (opacity) or a stop (colour); double-click empty space to add one; right-click
to delete one. A drag updates the session at every move (the 3D preview follows) and is one undo step."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt
from PySide6.QtGui import QColor, QLinearGradient, QPainter, QPainterPath, QPen
from PySide6.QtWidgets import QColorDialog, QWidget

from lvox.transfer import TransferFunction

_HANDLE = 6.0      # pixels: how near a click must be to grab a point
_STRIP = 26.0      # pixels: height of the colour gradient strip
_MARGIN = 8.0


def histogram(hu: np.ndarray, bins: int = 256, max_samples: int = 2_000_000):
    """(bin edges, log(1 + count)) of a scan's HU, from at most ``max_samples`` evenly strided voxels.

    Examples
    --------
    >>> import numpy as np
    >>> edges, counts = histogram(np.arange(100), bins=4)
    >>> len(edges), counts.round(2).tolist()
    (5, [3.26, 3.26, 3.26, 3.26])
    """
    flat = np.asarray(hu).ravel()
    step = max(1, flat.size // max_samples)
    counts, edges = np.histogram(flat[::step], bins=bins)
    return edges, np.log1p(counts)


class TransferFunctionEditor(QWidget):
    """Edits ``session.transfer_function`` in place of the mouse; see the module docstring.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> from lvox.model.session import Session
    >>> from lvox.transfer import preset
    >>> s = Session(); s.set_transfer_function(preset("bone"))
    >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
    (-1000.0, 3071.0)
    >>> ed.move_opacity_point(2, 400.0, 0.5); s.transfer_function.opacity[2]
    (400.0, 0.5)
    """

    def __init__(self, session, parent=None) -> None:
        super().__init__(parent)
        self.session = session
        self.hu_range = (-1024.0, 3071.0)
        self._hist = None
        self._drag = None  # ("opacity" | "color", index, tf before the drag)
        self.setMinimumSize(300, 180)
        self.setMouseTracking(True)
        self.setAccessibleName("transfer function editor")
        session.tf_changed.connect(self._tf_changed)
        session.volume_changed.connect(self._new_volume)
        self._new_volume()

    def _new_volume(self) -> None:
        vol = self.session.volume
        if vol is not None:
            self._hist = histogram(vol.hu)
        else:
            self._hist = None
        self._fit_range()
        self.update()

    def _fit_range(self) -> None:
        """The HU axis: the scan's range and every point of the function, so that each can be grabbed."""
        spans = []
        if self._hist is not None:
            spans += [float(self._hist[0][0]), float(self._hist[0][-1])]
        tf = self.session.transfer_function
        if tf is not None:
            spans += [tf.opacity[0][0], tf.opacity[-1][0], tf.color[0][0], tf.color[-1][0]]
        if spans:
            lo, hi = min(spans), max(spans)
            self.hu_range = (lo, hi if hi > lo else lo + 1.0)

    def _tf_changed(self) -> None:
        if self._drag is None:  # never move the axis under the mouse
            self._fit_range()
        self.update()

    # ----------------------------------------------------------------------------- coordinates

    def curve_rect(self) -> QRectF:
        """The area of the histogram and the opacity curve (opacity 0 at its bottom, 1 at its top).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> ed.curve_rect().getRect()
        (8.0, 8.0, 400.0, 200.0)
        """
        return QRectF(_MARGIN, _MARGIN, self.width() - 2 * _MARGIN, self.height() - 3 * _MARGIN - _STRIP)

    def strip_rect(self) -> QRectF:
        """The colour gradient strip under the curve.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> ed.strip_rect().getRect()
        (8.0, 216.0, 400.0, 26.0)
        """
        return QRectF(_MARGIN, self.height() - _MARGIN - _STRIP, self.width() - 2 * _MARGIN, _STRIP)

    def x_of(self, hu: float) -> float:
        """Widget x of a HU value.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> ed.x_of(-1000.0), ed.x_of(3071.0)
        (8.0, 408.0)
        """
        lo, hi = self.hu_range
        r = self.curve_rect()
        return r.left() + (hu - lo) / (hi - lo) * r.width()

    def hu_of(self, x: float) -> float:
        """HU value at widget x.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> ed.hu_of(ed.x_of(123.0))
        123.0
        """
        lo, hi = self.hu_range
        r = self.curve_rect()
        return lo + (x - r.left()) / r.width() * (hi - lo)

    def point_position(self, index: int) -> QPointF:
        """Where opacity point ``index`` is drawn (tests drag it from here).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> ed.move_opacity_point(3, 1000.0, 0.5); ed.point_position(3).y()
        108.0
        """
        hu, a = self.session.transfer_function.opacity[index]
        r = self.curve_rect()
        return QPointF(self.x_of(hu), r.bottom() - a * r.height())

    def stop_position(self, index: int) -> QPointF:
        """Where colour stop ``index`` is drawn.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> ed.move_color_stop(0, -1000.0); ed.stop_position(0).toTuple()
        (8.0, 229.0)
        """
        hu = self.session.transfer_function.color[index][0]
        return QPointF(self.x_of(hu), self.strip_rect().center().y())

    # ----------------------------------------------------------------------------- edits

    def _replace(self, record: bool, **fields) -> None:
        tf = self.session.transfer_function
        self.session.set_transfer_function(TransferFunction(**{**tf.model_dump(), **fields}), record=record)

    def _insert(self, curve: str, hu: float, values: tuple) -> int:
        """Adds (hu, *values) to the ``opacity`` or ``color`` curve (a HU already there is nudged by half a
        unit: the curve's HU must increase strictly); one undo step; returns the new entry's index."""
        points = [tuple(p) for p in getattr(self.session.transfer_function, curve)]
        while any(abs(p[0] - hu) < 0.5 for p in points):
            hu += 0.5
        points.append((float(hu), *values))
        points.sort()
        self._replace(True, **{curve: points})
        return [p[0] for p in points].index(float(hu))

    @staticmethod
    def _clamp_between(points, index: int, hu: float) -> float:
        lo = points[index - 1][0] + 0.5 if index > 0 else -np.inf
        hi = points[index + 1][0] - 0.5 if index + 1 < len(points) else np.inf
        return float(np.clip(hu, lo, hi))

    def move_opacity_point(self, index: int, hu: float, opacity: float, *, record: bool = True) -> None:
        """Moves opacity point ``index`` (kept between its neighbours; opacity clamped to [0, 1]).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> ed.move_opacity_point(0, 1e6, 2.0)  # kept left of its neighbour, opacity clamped
        >>> tf = s.transfer_function; tf.opacity[0][1], tf.opacity[0][0] < tf.opacity[1][0]
        (1.0, True)
        """
        pts = [tuple(p) for p in self.session.transfer_function.opacity]
        pts[index] = (self._clamp_between(pts, index, hu), float(np.clip(opacity, 0.0, 1.0)))
        self._replace(record, opacity=pts)

    def add_opacity_point(self, hu: float, opacity: float) -> int:
        """Adds a point; returns its index (an existing HU is nudged by half a unit).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> n = len(s.transfer_function.opacity); i = ed.add_opacity_point(2500.0, 0.3)
        >>> len(s.transfer_function.opacity) - n, s.transfer_function.opacity[i]
        (1, (2500.0, 0.3))
        """
        return self._insert("opacity", hu, (float(np.clip(opacity, 0.0, 1.0)),))

    def remove_opacity_point(self, index: int) -> None:
        """Deletes a point (the last one stays: a curve needs one).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> n = len(s.transfer_function.opacity); ed.remove_opacity_point(0); len(s.transfer_function.opacity) == n - 1
        True
        >>> s.undo(); len(s.transfer_function.opacity) == n
        True
        """
        pts = [tuple(p) for p in self.session.transfer_function.opacity]
        if len(pts) > 1:
            del pts[index]
            self._replace(True, opacity=pts)

    def move_color_stop(self, index: int, hu: float, rgb=None, *, record: bool = True) -> None:
        """Moves colour stop ``index`` and optionally gives it a new colour (each channel in [0, 1]).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> ed.move_color_stop(0, s.transfer_function.color[0][0], (1.0, 0.0, 0.0)); s.transfer_function.color[0][1:]
        (1.0, 0.0, 0.0)
        """
        stops = [tuple(s) for s in self.session.transfer_function.color]
        rgb = stops[index][1:] if rgb is None else tuple(float(np.clip(c, 0, 1)) for c in rgb)
        stops[index] = (self._clamp_between(stops, index, hu), *rgb)
        self._replace(record, color=stops)

    def add_color_stop(self, hu: float, rgb=None) -> int:
        """Adds a colour stop (by default the colour already there); returns its index.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> n = len(s.transfer_function.color); _ = ed.add_color_stop(2900.0); len(s.transfer_function.color) - n
        1
        """
        if rgb is None:  # the colour the gradient already has there
            stops = self.session.transfer_function.color
            rgb = tuple(float(np.interp(hu, [s[0] for s in stops], [s[c] for s in stops])) for c in (1, 2, 3))
        return self._insert("color", hu, tuple(rgb))

    def remove_color_stop(self, index: int) -> None:
        """Deletes a colour stop (the last one stays).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(416, 250); ed.hu_range  # the function's own span
        (-1000.0, 3071.0)
        >>> n = len(s.transfer_function.color); ed.remove_color_stop(0); len(s.transfer_function.color) == max(1, n - 1)
        True
        """
        stops = [tuple(s) for s in self.session.transfer_function.color]
        if len(stops) > 1:
            del stops[index]
            self._replace(True, color=stops)

    # ----------------------------------------------------------------------------- drawing

    def paintEvent(self, event) -> None:  # noqa: N802
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.fillRect(self.rect(), QColor(30, 30, 34))
        tf = self.session.transfer_function
        r = self.curve_rect()
        p.fillRect(r, QColor(18, 18, 20))
        if self._hist is not None:
            edges, counts = self._hist
            top = counts.max() or 1.0
            p.setPen(Qt.PenStyle.NoPen)
            p.setBrush(QColor(90, 90, 100))
            for e0, e1, c in zip(edges[:-1], edges[1:], counts):
                x0, x1 = self.x_of(e0), self.x_of(e1)
                h = c / top * r.height()
                p.drawRect(QRectF(x0, r.bottom() - h, max(x1 - x0, 1.0), h))
        if tf is None:
            p.setPen(QColor(160, 160, 160))
            p.drawText(r, Qt.AlignmentFlag.AlignCenter, "no volume")
            return
        path = QPainterPath()
        pts = [self.point_position(i) for i in range(len(tf.opacity))]
        path.moveTo(QPointF(r.left(), pts[0].y()))
        for q in pts:
            path.lineTo(q)
        path.lineTo(QPointF(r.right(), pts[-1].y()))
        p.setPen(QPen(QColor(240, 240, 240), 1.5))
        p.setBrush(Qt.BrushStyle.NoBrush)
        p.drawPath(path)
        p.setBrush(QColor(255, 200, 0))
        for q in pts:
            p.drawEllipse(q, 4.0, 4.0)
        s = self.strip_rect()
        grad = QLinearGradient(s.left(), 0, s.right(), 0)
        lo, hi = self.hu_range
        for hu, cr, cg, cb in tf.color:
            grad.setColorAt(float(np.clip((hu - lo) / (hi - lo), 0, 1)), QColor.fromRgbF(cr, cg, cb))
        p.setPen(Qt.PenStyle.NoPen)
        p.fillRect(s, grad)
        p.setPen(QPen(QColor(255, 255, 255), 1))
        for i, (hu, cr, cg, cb) in enumerate(tf.color):
            c = self.stop_position(i)
            p.setBrush(QColor.fromRgbF(cr, cg, cb))
            p.drawRect(QRectF(c.x() - 4, s.top() - 2, 8, s.height() + 4))
        p.setPen(QColor(200, 200, 200))
        p.drawText(QRectF(r.left() + 4, r.top() + 2, r.width(), 16), Qt.AlignmentFlag.AlignLeft,
                   f"{tf.name}: density scale {tf.density_scale:g} /mm   HU {lo:.0f} .. {hi:.0f}")

    # ----------------------------------------------------------------------------- mouse

    def _hit(self, pos):
        tf = self.session.transfer_function
        if tf is None:
            return None
        if pos.y() >= self.strip_rect().top() - 4:
            for i in range(len(tf.color)):
                if abs(self.stop_position(i).x() - pos.x()) <= _HANDLE:
                    return ("color", i)
            return ("strip", None)
        for i in range(len(tf.opacity)):
            q = self.point_position(i)
            if abs(q.x() - pos.x()) <= _HANDLE and abs(q.y() - pos.y()) <= _HANDLE:
                return ("opacity", i)
        return ("curve", None)

    def _opacity_at(self, y: float) -> float:
        r = self.curve_rect()
        return float(np.clip((r.bottom() - y) / r.height(), 0.0, 1.0))

    def mousePressEvent(self, event) -> None:  # noqa: N802
        hit = self._hit(event.position())
        if hit is None or hit[1] is None:
            return
        kind, index = hit
        if event.button() == Qt.MouseButton.RightButton:
            (self.remove_opacity_point if kind == "opacity" else self.remove_color_stop)(index)
        elif event.button() == Qt.MouseButton.LeftButton:
            self._drag = (kind, index, self.session.transfer_function)

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        if self._drag is None:
            return
        kind, index, _ = self._drag
        pos = event.position()
        if kind == "opacity":
            self.move_opacity_point(index, self.hu_of(pos.x()), self._opacity_at(pos.y()), record=False)
        else:
            self.move_color_stop(index, self.hu_of(pos.x()), record=False)

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        if self._drag is not None:
            before = self._drag[2]
            self._drag = None
            if self.session.transfer_function is not before:
                self.session.commit_transfer_function(before)

    def mouseDoubleClickEvent(self, event) -> None:  # noqa: N802
        hit = self._hit(event.position())
        if hit is None:
            return
        kind, index = hit
        pos = event.position()
        if kind == "curve":
            self.add_opacity_point(self.hu_of(pos.x()), self._opacity_at(pos.y()))
        elif kind == "strip":
            self.add_color_stop(self.hu_of(pos.x()))
        elif kind == "color":
            _, cr, cg, cb = self.session.transfer_function.color[index]
            chosen = QColorDialog.getColor(QColor.fromRgbF(cr, cg, cb), self, "Colour of the stop")
            if chosen.isValid():
                hu = self.session.transfer_function.color[index][0]
                self.move_color_stop(index, hu, (chosen.redF(), chosen.greenF(), chosen.blueF()))
