"""The integrator's settings as a form built from the registry's specs: a spin box with the setting's
range for numbers, a combo box of its choices for words, a check box for switches, each with its doc
as the tooltip. What the user changes away from the quality preset's value becomes an override."""

from __future__ import annotations

import math
from typing import Any

from PySide6.QtCore import Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDoubleSpinBox, QFormLayout, QLabel, QPushButton, QScrollArea,
                               QSpinBox, QVBoxLayout, QWidget)

from lvox.integrators import format_range, integrator_settings

#: Settings with their own control in the render panel (the denoise box), left out of the form.
OWN_CONTROLS = ("denoise", "denoise_guides")
#: Decimals a float spin box shows; values closer than half of its last digit are equal.
_DECIMALS = 5
_BIG = 1e9  # an open-ended range's end, as a spin box needs one


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return abs(float(a) - float(b)) < 0.5 * 10 ** -_DECIMALS
    return a == b


class SettingsForm(QWidget):
    """One row per setting of an integrator; ``edited(overrides)`` fires when the user changes one.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> form = SettingsForm()
    >>> form.show_settings("mc", {"spp": 8, "max_depth": 2}, {})
    >>> form.value("spp"), form.value("max_depth"), form.value("rr_depth")
    (8, 2, 3)
    >>> form.editor("max_depth").minimum(), form.editor("max_depth").maximum()
    (-1, 1024)
    >>> seen = []; _ = form.edited.connect(seen.append)
    >>> form.set_value("rr_depth", 5); seen
    [{'rr_depth': 5}]
    """

    edited = Signal(dict)

    def __init__(self, parent=None) -> None:
        super().__init__(parent)
        self._integrator: str | None = None
        self._preset: dict[str, Any] = {}
        self._editors: dict[str, QWidget] = {}
        self._specs: dict[str, dict] = {}
        self._rows = QWidget()
        self._form = QFormLayout(self._rows)
        scroll = QScrollArea()
        scroll.setWidgetResizable(True)
        scroll.setWidget(self._rows)
        scroll.setMinimumHeight(160)
        self.reset_button = QPushButton("Reset to the quality preset")
        self.reset_button.clicked.connect(self.reset)
        self.changed_label = QLabel()
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(scroll, 1)
        layout.addWidget(self.changed_label)
        layout.addWidget(self.reset_button)

    # ----------------------------------------------------------------------------- building

    def show_settings(self, integrator: str, preset: dict[str, Any], overrides: dict[str, Any]) -> None:
        """Shows ``integrator``'s settings: each at the override, else the preset's value, else its default.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> form = SettingsForm(); form.show_settings("direct", {"spp": 2}, {"light_samples": 4})
        >>> form.value("spp"), form.value("light_samples"), form.overrides()
        (2, 4, {'light_samples': 4})
        """
        if integrator != self._integrator:
            self._build(integrator)
        self._preset = {k: preset.get(k, spec["default"]) for k, spec in self._specs.items()}
        for key, editor in self._editors.items():
            value = overrides.get(key, self._preset[key])
            editor.blockSignals(True)
            self._put(editor, value)
            editor.blockSignals(False)
            self._mark(key)
        self._show_changed()

    def reset(self) -> None:
        """Puts every setting back at the quality preset's value (emits ``edited`` with no overrides).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> form = SettingsForm(); form.show_settings("mc", {}, {"spp": 4}); form.reset(); form.value("spp")
        64
        """
        self.show_settings(self._integrator, self._preset, {})
        self.edited.emit({})

    def _build(self, integrator: str) -> None:
        while self._form.rowCount():
            self._form.removeRow(0)
        self._integrator = integrator
        self._specs = {k: s for k, s in integrator_settings(integrator).items() if k not in OWN_CONTROLS}
        self._editors = {}
        for key, spec in self._specs.items():
            editor = self._make_editor(key, spec)
            allowed = format_range(spec)
            editor.setToolTip(f"{spec['doc']}\n{spec['type']}, default {spec['default']}" +
                              (f", allowed {allowed}" if allowed else ""))
            editor.setObjectName(f"setting-{key}")
            label = QLabel(key)
            label.setToolTip(editor.toolTip())
            self._form.addRow(label, editor)
            self._editors[key] = editor

    def _make_editor(self, key: str, spec: dict) -> QWidget:
        if spec["choices"]:
            box = QComboBox()
            box.addItems(spec["choices"])
            box.currentTextChanged.connect(lambda *_: self._user_edit(key))
            return box
        if spec["type"] == "bool":
            box = QCheckBox()
            box.toggled.connect(lambda *_: self._user_edit(key))
            return box
        lo, hi = spec["range"] or (-_BIG, _BIG)
        lo_open, hi_open = spec.get("range_open") or (False, False)
        if spec["type"] == "int":
            box = QSpinBox()
            box.setRange(int(max(lo + lo_open, -2**31)), int(min(hi - hi_open, 2**31 - 1)))
        else:
            box = QDoubleSpinBox()
            box.setDecimals(_DECIMALS)
            step = 10 ** -_DECIMALS
            box.setRange(max(lo, -_BIG) + (step if lo_open else 0.0), min(hi, _BIG) - (step if hi_open else 0.0))
            default = abs(float(spec["default"]))
            box.setSingleStep(10 ** math.floor(math.log10(default)) if default > 0 else 0.1)
        box.setKeyboardTracking(False)  # one edit when typing ends, not one per key
        box.valueChanged.connect(lambda *_: self._user_edit(key))
        return box

    # ----------------------------------------------------------------------------- values

    def editor(self, key: str) -> QWidget:
        """The widget that edits setting ``key``; its tooltip is the setting's doc and allowed values.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> form = SettingsForm(); form.show_settings("direct", {"spp": 2}, {"light_samples": 4})
        >>> form.editor("shadow_estimator").toolTip().splitlines()[-1]
        'str, default march, allowed march | ratio'
        """
        return self._editors[key]

    def value(self, key: str) -> Any:
        """The value the form shows for setting ``key``.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> form = SettingsForm(); form.show_settings("direct", {"spp": 2}, {"light_samples": 4})
        >>> form.value("shadow_estimator")
        'march'
        """
        editor = self._editors[key]
        if isinstance(editor, QComboBox):
            return editor.currentText()
        if isinstance(editor, QCheckBox):
            return editor.isChecked()
        return editor.value()

    def set_value(self, key: str, value: Any) -> None:
        """Sets a setting as the user would (emits ``edited``).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> form = SettingsForm(); form.show_settings("direct", {"spp": 2}, {"light_samples": 4})
        >>> form.set_value("spp", 8); form.overrides()
        {'spp': 8, 'light_samples': 4}
        """
        self._put(self._editors[key], value)

    def overrides(self) -> dict[str, Any]:
        """The settings the form shows away from the quality preset's values.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> form = SettingsForm(); form.show_settings("direct", {"spp": 2}, {"light_samples": 4})
        >>> form.set_value("light_samples", 1); form.overrides()
        {}
        """
        return {k: self.value(k) for k in self._editors if not _same(self.value(k), self._preset[k])}

    @staticmethod
    def _put(editor: QWidget, value: Any) -> None:
        if isinstance(editor, QComboBox):
            editor.setCurrentText(str(value))
        elif isinstance(editor, QCheckBox):
            editor.setChecked(bool(value))
        else:
            editor.setValue(value)

    def _user_edit(self, key: str) -> None:
        self._mark(key)
        self._show_changed()
        self.edited.emit(self.overrides())

    def _mark(self, key: str) -> None:
        # Bold names mark the settings changed from the preset.
        label = self._form.labelForField(self._editors[key])
        if label is not None:
            font = label.font()
            font.setBold(not _same(self.value(key), self._preset[key]))
            label.setFont(font)

    def _show_changed(self) -> None:
        changed = self.overrides()
        self.changed_label.setText(f"changed from the preset: {', '.join(changed)}" if changed else
                                   "all settings at the quality preset's values")
        self.reset_button.setEnabled(bool(changed))
