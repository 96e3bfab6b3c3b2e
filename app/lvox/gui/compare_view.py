"""Two renders of the same scene side by side or with a wipe, their FLIP error map, and both times:
the speed-accuracy trade-off for this scan. A is usually pcbex, B the mc reference."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QComboBox, QGridLayout, QHBoxLayout, QLabel, QPushButton, QSlider, QVBoxLayout, QWidget

from lvox.gui.colormap import ColorBar
from lvox.gui.image_view import ImageView, display_bytes
from lvox.model.colormap import MAGMA, apply_colormap

#: The ticks of the FLIP scale bar.
FLIP_TICKS = (0.0, 0.25, 0.5, 0.75, 1.0)


def wipe(a: np.ndarray, b: np.ndarray, fraction: float) -> np.ndarray:
    """A left of ``fraction`` of the width, B right of it, with a white seam.

    Examples
    --------
    >>> import numpy as np
    >>> wipe(np.zeros((1, 4, 3), np.uint8), np.full((1, 4, 3), 9, np.uint8), 0.5)[0, :, 0].tolist()
    [0, 0, 255, 9]
    """
    out = b.copy()
    cut = int(round(fraction * a.shape[1]))
    out[:, :cut] = a[:, :cut]
    if 0 <= cut < a.shape[1]:
        out[:, cut] = 255
    return out


class CompareView(QWidget):
    """Holds renders A and B (finished RenderTasks) and shows them with their FLIP map, painted in
    FLIP's magma with a scale bar (``flip_bar``) under it.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> view = CompareView(); view.mode.count()
    3
    """

    def __init__(self, parent=None) -> None:
        super().__init__(parent)
        self.a = self.b = None
        self.flip_mean: float | None = None
        self._flip_map = None
        self.mode = QComboBox()
        self.mode.addItems(["side by side", "wipe", "FLIP error map"])
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setRange(0, 1000)
        self.slider.setValue(500)
        self.info = QLabel("Render, then 'Use as A' / 'Use as B' (e.g. pcbex and mc).")
        self.info.setWordWrap(True)
        self.left, self.right = ImageView("A"), ImageView("B")
        top = QHBoxLayout()
        top.addWidget(self.mode)
        top.addWidget(self.slider, 1)
        # The scale bar of the FLIP map, under it (the right image), shown in that mode only.
        self.flip_bar = ColorBar("FLIP error")
        self.flip_bar.set_scale(MAGMA, 0.0, 1.0, FLIP_TICKS)
        self.flip_bar.setVisible(False)
        images = QGridLayout()
        images.addWidget(self.left, 0, 0)
        images.addWidget(self.right, 0, 1)
        images.addWidget(self.flip_bar, 1, 1)
        images.setRowStretch(0, 1)
        images.setColumnStretch(0, 1)
        images.setColumnStretch(1, 1)
        layout = QVBoxLayout(self)
        layout.addLayout(top)
        layout.addWidget(self.info)
        layout.addLayout(images, 1)
        self.mode.currentIndexChanged.connect(self.refresh)
        self.slider.valueChanged.connect(self.refresh)

    def set_render(self, which: str, task) -> None:
        """Makes a finished render A or B.
        
        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np
        >>> from types import SimpleNamespace
        >>> fake = lambda v: SimpleNamespace(image=np.full((4, 4, 3), v, np.float32), integrator="mc",
        ...                                  result=SimpleNamespace(total_seconds=1.0))
        >>> view = CompareView(); view.set_render("A", fake(0.5)); view.set_render("B", fake(0.5))
        >>> view.flip_mean
        0.0
        """
        setattr(self, which.lower(), task)
        self.flip_mean = None
        self._flip_map = None
        self.refresh()

    def _flip(self):
        if self._flip_map is None and self.a is not None and self.b is not None:
            if self.a.image.shape != self.b.image.shape:
                return None
            try:
                from lvox.bench.metrics import flip
            except ImportError:
                return None
            try:
                self.flip_mean, _, self._flip_map = flip(self.a.image, self.b.image)
            except Exception:  # noqa: BLE001 - flip-evaluator missing: say so, keep the view
                return None
        return self._flip_map

    def refresh(self, *_) -> None:
        """Redraws A and B in the chosen mode, with their times and FLIP.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> view = CompareView(); view.refresh(); view.info.text().startswith("Render")
        True
        """
        a = display_bytes(self.a.image, 0.0) if self.a is not None else None
        b = display_bytes(self.b.image, 0.0) if self.b is not None else None
        mode = self.mode.currentText()
        self.slider.setVisible(mode == "wipe")
        self.right.setVisible(mode != "wipe")
        self.flip_bar.setVisible(mode == "FLIP error map" and self._flip() is not None)
        if mode == "wipe" and a is not None and b is not None and a.shape == b.shape:
            self.left.set_bytes(wipe(a, b, self.slider.value() / 1000))
        elif mode == "FLIP error map":
            fm = self._flip()
            self.left.set_bytes(a)
            # FLIP's own look: its error in [0, 1] through magma, black none, pale yellow the most.
            self.right.set_bytes(None if fm is None else apply_colormap(fm, MAGMA, 0.0, 1.0))
        else:
            self.left.set_bytes(a)
            self.right.set_bytes(b)
        parts = []
        for name, t in (("A", self.a), ("B", self.b)):
            if t is not None:
                parts.append(f"{name}: {t.integrator} {t.result.total_seconds:.1f} s")
        if self.a is not None and self.b is not None:
            self._flip()
            if self.flip_mean is not None:
                parts.append(f"mean FLIP(A, B) = {self.flip_mean:.4f}")
            elif self.a.image.shape != self.b.image.shape:
                parts.append("different sizes: no FLIP")
            else:
                parts.append("FLIP needs pip install 'lvox[bench]'")
        self.info.setText("   ".join(parts) or "Render, then 'Use as A' / 'Use as B' (e.g. pcbex and mc).")

    def use_buttons(self, render_panel) -> QWidget:
        """'Use as A' and 'Use as B' buttons that take the render panel's last finished render.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from types import SimpleNamespace
        >>> box = CompareView().use_buttons(SimpleNamespace(last_done=None))
        >>> box.layout().count()
        2
        """
        box = QWidget()
        row = QHBoxLayout(box)
        for which in ("A", "B"):
            b = QPushButton(f"Use last render as {which}")
            b.clicked.connect(lambda _=False, w=which: render_panel.last_done and self.set_render(w, render_panel.last_done))
            row.addWidget(b)
        return box
