"""The transfer-function editor: the scan's HU histogram (log scale) behind the piecewise-linear
opacity curve, the colour gradient below it, HU ticks under both and opacity ticks at the left.

The HU axis opens on the scan's robust range (0.5th-99.5th percentile), stretched to the function's
points near it; points beyond the view are drawn as arrows at its edge.

Mouse: drag a point (opacity) or a stop (colour); double-click empty space to add one; right-click
to delete one; wheel to zoom about the cursor; middle-drag or shift+drag to pan; Home (or the panel's
"Fit" button) to go back to the data's range. A drag updates the session at every move (the 3D
preview follows) and is one undo step. Hovering says what is under the mouse (``readout_changed``)."""

from __future__ import annotations

import math

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QFont, QFontMetricsF, QLinearGradient, QPainter, QPainterPath, QPen, QPixmap, QPolygonF
from PySide6.QtWidgets import QColorDialog, QWidget

from lvox.model.value_range import axis_range, robust_range, subsample
from lvox.transfer import TransferFunction

_HANDLE = 6.0      # pixels: how near a click must be to grab a point
_STRIP = 22.0      # pixels: height of the colour gradient strip
_LEFT = 34.0       # room for the opacity labels
_RIGHT = 12.0      # room for the last HU label and the off-view arrows
_TOP = 8.0
_GAP = 4.0         # between the curve and the strip
_LABELS = 16.0     # the HU labels under the strip
_BOTTOM = 2.0
_ZOOM_STEP = 0.85  # view width factor per wheel notch
_MIN_WIDTH, _MAX_WIDTH = 2.0, 200_000.0  # HU: the narrowest and widest views
_HINT = "wheel: zoom · middle/shift-drag: pan · double-click: add · right-click: delete"
#: What the mouse and the keys do in the editor (for a help menu).
EDITOR_KEYS: tuple[tuple[str, str], ...] = (
    ("Left drag on a point or colour stop", "move it (one undo step a drag)"),
    ("Double click", "add an opacity point"),
    ("Right click on a point", "delete it"),
    ("Wheel", "zoom the HU axis about the mouse"),
    ("Middle drag, Shift + left drag", "pan the HU axis"),
    ("Home, F", "fit the axis to the scan's values"),
)


def histogram(hu: np.ndarray, bins: int = 256, max_samples: int = 2_000_000, value_range=None):
    """(bin edges, log(1 + count)) of a scan's HU, from at most ``max_samples`` evenly strided voxels,
    over ``value_range`` (lo, hi) when given (values outside it are not counted), else min..max.

    Examples
    --------
    >>> import numpy as np
    >>> edges, counts = histogram(np.arange(100), bins=4)
    >>> len(edges), counts.round(2).tolist()
    (5, [3.26, 3.26, 3.26, 3.26])
    >>> histogram(np.arange(100), bins=2, value_range=(0, 10))[1].round(2).tolist()
    [1.79, 1.95]
    """
    counts, edges = np.histogram(subsample(hu, max_samples), bins=bins, range=value_range)
    return edges, np.log1p(counts)


def nice_ticks(lo: float, hi: float, max_count: int = 8) -> list[float]:
    """Round values (steps of 1, 2 or 5 times a power of ten) in [lo, hi], at most about ``max_count``.

    Examples
    --------
    >>> nice_ticks(-1150.0, 2150.0, 8)
    [-1000.0, -500.0, 0.0, 500.0, 1000.0, 1500.0, 2000.0]
    >>> nice_ticks(0.0, 1.0, 4)
    [0.0, 0.5, 1.0]
    """
    if not hi > lo:
        return [float(lo)]
    raw = (hi - lo) / max(1, max_count)
    magnitude = 10.0 ** math.floor(math.log10(raw))
    step = next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw * (1 - 1e-9))
    first = math.ceil(lo / step - 1e-9)
    ticks = []
    k = first
    while k * step <= hi * (1 + 1e-12) + 1e-9:
        ticks.append(round(k * step, 10) + 0.0)  # + 0.0: no "-0"
        k += 1
    return ticks


