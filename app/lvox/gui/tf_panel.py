"""The transfer-function dock: the editor, numeric entry of the selected point (HU, opacity, colour),
a readout of what is under the mouse, presets (lvox's and the user's own), the density scale,
JSON save/load, "save as preset", undo and redo."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtGui import QColor
from PySide6.QtWidgets import (QColorDialog, QComboBox, QDoubleSpinBox, QFileDialog, QHBoxLayout, QInputDialog,
                               QLabel, QPushButton, QSizePolicy, QVBoxLayout, QWidget)

from lvox.errors import LvoxError
from lvox.gui.tf_editor import TransferFunctionEditor
from lvox.model.user_files import user_preset_dir
from lvox.transfer import HU_MAX, HU_MIN, TransferFunction, preset, preset_names


class TransferFunctionPanel(QWidget):
    """Everything about the transfer function of the session's first volume.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> from lvox.model.session import Session
    >>> from lvox.transfer import preset
    >>> s = Session(); s.set_transfer_function(preset("bone")); errors = []
    >>> panel = TransferFunctionPanel(s, errors.append)
    >>> panel.presets.currentText()
    'bone'
    """

    def __init__(self, session, report_error, parent=None) -> None:
        super().__init__(parent)
        self.session, self.report_error = session, report_error
        self.editor = TransferFunctionEditor(session)
        self.presets = QComboBox()
        self.presets.setAccessibleName("transfer function presets")
        self.density = QDoubleSpinBox()
        self.density.setRange(0.0, 1000.0)
        self.density.setDecimals(4)
        self.density.setSingleStep(0.005)
        self.density.setSuffix(" /mm")
        self.density.setToolTip("extinction where opacity is 1 (sigma_t = opacity x density scale)")
        self._point_row()
        self.readout = QLabel(self.editor.readout)
        self.readout.setAccessibleName("transfer function readout")
        self.readout.setWordWrap(True)
        self.readout.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)  # long text wraps
        self.readout.setFixedHeight(2 * self.readout.fontMetrics().lineSpacing() + 2)  # two lines: no jumps
        self.readout.setAlignment(Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignTop)
        self.readout.setStyleSheet("color: #bbb;")
        self.undo_button, self.redo_button = QPushButton("Undo"), QPushButton("Redo")
        save_preset, load_json, save_json = QPushButton("Save as preset…"), QPushButton("Load…"), QPushButton("Save…")
        row1 = QHBoxLayout()
        row1.addWidget(QLabel("Preset"))
        row1.addWidget(self.presets, 1)
        row1.addWidget(QLabel("Density"))
        row1.addWidget(self.density)
        row2 = QHBoxLayout()
        for b in (self.undo_button, self.redo_button, save_preset, load_json, save_json):
            row2.addWidget(b)
        layout = QVBoxLayout(self)
        layout.addLayout(row1)
        layout.addWidget(self.editor, 1)
        layout.addWidget(self.readout)
        layout.addLayout(self.point_row)
        layout.addLayout(row2)
        self._fill_presets()
        self.presets.activated.connect(lambda _: self.apply_preset(self.presets.currentData()))
        self.density.valueChanged.connect(self._density_changed)
        self.undo_button.clicked.connect(session.undo)
        self.redo_button.clicked.connect(session.redo)
        save_preset.clicked.connect(self._ask_preset_name)
        load_json.clicked.connect(self._ask_load)
        save_json.clicked.connect(self._ask_save)
        self.editor.readout_changed.connect(self.readout.setText)
        self.editor.selection_changed.connect(self._sync_point)
        session.tf_changed.connect(self._sync)
        session.history_changed.connect(self._sync)
        self._sync()

    def _point_row(self) -> None:
        """The selected point's numeric entry: an edit is applied on Enter, focus out or an arrow step."""
        self.point_label = QLabel("Point")
        self.point_label.setMinimumWidth(self.point_label.fontMetrics().horizontalAdvance("Point 888"))  # no jumps
        self.point_hu = QDoubleSpinBox()
        self.point_hu.setRange(HU_MIN, HU_MAX)
        self.point_hu.setDecimals(1)
        self.point_hu.setSingleStep(10.0)
        self.point_hu.setSuffix(" HU")
        self.point_hu.setAccessibleName("HU of the selected point")
        self.point_opacity = QDoubleSpinBox()
        self.point_opacity.setRange(0.0, 1.0)
        self.point_opacity.setDecimals(3)
        self.point_opacity.setSingleStep(0.01)
        self.point_opacity.setAccessibleName("opacity of the selected point")
        for box in (self.point_hu, self.point_opacity):
            box.setKeyboardTracking(False)  # one edit per entered number, not per keystroke
        self.point_color = QPushButton("Colour…")
        self.point_color.setAccessibleName("colour of the selected point")
        self.point_color.setToolTip("the gradient's colour at the point's HU (a colour stop is added there if needed)")
        self.fit_button = QPushButton("Fit")
        self.fit_button.setToolTip("show the scan's range again (0.5-99.5 percentile), as on opening; or Home")
        self.point_row = QHBoxLayout()
        self.point_row.addWidget(self.point_label)
        self.point_row.addWidget(self.point_hu, 1)
        self.point_row.addWidget(QLabel("Opacity"))
        self.point_row.addWidget(self.point_opacity, 1)
        self.point_row.addWidget(self.point_color)
        self.point_row.addWidget(self.fit_button)
        self.point_hu.valueChanged.connect(self._point_hu_entered)
        self.point_opacity.valueChanged.connect(self._point_opacity_entered)
        self.point_color.clicked.connect(self._ask_point_color)
        self.fit_button.clicked.connect(self.editor.fit_range)

    # ----------------------------------------------------------------------------- presets

    def _fill_presets(self) -> None:
        self.presets.clear()
        for name in preset_names():
            self.presets.addItem(name, ("builtin", name))
        for path in sorted(user_preset_dir().glob("*.json")):
            self.presets.addItem(f"{path.stem} (mine)", ("file", str(path)))

    def apply_preset(self, data) -> None:
        """Applies a preset given as ("builtin", name) or ("file", path); one undo step.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); errors = []
        >>> panel = TransferFunctionPanel(s, errors.append)
        >>> panel.apply_preset(("builtin", "lung")); s.transfer_function.name, panel.presets.currentText()
        ('lung', 'lung')
        >>> panel.apply_preset(("file", "missing.json")); "missing.json" in errors[0]
        True
        """
        try:
            kind, value = data
            tf = preset(value) if kind == "builtin" else TransferFunction.load(value)
        except LvoxError as e:
            self.report_error(str(e))
            return
        self.session.set_transfer_function(tf)

    def save_as_preset(self, name: str) -> Path | None:
        """Saves the current function as the user's preset ``name`` (listed from now on).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); errors = []
        >>> panel = TransferFunctionPanel(s, errors.append)
        >>> import tempfile
        >>> from lvox.model.user_files import using_config_dir
        >>> with using_config_dir(tempfile.mkdtemp()):
        ...     print(panel.save_as_preset("my bone").name)
        ...     panel.save_as_preset("a/b")
        my bone.json
        >>> errors[-1]
        "cannot save a preset named 'a/b': give a plain name"
        """
        tf = self.session.transfer_function
        name = name.strip()
        if tf is None or not name or any(c in name for c in "/\\:"):
            self.report_error(f"cannot save a preset named {name!r}: give a plain name")
            return None
        path = TransferFunction(**{**tf.model_dump(), "name": name}).save(user_preset_dir() / f"{name}.json")
        self._fill_presets()
        return path

    def _ask_preset_name(self) -> None:
        name, ok = QInputDialog.getText(self, "Save as preset", "Name of the preset:")
        if ok:
            self.save_as_preset(name)

    def _ask_load(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Load a transfer function", "", "Transfer functions (*.json)")
        if path:
            self.apply_preset(("file", path))

    def _ask_save(self) -> None:
        tf = self.session.transfer_function
        if tf is None:
            return
        path, _ = QFileDialog.getSaveFileName(self, "Save the transfer function", f"{tf.name}.json", "JSON (*.json)")
        if path:
            try:
                tf.save(path)
            except (LvoxError, OSError) as e:
                self.report_error(str(e))

    # ----------------------------------------------------------------------------- the selected point

    def _selected_point(self):
        """(kind, index, hu, opacity, rgb) of the editor's selected point, or None."""
        tf, selected = self.session.transfer_function, self.editor.selected
        if tf is None or selected is None:
            return None
        kind, index = selected
        if kind == "opacity":
            hu, opacity = tf.opacity[index]
            return kind, index, hu, opacity, self.editor.color_at(hu)
        hu, *rgb = tf.color[index]
        return kind, index, hu, self.editor.opacity_at(hu), tuple(rgb)

    def set_point_hu(self, hu: float) -> None:
        """Moves the selected point (or colour stop) to ``hu``, kept between its neighbours; one undo step.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); panel = TransferFunctionPanel(s, print)
        >>> panel.editor.select("opacity", 2); panel.set_point_hu(350.0); s.transfer_function.opacity[2][0]
        350.0
        >>> panel.point_hu.value()
        350.0
        """
        point = self._selected_point()
        if point is None or abs(point[2] - hu) < 1e-9:
            return
        kind, index, _, opacity, _ = point
        if kind == "opacity":
            self.editor.move_opacity_point(index, hu, opacity)
        else:
            self.editor.move_color_stop(index, hu)

    def set_point_opacity(self, opacity: float) -> None:
        """Sets the selected opacity point's opacity; one undo step (a colour stop has none of its own).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); panel = TransferFunctionPanel(s, print)
        >>> panel.editor.select("opacity", 2); panel.set_point_opacity(0.25); s.transfer_function.opacity[2][1]
        0.25
        >>> s.undo(); s.transfer_function.opacity[2][1] == preset("bone").opacity[2][1]
        True
        """
        point = self._selected_point()
        if point is None or point[0] != "opacity" or abs(point[3] - opacity) < 1e-9:
            return
        self.editor.move_opacity_point(point[1], point[2], opacity)

    def set_point_color(self, rgb) -> None:
        """Colours the selected point: a colour stop directly, an opacity point through the gradient's
        stop at its HU (added if there is none); one undo step.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); panel = TransferFunctionPanel(s, print)
        >>> panel.editor.select("opacity", 2); panel.set_point_color((1.0, 0.0, 0.0))
        >>> panel.editor.color_at(s.transfer_function.opacity[2][0])
        (1.0, 0.0, 0.0)
        """
        point = self._selected_point()
        if point is None:
            return
        kind, index, hu, _, _ = point
        if kind == "color":
            self.editor.move_color_stop(index, hu, rgb)
        else:
            self.editor.set_color_at(hu, rgb)

    def _point_hu_entered(self, value: float) -> None:
        self.set_point_hu(value)

    def _point_opacity_entered(self, value: float) -> None:
        self.set_point_opacity(value)

    def _ask_point_color(self) -> None:
        point = self._selected_point()
        if point is None:
            return
        chosen = QColorDialog.getColor(QColor.fromRgbF(*point[4]), self, "Colour of the point")
        if chosen.isValid():
            self.set_point_color((chosen.redF(), chosen.greenF(), chosen.blueF()))

    def _sync_point(self) -> None:
        """The numeric entry shows the selected point as the model has it now (after undo, a preset...)."""
        point = self._selected_point()
        for box in (self.point_hu, self.point_opacity):
            box.blockSignals(True)
        if point is None:
            self.point_label.setText("Point")
            for w in (self.point_hu, self.point_opacity, self.point_color):
                w.setEnabled(False)
            self.point_color.setStyleSheet("")
        else:
            kind, index, hu, opacity, rgb = point
            self.point_label.setText(f"Point {index + 1}" if kind == "opacity" else f"Stop {index + 1}")
            self.point_hu.setEnabled(True)
            self.point_hu.setValue(hu)
            self.point_opacity.setEnabled(kind == "opacity")
            self.point_opacity.setValue(opacity)
            self.point_color.setEnabled(True)
            fill = QColor.fromRgbF(*rgb)
            text = "black" if fill.lightnessF() > 0.55 else "white"
            self.point_color.setStyleSheet(f"background-color: {fill.name()}; color: {text};")
        for box in (self.point_hu, self.point_opacity):
            box.blockSignals(False)

    # ----------------------------------------------------------------------------- sync

    def _density_changed(self, value: float) -> None:
        tf = self.session.transfer_function
        if tf is not None and abs(tf.density_scale - value) > 1e-12:
            self.session.set_transfer_function(TransferFunction(**{**tf.model_dump(), "density_scale": value}))

    def _sync(self) -> None:
        tf = self.session.transfer_function
        self.setEnabled(tf is not None)
        if tf is not None and abs(self.density.value() - tf.density_scale) > 1e-12:
            self.density.blockSignals(True)
            self.density.setValue(tf.density_scale)
            self.density.blockSignals(False)
        if tf is not None:
            index = self.presets.findText(tf.name)
            if index < 0:
                index = self.presets.findText(f"{tf.name} (mine)")
            self.presets.blockSignals(True)
            self.presets.setCurrentIndex(index)
            self.presets.blockSignals(False)
        self.undo_button.setEnabled(self.session.tf_history.can_undo)
        self.redo_button.setEnabled(self.session.tf_history.can_redo)
        self._sync_point()
