"""One slice view (axial, coronal or sagittal): the windowed slice at its true aspect, the linked
crosshair, orientation letters, a scale bar, a ruler, and mouse and keyboard control (see
``SLICE_VIEW_KEYS``).

The overlay texts sit on translucent dark backings so they read on white bone, laid out in separate
places: the orientation letters at the middle of the edges, the slice number top left, window/level
top right, the scale bar bottom left and the ruler's length bottom right; where a corner is too small
a text goes on two lines, then the font shrinks (see :meth:`SliceView.overlay_rects`)."""

from __future__ import annotations

import math

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QFont, QFontMetricsF, QPainter, QPen
from PySide6.QtWidgets import QWidget

from lvox.errors import LvoxError
from lvox.gui.image_view import fit_rect
from lvox.gui.qimage import to_qimage
from lvox.model.windowing import auto_window, drag_window, window_to_uint8

#: What the mouse and the keys do in a slice view (for a help menu). Up = towards the last slice, as the wheel.
SLICE_VIEW_KEYS: tuple[tuple[str, str], ...] = (
    ("Wheel, Up / Down", "next / previous slice"),
    ("Page Up / Page Down", "10 % of the slices forward / back (at least one)"),
    ("Home / End", "first / last slice"),
    ("Left drag", "window / level (right: wider, down: higher level)"),
    ("Left drag on a crop-box edge (green, within 5 px)", "moves that face of the crop box (set on release)"),
    ("Left drag on a clip plane's line (magenta, within 5 px)", "moves the plane along its normal (set on release)"),
    ("Left click", "move the crosshair (all three views)"),
    ("Right drag, Shift + left drag", "ruler: a line and its length in mm (until the next ruler or Esc)"),
    ("Esc", "remove the ruler"),
    ("A", "auto window/level from the scan's histogram"),
)
#: How near an edge of the crop box or a clip plane's line [widget pixels] a left press grabs it (else it
#: drags window/level or moves the crosshair, as ever).
CLIP_GRAB_PX = 5.0
#: A page of Page Up / Page Down, as a fraction of the view's slice count.
PAGE_FRACTION = 0.1
#: The round lengths a scale bar may show [mm].
SCALE_BAR_MM = (1, 2, 5, 10, 20, 50, 100)

_BACKING = QColor(0, 0, 0, 170)  # behind every overlay text: white bone shows through as dark grey
_LETTER_COLOR = QColor(255, 255, 120)
_TEXT_COLOR = QColor(225, 225, 225)
_BAR_COLOR = QColor(255, 255, 255)
_RULER_COLOR = QColor(80, 220, 255)
_CLIP_BOX_COLOR = QColor(77, 230, 120)  # the 3D view's handles are in the same colours
_CLIP_PLANE_COLOR = QColor(255, 90, 220)
_CLIP_SHADE = QColor(0, 0, 0, 140)  # over what the clip cuts away
_OUTLINE = QColor(0, 0, 0, 200)
_BOX_FACES = ("x max", "x min", "y max", "y min", "z max", "z min")  # Clip.half_spaces()'s order
_MARGIN = 3.0  # backing to widget edge
_PAD = 2.0  # text to backing edge
_GAP = 4.0  # between backings
_BAR_HEIGHT = 3.0
_FONT_PX = (7, 14)  # smallest and largest overlay font [px]


def _block_size(metrics: QFontMetricsF, lines) -> tuple[float, float]:
    width = max(metrics.horizontalAdvance(line) for line in lines)
    return math.ceil(width) + 2 * _PAD, math.ceil(metrics.height()) * len(lines) + 2 * _PAD


def _clip_polygon(points, labels, a, b, e, label):
    """Sutherland-Hodgman: the convex polygon ``points`` (each edge i -> i+1 labelled ``labels[i]``) cut to
    ``a x + b y <= e``; the new edge along the cut is labelled ``label``."""
    if math.hypot(a, b) < 1e-12:  # parallel to the plane of the view: all kept or all cut
        return (points, labels) if e >= 0 else ([], [])
    out, out_labels = [], []
    n = len(points)
    for i in range(n):
        p, q, lab = points[i], points[(i + 1) % n], labels[i]
        fp, fq = a * p[0] + b * p[1] - e, a * q[0] + b * q[1] - e
        if fp <= 0:
            out.append(p)
            out_labels.append(lab)
        if (fp <= 0) != (fq <= 0):
            t = fp / (fp - fq)
            x = (p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]))
            out.append(x)
            out_labels.append(label if fp <= 0 else lab)
    return out, out_labels