def format_tick(value: float, step: float) -> str:
    """A tick's label, with as many decimals as its step needs.

    Examples
    --------
    >>> format_tick(1500.0, 500.0), format_tick(0.25, 0.25), format_tick(-2.5, 0.5)
    ('1500', '0.25', '-2.5')
    """
    decimals = next((d for d in range(7) if abs(round(step, d) - step) <= 1e-9 * abs(step)), 6)
    text = f"{value:.{decimals}f}"
    if decimals and "." in text:
        text = text.rstrip("0").rstrip(".")
    return text


def _hex(rgb) -> str:
    return QColor.fromRgbF(*(float(np.clip(c, 0, 1)) for c in rgb)).name()


class TransferFunctionEditor(QWidget):
    """Edits ``session.transfer_function`` with the mouse; see the module docstring.

    ``hu_range`` is the HU span in view; ``data_range`` the scan's robust range (None without a scan);
    ``selected`` the point the panel's numeric entry edits: ("opacity" | "color", index) or None.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> from lvox.model.session import Session
    >>> from lvox.transfer import preset
    >>> s = Session(); s.set_transfer_function(preset("bone"))
    >>> ed = TransferFunctionEditor(s); ed.resize(446, 250)
    >>> [round(v) for v in ed.hu_range]  # no scan: the function's own span, padded
    [-1163, 3234]
    >>> ed.move_opacity_point(2, 400.0, 0.5); s.transfer_function.opacity[2]
    (400.0, 0.5)
    """

    #: What is under the mouse, as text (a point's HU, opacity and colour).
    readout_changed = Signal(str)
    #: ``selected`` changed (or the selected point was edited).
    selection_changed = Signal()
    #: ``hu_range`` changed (zoom, pan, fit).
    view_changed = Signal()

    def __init__(self, session, parent=None) -> None:
        super().__init__(parent)
        self.session = session
        self.hu_range = (-1024.0, 3071.0)
        self.data_range = None
        self.selected = None
        self.readout = _HINT
        self._samples = None     # a strided subsample of the scan, sorted: any view's histogram by bisection
        self._hist_cache = None  # (key, edges, counts) of the view last drawn
        self._user_view = False  # zoomed or panned: edits no longer refit the axis
        # ("opacity" | "color", index, tf before the drag, press x, HU at press) or ("pan", press x, range before)
        self._drag = None
        self.setMinimumSize(300, 180)
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.setAccessibleName("transfer function editor")
        session.tf_changed.connect(self._tf_changed)
        session.volume_changed.connect(self._new_volume)
        self._new_volume()

    def _new_volume(self) -> None:
        vol = self.session.volume
        self._samples = np.sort(subsample(vol.hu)) if vol is not None else None
        self.data_range = robust_range(self._samples) if self._samples is not None else None
        self._hist_cache = None
        self.selected = None  # a new scan comes with its own function
        self.fit_range()

    def _tf_changed(self) -> None:
        if self.selected is not None:
            kind, index = self.selected
            tf = self.session.transfer_function
            if tf is None or index >= len(tf.opacity if kind == "opacity" else tf.color):
                self.selected = None
        if self._drag is None and not self._user_view:  # never move the axis under the mouse
            self.fit_range()
        self.selection_changed.emit()
        self.update()

    # ----------------------------------------------------------------------------- the view

    def _tf_points(self) -> list[float]:
        tf = self.session.transfer_function
        return [] if tf is None else [p[0] for p in tf.opacity] + [c[0] for c in tf.color]

    def fit_range(self) -> None:
        """Shows the data's robust range (stretched to the function's points near it), as on opening.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> start = ed.hu_range; ed.zoom(0.5); ed.hu_range == start
        False
        >>> ed.fit_range(); ed.hu_range == start
        True
        """
        self._user_view = False
        self._set_range(axis_range(self.data_range, self._tf_points()))

    def _set_range(self, hu_range) -> None:
        lo, hi = (float(v) for v in hu_range)
        if (lo, hi) != self.hu_range:
            self.hu_range = (lo, hi)
            self.view_changed.emit()
            self.update()

    def set_view(self, lo: float, hi: float) -> None:
        """Shows HU ``lo`` .. ``hi`` (kept between 2 and 200 000 HU wide); edits then leave the axis alone.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> ed = TransferFunctionEditor(Session()); ed.set_view(0.0, 100.0); ed.hu_range
        (0.0, 100.0)
        >>> ed.set_view(5.0, 5.0); ed.hu_range
        (4.0, 6.0)
        """
        centre, width = 0.5 * (lo + hi), float(np.clip(hi - lo, _MIN_WIDTH, _MAX_WIDTH))
        self._user_view = True
        self._set_range((centre - 0.5 * width, centre + 0.5 * width))

    def zoom(self, factor: float, about_hu: float | None = None) -> None:
        """Scales the view's width by ``factor`` (< 1 zooms in), keeping ``about_hu`` (default: the
        centre) where it is on screen.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> ed = TransferFunctionEditor(Session()); ed.set_view(0.0, 100.0)
        >>> ed.zoom(0.5, about_hu=100.0); ed.hu_range
        (50.0, 100.0)
        """
        lo, hi = self.hu_range
        about = 0.5 * (lo + hi) if about_hu is None else float(about_hu)
        width = float(np.clip((hi - lo) * factor, _MIN_WIDTH, _MAX_WIDTH))
        share = (about - lo) / (hi - lo)
        self.set_view(about - share * width, about + (1.0 - share) * width)

    def pan(self, delta_hu: float) -> None:
        """Moves the view by ``delta_hu`` (positive: towards higher HU).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> ed = TransferFunctionEditor(Session()); ed.set_view(0.0, 100.0)
        >>> ed.pan(-25.0); ed.hu_range
        (-25.0, 75.0)
        """
        lo, hi = self.hu_range
        self.set_view(lo + delta_hu, hi + delta_hu)

    def off_view_points(self) -> tuple[list[int], list[int]]:
        """Indices of the opacity points left and right of the view (drawn as arrows at its edges).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> ed.set_view(0.0, 1000.0); ed.off_view_points()
        ([0], [4])
        """
        tf = self.session.transfer_function
        lo, hi = self.hu_range
        if tf is None:
            return [], []
        return ([i for i, p in enumerate(tf.opacity) if p[0] < lo],
                 [i for i, p in enumerate(tf.opacity) if p[0] > hi])

    # ----------------------------------------------------------------------------- coordinates

    def curve_rect(self) -> QRectF:
        """The area of the histogram and the opacity curve (opacity 0 at its bottom, 1 at its top).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> ed = TransferFunctionEditor(Session()); ed.resize(446, 250)
        >>> ed.curve_rect().getRect()
        (34.0, 8.0, 400.0, 198.0)
        """
        height = self.height() - _TOP - _GAP - _STRIP - _LABELS - _BOTTOM
        return QRectF(_LEFT, _TOP, self.width() - _LEFT - _RIGHT, max(height, 1.0))

    def strip_rect(self) -> QRectF:
        """The colour gradient strip under the curve.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> ed = TransferFunctionEditor(Session()); ed.resize(446, 250)
        >>> ed.strip_rect().getRect()
        (34.0, 210.0, 400.0, 22.0)
        """
        r = self.curve_rect()
        return QRectF(r.left(), r.bottom() + _GAP, r.width(), _STRIP)

    def x_of(self, hu: float) -> float:
        """Widget x of a HU value (outside the curve's area for a HU outside the view).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> ed = TransferFunctionEditor(Session()); ed.resize(446, 250); ed.set_view(-1000.0, 3000.0)
        >>> ed.x_of(-1000.0), ed.x_of(3000.0), ed.x_of(7000.0)
        (34.0, 434.0, 834.0)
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
        >>> ed = TransferFunctionEditor(Session()); ed.resize(446, 250); ed.set_view(-1000.0, 3000.0)
        >>> round(ed.hu_of(ed.x_of(123.0)), 6)
        123.0
        """
        lo, hi = self.hu_range
        r = self.curve_rect()
        return lo + (x - r.left()) / r.width() * (hi - lo)

    def point_position(self, index: int) -> QPointF:
        """Where opacity point ``index`` is drawn (tests drag it from here); a point beyond the view
        sits on the view's edge.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(446, 250); ed.set_view(-1000.0, 1000.0)
        >>> ed.move_opacity_point(3, 1000.0, 0.5); ed.point_position(3).toTuple()
        (434.0, 107.0)
        >>> ed.point_position(4).x()  # 3071 HU is off the view: on its right edge
        434.0
        """
        hu, a = self.session.transfer_function.opacity[index]
        r = self.curve_rect()
        return QPointF(float(np.clip(self.x_of(hu), r.left(), r.right())), r.bottom() - a * r.height())

    def stop_position(self, index: int) -> QPointF:
        """Where colour stop ``index`` is drawn (on the view's edge when beyond it).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> ed = TransferFunctionEditor(s); ed.resize(446, 250); ed.set_view(-1000.0, 3000.0)
        >>> ed.stop_position(0).toTuple()
        (34.0, 221.0)
        """
        hu = self.session.transfer_function.color[index][0]
        r = self.strip_rect()
        return QPointF(float(np.clip(self.x_of(hu), r.left(), r.right())), r.center().y())

    # ----------------------------------------------------------------------------- selection and readout

    def select(self, kind: str | None, index: int | None = None) -> None:
        """Selects opacity point or colour stop ``index`` (``kind`` "opacity" or "color"; None: nothing),
        the one the panel's numeric entry edits.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> ed.select("color", 1); ed.selected
        ('color', 1)
        """
        selected = None if kind is None else (kind, int(index))
        if selected != self.selected:
            self.selected = selected
            self.selection_changed.emit()
            self.update()

    def opacity_at(self, hu: float) -> float:
        """The function's opacity at ``hu`` (piecewise linear, constant beyond its end points).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> ed.opacity_at(-5000.0) == s.transfer_function.opacity[0][1]
        True
        """
        return float(self.session.transfer_function.opacity_at(hu))

    def color_at(self, hu: float) -> tuple[float, float, float]:
        """The function's colour (linear RGB) at ``hu``.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> ed.color_at(s.transfer_function.color[1][0]) == s.transfer_function.color[1][1:]
        True
        """
        return tuple(float(c) for c in self.session.transfer_function.albedo_at(hu))

    def describe(self, kind: str, index: int) -> str:
        """The readout of opacity point or colour stop ``index``: its HU, opacity and colour.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> ed.move_opacity_point(2, 400.0, 0.5); ed.describe("opacity", 2)  # doctest: +ELLIPSIS
        'point 3: 400 HU · opacity 0.500 · colour #...'
        """
        tf = self.session.transfer_function
        lo, hi = self.hu_range
        if kind == "opacity":
            hu, opacity = tf.opacity[index]
            rgb, label = self.color_at(hu), f"point {index + 1}"
        else:
            hu, *rgb = tf.color[index]
            opacity, label = self.opacity_at(hu), f"colour stop {index + 1}"
        where = "" if lo <= hu <= hi else " · beyond the view"
        rgb_text = ", ".join(f"{c:.2f}" for c in rgb)
        return f"{label}: {hu:g} HU · opacity {opacity:.3f} · colour {_hex(rgb)} ({rgb_text}){where}"

    def _readout_at(self, pos) -> str:
        hit = self._hit(pos)
        if hit is None:
            return "no transfer function"
        kind, index = hit
        if index is not None:
            return self.describe(kind, index)
        r = self.curve_rect()
        if not (r.left() <= pos.x() <= r.right()):
            return _HINT
        hu = self.hu_of(pos.x())
        text = f"{hu:.0f} HU · curve opacity {self.opacity_at(hu):.3f} · colour {_hex(self.color_at(hu))}"
        if kind == "curve":
            text = f"{text} · cursor opacity {self._opacity_at(pos.y()):.3f}"
        return text

    def _set_readout(self, text: str) -> None:
        if text != self.readout:
            self.readout = text
            self.readout_changed.emit(text)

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
        index = [p[0] for p in points].index(float(hu))
        if self.selected is not None and self.selected[0] == curve and self.selected[1] >= index:
            self.selected = (curve, self.selected[1] + 1)  # the same point stays selected
        self._replace(True, **{curve: points})
        return index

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
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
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
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> n = len(s.transfer_function.opacity); i = ed.add_opacity_point(2500.0, 0.3)
        >>> len(s.transfer_function.opacity) - n, s.transfer_function.opacity[i]
        (1, (2500.0, 0.3))
        """
        return self._insert("opacity", hu, (float(np.clip(opacity, 0.0, 1.0)),))

    def _removed(self, curve: str, index: int) -> None:
        """Keeps the selection on the same point when an earlier one of its curve goes."""
        if self.selected is not None and self.selected[0] == curve:
            if self.selected[1] == index:
                self.selected = None
            elif self.selected[1] > index:
                self.selected = (curve, self.selected[1] - 1)

    def remove_opacity_point(self, index: int) -> None:
        """Deletes a point (the last one stays: a curve needs one).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> n = len(s.transfer_function.opacity); ed.remove_opacity_point(0); len(s.transfer_function.opacity) == n - 1
        True
        >>> s.undo(); len(s.transfer_function.opacity) == n
        True
        """
        pts = [tuple(p) for p in self.session.transfer_function.opacity]
        if len(pts) > 1:
            del pts[index]
            self._removed("opacity", index)
            self._replace(True, opacity=pts)

    def move_color_stop(self, index: int, hu: float, rgb=None, *, record: bool = True) -> None:
        """Moves colour stop ``index`` and optionally gives it a new colour (each channel in [0, 1]).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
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
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> n = len(s.transfer_function.color); _ = ed.add_color_stop(2900.0); len(s.transfer_function.color) - n
        1
        """
        return self._insert("color", hu, tuple(self.color_at(hu) if rgb is None else rgb))

    def set_color_at(self, hu: float, rgb) -> int:
        """Gives the gradient colour ``rgb`` at ``hu``: recolours the stop there, or adds one (one undo
        step); returns the stop's index. This is how an opacity point gets a colour.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> n = len(s.transfer_function.color); i = ed.set_color_at(150.0, (0.0, 1.0, 0.0))
        >>> len(s.transfer_function.color) - n, s.transfer_function.color[i]
        (1, (150.0, 0.0, 1.0, 0.0))
        >>> ed.set_color_at(150.0, (0.0, 0.0, 1.0)) == i, len(s.transfer_function.color) - n  # recoloured
        (True, 1)
        """
        rgb = tuple(float(np.clip(c, 0, 1)) for c in rgb)
        stops = self.session.transfer_function.color
        for i, stop in enumerate(stops):
            if abs(stop[0] - hu) < 0.5:
                if tuple(stop[1:]) != rgb:
                    self.move_color_stop(i, stop[0], rgb)
                return i
        return self._insert("color", hu, rgb)

    def remove_color_stop(self, index: int) -> None:
        """Deletes a colour stop (the last one stays).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); ed = TransferFunctionEditor(s)
        >>> n = len(s.transfer_function.color); ed.remove_color_stop(0); len(s.transfer_function.color) == max(1, n - 1)
        True
        """
        stops = [tuple(s) for s in self.session.transfer_function.color]
        if len(stops) > 1:
            del stops[index]
            self._removed("color", index)
            self._replace(True, color=stops)

    # ----------------------------------------------------------------------------- drawing

    def _visible_histogram(self):
        """The histogram of the view, recomputed from the subsample when the view changes."""
        r = self.curve_rect()
        lo, hi = self.hu_range
        key = (lo, hi, int(r.width()))
        if self._hist_cache is None or self._hist_cache[0] != key:
            bins = int(np.clip(r.width() / 2, 16, 400))
            if self._samples.dtype.kind in "iub":  # whole-HU bins: no comb of empty bins when zoomed in
                step = max(1, math.ceil((hi - lo) / bins))
                first = math.floor(lo) - 0.5
                bins = math.ceil((hi - first) / step)
                edges = first + step * np.arange(bins + 1)
            else:
                edges = np.linspace(lo, hi, bins + 1)
            counts = np.diff(np.searchsorted(self._samples, edges))  # O(bins log n): a wheel turn stays cheap
            self._hist_cache = (key, edges, np.log1p(counts))
        return self._hist_cache[1:]

    def _draw_histogram(self, p: QPainter, r: QRectF) -> None:
        # Its bars drawn once into a pixmap, then blitted: a curve edit repaints the editor on every mouse
        # move, and hundreds of antialiased bars cost more than the rest of the frame.
        self._visible_histogram()
        dpr = self.devicePixelRatioF()
        geometry = (r.x(), r.y(), r.width(), r.height(), dpr)
        cached = getattr(self, "_hist_pixmap", None)
        if cached is None or cached[0] is not self._hist_cache or cached[1] != geometry:
            pixmap = QPixmap(max(1, math.ceil(r.width() * dpr)), max(1, math.ceil(r.height() * dpr)))
            pixmap.setDevicePixelRatio(dpr)
            pixmap.fill(Qt.GlobalColor.transparent)
            q = QPainter(pixmap)
            q.setRenderHint(QPainter.RenderHint.Antialiasing)
            q.translate(-r.left(), -r.top())
            self._draw_histogram_bars(q, r)
            q.end()
            self._hist_pixmap = cached = (self._hist_cache, geometry, pixmap)
        p.drawPixmap(r.topLeft(), cached[2])

    def _draw_histogram_bars(self, p: QPainter, r: QRectF) -> None:
        edges, counts = self._visible_histogram()
        top = counts.max() or 1.0
        p.setPen(Qt.PenStyle.NoPen)
        p.setBrush(QColor(90, 90, 100))
        for e0, e1, c in zip(edges[:-1], edges[1:], counts):
            if c > 0:
                x0, x1 = self.x_of(e0), self.x_of(e1)
                h = c / top * r.height()
                p.drawRect(QRectF(x0, r.bottom() - h, max(x1 - x0, 1.0), h))

    def _tick_font(self) -> QFont:
        font = QFont(self.font())
        font.setPointSizeF(max(7.0, font.pointSizeF() * 0.85))
        return font

    def hu_ticks(self, metrics: QFontMetricsF | None = None) -> list[tuple[float, str]]:
        """(HU, label) of the HU axis' ticks: round steps, as many as fit the width without overlapping.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> ed = TransferFunctionEditor(Session()); ed.resize(446, 250); ed.set_view(-1150.0, 2150.0)
        >>> ticks = ed.hu_ticks(); ticks[0], ticks[-1]  # how many between depends on the font
        ((-1000.0, '-1000'), (2000.0, '2000'))
        """
        metrics = metrics or QFontMetricsF(self._tick_font())
        lo, hi = self.hu_range
        widest = max(metrics.horizontalAdvance(format_tick(v, 1.0)) for v in (lo, hi))
        ticks = nice_ticks(lo, hi, max(2, int(self.curve_rect().width() / (widest + 24))))
        step = ticks[1] - ticks[0] if len(ticks) > 1 else 1.0
        return [(v, format_tick(v, step)) for v in ticks]

    def _draw_axes(self, p: QPainter, r: QRectF, s: QRectF) -> None:
        font = self._tick_font()
        p.setFont(font)
        metrics = QFontMetricsF(font)
        grid, label = QPen(QColor(255, 255, 255, 28), 1), QColor(190, 190, 195)
        for v, text in self.hu_ticks(metrics):
            x = self.x_of(v)
            p.setPen(grid)
            p.drawLine(QPointF(x, r.top()), QPointF(x, r.bottom()))
            p.setPen(QPen(label, 1))
            p.drawLine(QPointF(x, s.bottom()), QPointF(x, s.bottom() + 3))
            w = metrics.horizontalAdvance(text)
            left = float(np.clip(x - w / 2, 0.0, self.width() - w))  # the end labels stay whole
            p.drawText(QRectF(left, s.bottom() + 2, w + 1, _LABELS), Qt.AlignmentFlag.AlignHCenter, text)
        for a in (0.0, 0.25, 0.5, 0.75, 1.0):
            y = r.bottom() - a * r.height()
            p.setPen(grid)
            p.drawLine(QPointF(r.left(), y), QPointF(r.right(), y))
            p.setPen(QPen(label, 1))
            p.drawLine(QPointF(r.left() - 3, y), QPointF(r.left(), y))
            box = QRectF(0, y - metrics.height() / 2, r.left() - 5, metrics.height())
            p.drawText(box, Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter, format_tick(a, 0.25))

    @staticmethod
    def _arrow(p: QPainter, tip: QPointF, leftwards: bool) -> None:
        d = -1.0 if leftwards else 1.0
        p.drawPolygon(QPolygonF([tip, QPointF(tip.x() - 8 * d, tip.y() - 5), QPointF(tip.x() - 8 * d, tip.y() + 5)]))

    def paintEvent(self, event) -> None:  # noqa: N802
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.fillRect(self.rect(), QColor(30, 30, 34))
        tf = self.session.transfer_function
        r, s = self.curve_rect(), self.strip_rect()
        p.fillRect(r, QColor(18, 18, 20))
        if self._samples is not None and self._samples.size:
            self._draw_histogram(p, r)
        self._draw_axes(p, r, s)
        if tf is None:
            p.setPen(QColor(160, 160, 160))
            p.drawText(r, Qt.AlignmentFlag.AlignCenter, "no volume")
            return
        lo, hi = self.hu_range
        # The curve, clipped to its area: points beyond the view lie outside it.
        xs = [self.x_of(hu) for hu, _ in tf.opacity]
        ys = [r.bottom() - a * r.height() for _, a in tf.opacity]
        path = QPainterPath()
        path.moveTo(QPointF(min(r.left(), xs[0]), ys[0]))
        for x, y in zip(xs, ys):
            path.lineTo(QPointF(x, y))
        path.lineTo(QPointF(max(r.right(), xs[-1]), ys[-1]))
        p.save()
        p.setClipRect(r.adjusted(0, -5, 0, 5))
        p.setPen(QPen(QColor(240, 240, 240), 1.5))
        p.setBrush(Qt.BrushStyle.NoBrush)
        p.drawPath(path)
        p.restore()
        outline = QPen(QColor(20, 20, 20), 1)
        for i, (hu, _) in enumerate(tf.opacity):
            q = self.point_position(i)
            chosen = self.selected == ("opacity", i)
            p.setPen(QPen(QColor(80, 200, 255), 2) if chosen else outline)
            p.setBrush(QColor(255, 200, 0))
            if lo <= hu <= hi:
                p.drawEllipse(q, 5.5 if chosen else 4.0, 5.5 if chosen else 4.0)
            else:
                self._arrow(p, q, leftwards=hu < lo)
        grad = QLinearGradient(s.left(), 0, s.right(), 0)
        grad.setColorAt(0.0, QColor.fromRgbF(*self.color_at(lo)))  # exact: the gradient is linear between stops
        grad.setColorAt(1.0, QColor.fromRgbF(*self.color_at(hi)))
        for hu, cr, cg, cb in tf.color:
            if lo < hu < hi:
                grad.setColorAt((hu - lo) / (hi - lo), QColor.fromRgbF(cr, cg, cb))
        p.setPen(Qt.PenStyle.NoPen)
        p.fillRect(s, grad)
        for i, (hu, cr, cg, cb) in enumerate(tf.color):
            c = self.stop_position(i)
            chosen = self.selected == ("color", i)
            p.setPen(QPen(QColor(80, 200, 255), 2) if chosen else QPen(QColor(255, 255, 255), 1))
            p.setBrush(QColor.fromRgbF(cr, cg, cb))
            if lo <= hu <= hi:
                p.drawRect(QRectF(c.x() - 4, s.top() - 2, 8, s.height() + 4))
            else:
                self._arrow(p, c, leftwards=hu < lo)
        left, right = self.off_view_points()
        title = f"{tf.name} · density scale {tf.density_scale:g} /mm"
        metrics = QFontMetricsF(p.font())
        box = QRectF(r.left() + 4, r.top() + 2, r.width() - 8, 16)
        p.setPen(QColor(200, 200, 200))
        p.drawText(box, Qt.AlignmentFlag.AlignLeft, title)
        beyond = "   ".join(text for n, text in ((len(left), f"◀ {len(left)} beyond"),
                                                 (len(right), f"{len(right)} beyond ▶")) if n)
        if beyond:  # the points drawn as arrows at the edges: say so in words too
            box.setLeft(box.left() + metrics.horizontalAdvance(title) + 12)
            p.setPen(QColor(255, 200, 0))
            p.drawText(box, Qt.AlignmentFlag.AlignLeft, beyond)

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
        if self._drag is not None:
            return  # a second button during a drag: the drag ends first (and is one undo step)
        pos = event.position()
        panning = event.button() == Qt.MouseButton.MiddleButton or (
            event.button() == Qt.MouseButton.LeftButton and event.modifiers() & Qt.KeyboardModifier.ShiftModifier)
        if panning:
            self._drag = ("pan", pos.x(), self.hu_range)
            self.setCursor(Qt.CursorShape.ClosedHandCursor)
            return
        hit = self._hit(pos)
        if hit is None:
            return
        kind, index = hit
        if index is None:
            if event.button() == Qt.MouseButton.LeftButton:
                self.select(None)
            return
        if event.button() == Qt.MouseButton.RightButton:
            (self.remove_opacity_point if kind == "opacity" else self.remove_color_stop)(index)
        elif event.button() == Qt.MouseButton.LeftButton:
            self.select(kind, index)
            tf = self.session.transfer_function
            hu = (tf.opacity if kind == "opacity" else tf.color)[index][0]
            self._drag = (kind, index, tf, pos.x(), hu)

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        pos = event.position()
        if self._drag is None:
            self._set_readout(self._readout_at(pos))
            return
        kind = self._drag[0]
        lo, hi = self.hu_range if kind != "pan" else self._drag[2]
        hu_per_pixel = (hi - lo) / self.curve_rect().width()
        if kind == "pan":
            delta = (self._drag[1] - pos.x()) * hu_per_pixel
            self.set_view(lo + delta, hi + delta)
            return
        # HU follows the mouse's horizontal motion, not its position: a point grabbed at the view's
        # edge (beyond it) keeps its HU when dragged up or down.
        _, index, _, press_x, start_hu = self._drag
        hu = start_hu + (pos.x() - press_x) * hu_per_pixel
        if kind == "opacity":
            self.move_opacity_point(index, hu, self._opacity_at(pos.y()), record=False)
        else:
            self.move_color_stop(index, hu, record=False)
        self._set_readout(self.describe(kind, index))

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        if self._drag is None:
            return
        kind, before = self._drag[0], self._drag[2]
        self._drag = None
        if kind == "pan":
            self.unsetCursor()
        elif self.session.transfer_function is not before:
            self.session.commit_transfer_function(before)

    def mouseDoubleClickEvent(self, event) -> None:  # noqa: N802
        if event.modifiers() & Qt.KeyboardModifier.ShiftModifier:
            return  # a pan's second click
        hit = self._hit(event.position())
        if hit is None:
            return
        kind, index = hit
        pos = event.position()
        if kind == "curve":
            self.select("opacity", self.add_opacity_point(self.hu_of(pos.x()), self._opacity_at(pos.y())))
        elif kind == "strip":
            self.select("color", self.add_color_stop(self.hu_of(pos.x())))
        elif kind == "color":
            _, cr, cg, cb = self.session.transfer_function.color[index]
            chosen = QColorDialog.getColor(QColor.fromRgbF(cr, cg, cb), self, "Colour of the stop")
            if chosen.isValid():
                hu = self.session.transfer_function.color[index][0]
                self.move_color_stop(index, hu, (chosen.redF(), chosen.greenF(), chosen.blueF()))

    def wheelEvent(self, event) -> None:  # noqa: N802
        notches = event.angleDelta().y() / 120.0
        if notches:
            r = self.curve_rect()
            about = self.hu_of(float(np.clip(event.position().x(), r.left(), r.right())))
            self.zoom(_ZOOM_STEP ** notches, about_hu=about)
            self._set_readout(self._readout_at(event.position()))
        event.accept()

    def leaveEvent(self, event) -> None:  # noqa: N802
        self._set_readout(_HINT)

    def keyPressEvent(self, event) -> None:  # noqa: N802
        if event.key() in (Qt.Key.Key_Home, Qt.Key.Key_F):
            self.fit_range()
        else:
            super().keyPressEvent(event)
