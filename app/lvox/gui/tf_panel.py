"""The transfer-function dock: the editor, presets (lvox's and the user's own), the density scale,
JSON save/load, "save as preset", undo and redo."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import (QComboBox, QDoubleSpinBox, QFileDialog, QHBoxLayout, QInputDialog, QLabel,
                               QPushButton, QVBoxLayout, QWidget)

from lvox.errors import LvoxError
from lvox.gui.tf_editor import TransferFunctionEditor
from lvox.model.user_files import user_preset_dir
from lvox.transfer import TransferFunction, preset, preset_names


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
        layout.addLayout(row2)
        self._fill_presets()
        self.presets.activated.connect(lambda _: self.apply_preset(self.presets.currentData()))
        self.density.valueChanged.connect(self._density_changed)
        self.undo_button.clicked.connect(session.undo)
        self.redo_button.clicked.connect(session.redo)
        save_preset.clicked.connect(self._ask_preset_name)
        load_json.clicked.connect(self._ask_load)
        save_json.clicked.connect(self._ask_save)
        session.tf_changed.connect(self._sync)
        session.history_changed.connect(self._sync)
        self._sync()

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