def _segment_distance(p, a, b) -> float:
    ax, ay, bx, by = a.x(), a.y(), b.x(), b.y()
    dx, dy = bx - ax, by - ay
    t = 0.0 if dx == dy == 0 else min(1.0, max(0.0, ((p.x() - ax) * dx + (p.y() - ay) * dy) / (dx * dx + dy * dy)))
    return math.hypot(p.x() - ax - t * dx, p.y() - ay - t * dy)


class SliceView(QWidget):
    """Draws one view of the session's scan; the crosshair voxel is shared by the three views.

    Signals: ``cursor_moved(i, j, k)`` on a click; ``hovered(text)`` with the voxel and HU under the mouse.
    Keys (when it has focus; a click gives it): see ``SLICE_VIEW_KEYS``.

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
        self.ruler = None  # (start, end) in slice pixels (column, row), so it follows resizes
        self._measuring = False
        self._clip_drag = None  # a crop-box edge or clip plane being dragged: what, where it started
        self._clip_preview = None  # the clip as dragged (the session's is set on release)
        session.scene_changed.connect(self._scene_changed)
        self.setMinimumSize(160, 160)
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.WheelFocus)
        self.setContextMenuPolicy(Qt.ContextMenuPolicy.PreventContextMenu)  # the right button draws rulers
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
        self.ruler = None
        self._measuring = False  # a ruler drag does not outlive its scan
        self._clip_drag = self._clip_preview = None  # nor a clip drag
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

    def mm_per_pixel(self) -> float | None:
        """Millimetres per widget pixel of the shown slice (the same across and down: the aspect is true).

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
        >>> view.mm_per_pixel()  # 5 columns of 1 mm across 200 pixels
        0.025
        """
        if self._image is None:
            return None
        return self._image.width() * self.geometry_.pixel_mm(self.view)[1] / self.image_rect().width()

    def _layout(self):
        """(font, {name: (backing, lines, colour, alignment)}, scale bar or None) for the current size."""
        width, height = float(self.width()), float(self.height())
        g = self.geometry_
        labels = g.labels(self.view)
        n = g.count(self.view)
        forms = {"slice": ([f"{self.view} {self.index + 1}/{n}"], [self.view, f"{self.index + 1}/{n}"]),
                 "window": ([f"W {self.session.window:.0f} L {self.session.level:.0f}"],
                            [f"W {self.session.window:.0f}", f"L {self.session.level:.0f}"])}
        mm = self.ruler_mm()
        if mm is not None:
            forms["ruler"] = ([f"ruler {mm:.1f} mm"], [f"{mm:.1f} mm"])
        left_, right_ = Qt.AlignmentFlag.AlignLeft, Qt.AlignmentFlag.AlignRight
        biggest = int(np.clip(min(width, height) / 16, *_FONT_PX))
        for size in range(biggest, _FONT_PX[0] - 1, -1):
            last_try = size == _FONT_PX[0]
            font = QFont(self.font())
            font.setPixelSize(size)
            metrics = QFontMetricsF(font)
            blocks = {}
            for edge in ("left", "right", "top", "bottom"):
                w, h = _block_size(metrics, [labels[edge]])
                x = {"left": _MARGIN, "right": width - _MARGIN - w}.get(edge, (width - w) / 2)
                y = {"top": _MARGIN, "bottom": height - _MARGIN - h}.get(edge, (height - h) / 2)
                blocks[edge] = (QRectF(x, y, w, h), [labels[edge]], _LETTER_COLOR, Qt.AlignmentFlag.AlignHCenter)
            top, bottom, left, right = (blocks[e][0] for e in ("top", "bottom", "left", "right"))
            # Each corner's text keeps to the space between the letters of its two edges.
            corners = {
                "slice": (QRectF(QPointF(_MARGIN, _MARGIN), QPointF(top.left() - _GAP, left.top() - _GAP)), left_),
                "window": (QRectF(QPointF(top.right() + _GAP, _MARGIN), QPointF(width - _MARGIN, right.top() - _GAP)),
                           right_),
                "ruler": (QRectF(QPointF(bottom.right() + _GAP, right.bottom() + _GAP),
                                 QPointF(width - _MARGIN, height - _MARGIN)), right_),
            }
            fits = True
            for name, candidates in forms.items():
                region, align = corners[name]
                for lines in candidates:
                    w, h = _block_size(metrics, lines)
                    if (w <= region.width() and h <= region.height()) or (last_try and lines is candidates[-1]):
                        break
                else:
                    fits = False
                    break
                x = region.left() if align == left_ else region.right() - w
                y = region.top() if name != "ruler" else region.bottom() - h
                blocks[name] = (QRectF(x, y, w, h), lines, _TEXT_COLOR, align)
            if fits:
                break
        scale_region = QRectF(QPointF(_MARGIN, left.bottom() + _GAP), QPointF(bottom.left() - _GAP, height - _MARGIN))
        return font, blocks, self._fit_scale_bar(metrics, scale_region)

    def _fit_scale_bar(self, metrics: QFontMetricsF, region: QRectF):
        """(backing, label, bar, mm) of the round length nearest 1/5 of the image width that fits ``region``."""
        px_per_mm = 1.0 / self.mm_per_pixel()
        target = self.image_rect().width() / 5.0
        best = None
        for mm in SCALE_BAR_MM:
            bar = mm * px_per_mm
            label = f"{mm} mm"
            w, h = _block_size(metrics, [label])
            w, h = max(w, bar + 2 * _PAD), h + 2 + _BAR_HEIGHT
            if w > region.width() or h > region.height() or bar < 2:
                continue
            miss = abs(math.log(bar / target))
            if best is None or miss < best[0]:
                best = (miss, mm, bar, label, w, h)
        if best is None:
            return None
        _, mm, bar, label, w, h = best
        backing = QRectF(region.left(), region.bottom() - h, w, h)
        bar_rect = QRectF(backing.left() + _PAD, backing.bottom() - _PAD - _BAR_HEIGHT, bar, _BAR_HEIGHT)
        return backing, label, bar_rect, mm

    def overlay_rects(self) -> dict[str, QRectF]:
        """The backings of the overlay texts in widget pixels: the edge letters ``left``, ``right``, ``top``,
        ``bottom``; ``slice`` (top left), ``window`` (top right), ``scale`` (bottom left) and, while there is a
        ruler, ``ruler`` (bottom right). They never overlap (empty without a scan).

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
        >>> sorted(view.overlay_rects())
        ['bottom', 'left', 'right', 'scale', 'slice', 'top', 'window']
        """
        if self._image is None:
            return {}
        _, blocks, scale = self._layout()
        rects = {name: block[0] for name, block in blocks.items()}
        if scale is not None:
            rects["scale"] = scale[0]
        return rects

    def scale_bar(self) -> tuple[int, QRectF] | None:
        """The scale bar: (its length in mm, its rectangle in widget pixels); None without a scan or room.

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
        >>> mm, bar = view.scale_bar(); mm, bar.width()  # 40 pixels per mm
        (1, 40.0)
        """
        if self._image is None:
            return None
        scale = self._layout()[2]
        return None if scale is None else (scale[3], scale[2])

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
        self._paint_clip_shade(p, rect)
        p.setPen(QPen(QColor(255, 200, 0, 160), 1))
        p.drawLine(QPointF(rect.left(), y), QPointF(rect.right(), y))
        p.drawLine(QPointF(x, rect.top()), QPointF(x, rect.bottom()))
        self._paint_clip_lines(p)
        if self.ruler is not None:
            a, b = (self._widget_point(q) for q in self.ruler)
            p.setRenderHint(QPainter.RenderHint.Antialiasing)
            p.setPen(QPen(QColor(0, 0, 0, 200), 4))  # a dark outline keeps the line visible on bone
            p.drawLine(a, b)
            p.setPen(QPen(_RULER_COLOR, 2))
            p.drawLine(a, b)
            for end in (a, b):
                p.drawEllipse(end, 3, 3)
            p.setRenderHint(QPainter.RenderHint.Antialiasing, False)
        font, blocks, scale = self._layout()
        p.setFont(font)
        line_height = math.ceil(QFontMetricsF(font).height())
        for backing, lines, color, align in blocks.values():
            p.fillRect(backing, _BACKING)
            p.setPen(color)
            for n, line in enumerate(lines):
                p.drawText(QRectF(backing.left() + _PAD, backing.top() + _PAD + n * line_height,
                                  backing.width() - 2 * _PAD, line_height), align | Qt.AlignmentFlag.AlignVCenter, line)
        if scale is not None:
            backing, label, bar, _ = scale
            p.fillRect(backing, _BACKING)
            p.setPen(_TEXT_COLOR)
            p.drawText(QRectF(backing.left() + _PAD, backing.top() + _PAD, backing.width() - 2 * _PAD, line_height),
                       Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignVCenter, label)
            p.fillRect(bar, _BAR_COLOR)

    # ----------------------------------------------------------------------------- clipping

    def _scene_changed(self) -> None:
        if self._clip_drag is None:
            self.update()  # the clip may have changed: redraw its overlay

    def _world_affine(self):
        """(A0, Ax, Ay): the world point [mm] at widget position (x, y) of this view's slice is
        ``A0 + x Ax + y Ay`` (None without a scan)."""
        vol = self.session.volume
        if self._image is None or vol is None or self.geometry_ is None:
            return None
        g, idx = self.geometry_, self.index
        v00 = np.asarray(g.voxel(self.view, idx, 0, 0), float)
        dc = np.asarray(g.voxel(self.view, idx, 0, 1), float) - v00
        dr = np.asarray(g.voxel(self.view, idx, 1, 0), float) - v00
        m = np.asarray(vol.world_from_voxel, float)
        rect = self.image_rect()
        sc, sr = self._image.width() / rect.width(), self._image.height() / rect.height()
        # Voxel (continuous) at slice pixel (c, r): v00 + (c - 0.5) dc + (r - 0.5) dr; c = (x - left) sc.
        base = v00 - (0.5 + rect.left() * sc) * dc - (0.5 + rect.top() * sr) * dr
        return m[:3, :3] @ base + m[:3, 3], m[:3, :3] @ (dc * sc), m[:3, :3] @ (dr * sr)

    def _world_at(self, pos) -> np.ndarray | None:
        affine = self._world_affine()
        if affine is None:
            return None
        a0, ax, ay = affine
        return a0 + pos.x() * ax + pos.y() * ay

    def shown_clip(self):
        """The clip this view draws: the session's (volume 0), or the one being dragged here.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> SliceView(Session(), "axial").shown_clip() is None
        True
        """
        return self._clip_preview if self._clip_preview is not None else self.session.clip()

    def _half_planes(self, half_spaces):
        """The clip's half-spaces on this slice in widget pixels: (a, b, e) with kept ``a x + b y <= e``."""
        a0, ax, ay = self._world_affine()
        return [(float(np.dot(h[:3], ax)), float(np.dot(h[:3], ay)), float(h[3] - np.dot(h[:3], a0)))
                for h in half_spaces]

    def clip_overlay(self) -> dict:
        """What this view draws of the clip, in widget pixels: ``box`` {face: (end, end)} for the crop box's
        edges on this slice (faces "x max", "x min", ..., "z min"), ``planes`` {index: (end, end)} for the
        line each clip plane cuts across the image; empty without a clip or a scan.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> SliceView(Session(), "axial").clip_overlay()
        {'box': {}, 'planes': {}}
        """
        out = {"box": {}, "planes": {}}
        clip = self.shown_clip()
        if clip is None or self._world_affine() is None:
            return out
        rect = self.image_rect()
        if clip.box is not None:
            big = max(self.width(), self.height()) * 4.0
            points = [(-big, -big), (big, -big), (big, big), (-big, big)]
            labels = [None] * 4
            for face, (a, b, e) in zip(_BOX_FACES, self._half_planes(clip.box.half_spaces())):
                points, labels = _clip_polygon(points, labels, a, b, e, face)
            n = len(points)
            for i in range(n):
                if labels[i] is not None:
                    p, q = points[i], points[(i + 1) % n]
                    if math.hypot(q[0] - p[0], q[1] - p[1]) > 0.5:
                        out["box"][labels[i]] = (QPointF(*p), QPointF(*q))
        corners = [(rect.left(), rect.top()), (rect.right(), rect.top()), (rect.right(), rect.bottom()),
                   (rect.left(), rect.bottom())]
        for i, (a, b, e) in enumerate(self._half_planes([p.half_space() for p in clip.planes])):
            if math.hypot(a, b) < 1e-9:
                continue  # parallel to this slice
            # The line a x + b y = e across the image: the kept side of the image, its edge on the line.
            points, labels = _clip_polygon(corners, ["image"] * 4, a, b, e, "line")
            ends = [(points[k], points[(k + 1) % len(points)]) for k, lab in enumerate(labels) if lab == "line"]
            if ends:
                out["planes"][i] = (QPointF(*ends[0][0]), QPointF(*ends[0][1]))
        return out

    def clip_item_at(self, pos):
        """What a left press at ``pos`` grabs: ``("box", face)``, ``("plane", index)`` (the nearest within
        :data:`CLIP_GRAB_PX`), or None.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from PySide6.QtCore import QPointF
        >>> from lvox.model.session import Session
        >>> SliceView(Session(), "axial").clip_item_at(QPointF(3, 3)) is None
        True
        """
        overlay = self.clip_overlay()
        best = None
        for kind, items in (("box", overlay["box"]), ("plane", overlay["planes"])):
            for key, (a, b) in items.items():
                d = _segment_distance(pos, a, b)
                if d <= CLIP_GRAB_PX and (best is None or d < best[0]):
                    best = (d, (kind, key))
        return None if best is None else best[1]

    def _dragged_clip(self, pos):
        """The clip with the grabbed face or plane moved by the drag from its press to ``pos``."""
        (kind, key), start, clip = self._clip_drag
        now = self._world_at(pos)
        if clip is None or start is None or now is None:
            return None
        delta = now - start
        data = clip.model_dump(mode="json", exclude_none=True)
        if kind == "box":
            face = _BOX_FACES.index(key)
            axis, end = face // 2, ("max", "min")[face % 2]
            lo, hi = data["box"]["min"], data["box"]["max"]
            gap = float(min(self.geometry_.spacing))  # the box keeps at least a voxel's width
            value = (lo if end == "min" else hi)[axis] + float(delta[axis])
            if end == "max":
                hi[axis] = max(value, lo[axis] + gap)
            else:
                lo[axis] = min(value, hi[axis] - gap)
        else:
            plane = data["planes"][key]
            n = np.asarray(plane["normal"], float)
            n = n / np.linalg.norm(n)
            plane["point"] = (np.asarray(plane["point"], float) + n * float(n @ delta)).tolist()
        from lvox.scene import Clip

        return Clip.model_validate(data)

    def _paint_clip_shade(self, p: QPainter, rect: QRectF) -> None:
        """Darkens what the clip cuts away from this slice."""
        clip = self.shown_clip()
        if clip is None or self._world_affine() is None:
            return
        points = [(rect.left(), rect.top()), (rect.right(), rect.top()), (rect.right(), rect.bottom()),
                  (rect.left(), rect.bottom())]
        labels = [None] * 4
        for a, b, e in self._half_planes(clip.half_spaces()):
            points, labels = _clip_polygon(points, labels, a, b, e, None)
        from PySide6.QtGui import QPainterPath, QPolygonF

        shade = QPainterPath()
        shade.addRect(rect)
        if len(points) >= 3:
            kept = QPainterPath()
            kept.addPolygon(QPolygonF([QPointF(*q) for q in points]))
            kept.closeSubpath()
            shade = shade.subtracted(kept)
        p.fillPath(shade, _CLIP_SHADE)

    def _paint_clip_lines(self, p: QPainter) -> None:
        """The crop box's edges (green) and the clip planes' lines (magenta, a tick towards the kept side)."""
        overlay = self.clip_overlay()
        if not overlay["box"] and not overlay["planes"]:
            return
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        for color, segments in ((_CLIP_BOX_COLOR, overlay["box"].values()),
                                (_CLIP_PLANE_COLOR, overlay["planes"].values())):
            for a, b in segments:
                p.setPen(QPen(_OUTLINE, 4))  # a dark outline keeps the line visible on bone
                p.drawLine(a, b)
                p.setPen(QPen(color, 2))
                p.drawLine(a, b)
        clip = self.shown_clip()
        for i, (a, b) in overlay["planes"].items():
            h = self._half_planes([clip.planes[i].half_space()])[0]
            norm = math.hypot(h[0], h[1])
            mid = QPointF((a.x() + b.x()) / 2, (a.y() + b.y()) / 2)
            tip = QPointF(mid.x() - 12 * h[0] / norm, mid.y() - 12 * h[1] / norm)
            p.setPen(QPen(_OUTLINE, 4))
            p.drawLine(mid, tip)
            p.setPen(QPen(_CLIP_PLANE_COLOR, 2))
            p.drawLine(mid, tip)
        p.setRenderHint(QPainter.RenderHint.Antialiasing, False)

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

    def _slice_point(self, pos, clamp: bool = False) -> QPointF | None:
        """A widget position in slice pixels (column, row, fractional); None outside the image unless ``clamp``."""
        rect = self.image_rect()
        if self._image is None or (not clamp and not rect.contains(pos)):
            return None
        col = (pos.x() - rect.left()) / rect.width() * self._image.width()
        row = (pos.y() - rect.top()) / rect.height() * self._image.height()
        return QPointF(min(max(col, 0.0), self._image.width()), min(max(row, 0.0), self._image.height()))

    def _widget_point(self, point: QPointF) -> QPointF:
        rect = self.image_rect()
        return QPointF(rect.left() + point.x() * rect.width() / self._image.width(),
                       rect.top() + point.y() * rect.height() / self._image.height())

    def ruler_mm(self) -> float | None:
        """Length of the ruler in mm, from the scan's true pixel spacing (None: no ruler).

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
        >>> view.ruler = (QPointF(0, 0), QPointF(3, 4)); view.ruler_mm()  # 3 columns, 4 rows of 1 mm
        5.0
        """
        if self.ruler is None or self.geometry_ is None:
            return None
        (a, b), (row_mm, col_mm) = self.ruler, self.geometry_.pixel_mm(self.view)
        return math.hypot((b.x() - a.x()) * col_mm, (b.y() - a.y()) * row_mm)

    def clear_ruler(self) -> None:
        """Removes the ruler (what Esc does).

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
        >>> view.ruler = (QPointF(0, 0), QPointF(3, 4)); view.clear_ruler(); view.ruler_mm() is None
        True
        """
        self.ruler = None
        self.update()

    def page_step(self) -> int:
        """Slices per Page Up / Page Down: ``PAGE_FRACTION`` (10 %) of the view's slices, at least one.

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
        >>> view.page_step()  # 3 axial slices
        1
        """
        if self.geometry_ is None:
            return 1
        return max(1, round(self.geometry_.count(self.view) * PAGE_FRACTION))

    def apply_auto_window(self) -> tuple[float, float] | None:
        """Sets the session's window/level from the scan's histogram (:func:`auto_window`; key A); returns it.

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
        >>> view.apply_auto_window(), (s.window, s.level)  # values 0..59: percentiles 2 and 98
        ((57.0, 30.0), (57.0, 30.0))
        """
        if self.session.volume is None:
            return None
        window, level = auto_window(self.session.volume.hu)
        self.session.set_window(window, level)
        return window, level

    def wheelEvent(self, event) -> None:  # noqa: N802
        steps = event.angleDelta().y() // 120 or (1 if event.angleDelta().y() > 0 else -1)
        self.set_index(self.index + steps)

    def keyPressEvent(self, event) -> None:  # noqa: N802
        if self.geometry_ is None:
            super().keyPressEvent(event)
            return
        key, page = event.key(), self.page_step()
        steps = {Qt.Key.Key_Up: 1, Qt.Key.Key_Down: -1, Qt.Key.Key_PageUp: page, Qt.Key.Key_PageDown: -page}
        plain = not event.modifiers() & (Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.AltModifier |
                                         Qt.KeyboardModifier.MetaModifier)
        if key in steps:
            self.set_index(self.index + steps[key])
        elif key == Qt.Key.Key_Home:
            self.set_index(0)
        elif key == Qt.Key.Key_End:
            self.set_index(self.geometry_.count(self.view) - 1)
        elif key == Qt.Key.Key_Escape and self.ruler is not None:
            self.clear_ruler()
        elif key == Qt.Key.Key_A and plain:
            self.apply_auto_window()
        else:
            super().keyPressEvent(event)  # not ours: the window's shortcuts may want it
            return
        event.accept()

    def mousePressEvent(self, event) -> None:  # noqa: N802
        self.setFocus(Qt.FocusReason.MouseFocusReason)  # the keys page this view after a click
        shifted = bool(event.modifiers() & Qt.KeyboardModifier.ShiftModifier)
        if event.button() == Qt.MouseButton.RightButton or (event.button() == Qt.MouseButton.LeftButton and shifted):
            start = self._slice_point(event.position())
            if start is not None:  # a new ruler replaces the old one
                self.ruler, self._measuring = (start, start), True
                self.update()
            return
        if event.button() == Qt.MouseButton.LeftButton:
            self._press = (event.position(), self.session.window, self.session.level)
            self._dragged = False
            hit = self.clip_item_at(event.position())
            if hit is not None:
                self._clip_drag = (hit, self._world_at(event.position()), self.session.clip())

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        pos = event.position()
        ijk = self.voxel_at(pos)
        if ijk is not None and self.session.volume is not None:
            i, j, k = ijk
            hu = float(self.session.volume.hu[k, j, i])
            self.hovered.emit(f"{self.view}: voxel ({i}, {j}, {k})  {hu:.0f} HU")
        if self._measuring:
            self.ruler = (self.ruler[0], self._slice_point(pos, clamp=True))
            self.update()
            return
        if self._press is None:  # hovering: say what a press here would grab
            hit = self.clip_item_at(pos)
            if hit is None:
                self.unsetCursor()
            else:
                a, b = self.clip_overlay()["box" if hit[0] == "box" else "planes"][hit[1]]
                across = abs(b.x() - a.x()) >= abs(b.y() - a.y())
                self.setCursor(Qt.CursorShape.SizeVerCursor if across else Qt.CursorShape.SizeHorCursor)
        if self._press is not None and self._clip_drag is not None:
            start = self._press[0]
            if abs(pos.x() - start.x()) + abs(pos.y() - start.y()) > 3:
                self._dragged = True
            if self._dragged:
                self._clip_preview = self._dragged_clip(pos)
                self.update()
            return
        if self._press is not None:
            start, window, level = self._press
            dx, dy = pos.x() - start.x(), pos.y() - start.y()
            if abs(dx) + abs(dy) > 3:
                self._dragged = True
            if self._dragged:
                self.session.set_window(*drag_window(window, level, dx, dy))

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        if self._measuring:
            self._measuring = False
            self.ruler = (self.ruler[0], self._slice_point(event.position(), clamp=True))
            a, b = (self._widget_point(q) for q in self.ruler)
            if math.hypot(b.x() - a.x(), b.y() - a.y()) < 3:  # a click, not a drag: no ruler
                self.ruler = None
            self.update()
            return
        if self._clip_drag is not None and self._dragged:
            clip = self._dragged_clip(event.position())
            self._clip_drag, self._clip_preview, self._press = None, None, None
            self.update()
            if clip is not None:
                try:
                    self.session.set_clip(clip)
                except LvoxError as e:  # the model refuses it: say so, keep the last clip
                    self.session.error.emit(str(e))
            return
        self._clip_drag, self._clip_preview = None, None  # a click on an edge still moves the crosshair
        if self._press is not None and not self._dragged:
            ijk = self.voxel_at(event.position())
            if ijk is not None:
                self.cursor_moved.emit(*ijk)
        self._press = None
