"""The dialog for raw volumes: dims, data type, endianness, header offset, spacing and the HU offset,
with dims proposed from the file's size; what is chosen is remembered in the raw file's sidecar."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PySide6.QtWidgets import (QComboBox, QDialog, QDialogButtonBox, QDoubleSpinBox, QFormLayout, QHBoxLayout,
                               QLabel, QSpinBox, QWidget)

from lvox.io.raw import candidate_dims, read_sidecar, save_sidecar

DTYPES = ("int16", "uint16", "uint8", "int8", "int32", "uint32", "float32", "float64")


def proposed_dims(path: str | os.PathLike, dtype: str, offset: int = 0) -> list[tuple[int, int, int]]:
    """Dims that fit the file's size for ``dtype`` after a header of ``offset`` bytes.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "v.raw"); _ = p.write_bytes(bytes(64 * 64 * 64 * 2))
    ...     proposed_dims(p, "int16")[0]
    (64, 64, 64)
    """
    size = Path(path).stat().st_size - int(offset)
    return candidate_dims(size, np.dtype(dtype).itemsize) if size > 0 else []


class RawDialog(QDialog):
    """Asks how to read a raw file. ``options()`` gives the keyword arguments of the raw reader.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> import tempfile, pathlib
    >>> d = tempfile.TemporaryDirectory(); p = pathlib.Path(d.name, "v.raw")
    >>> _ = p.write_bytes(bytes(32 * 32 * 32 * 2))
    >>> dlg = RawDialog(p); dlg.proposals.itemData(0)
    (32, 32, 32)
    >>> d.cleanup()
    """

    def __init__(self, path: str | os.PathLike, parent=None) -> None:
        super().__init__(parent)
        self.path = Path(path)
        self.setWindowTitle(f"Read raw volume: {self.path.name}")
        side = read_sidecar(self.path) or {}
        self.dims = [QSpinBox() for _ in range(3)]
        for box in self.dims:
            box.setRange(1, 65536)
        self.dtype = QComboBox()
        self.dtype.addItems(list(DTYPES))
        self.endian = QComboBox()
        self.endian.addItems(["little", "big"])
        self.offset = QSpinBox()
        self.offset.setRange(0, 2**31 - 1)
        self.spacing = [QDoubleSpinBox() for _ in range(3)]
        for box in self.spacing:
            box.setRange(1e-4, 1e4)
            box.setDecimals(4)
            box.setValue(1.0)
        self.intercept = QDoubleSpinBox()
        self.intercept.setRange(-1e6, 1e6)
        self.intercept.setToolTip("added to every value to give HU (e.g. -1024 for unsigned CT data)")
        self.proposals = QComboBox()
        self.proposals.setAccessibleName("proposed dims")
        self.size_label = QLabel(f"{self.path.stat().st_size:,} bytes")
        form = QFormLayout(self)
        form.addRow("File", self.size_label)
        form.addRow("Data type", self.dtype)
        form.addRow("Byte order", self.endian)
        form.addRow("Header bytes", self.offset)
        form.addRow("Proposed dims", self.proposals)
        form.addRow("Dims (x, y, z)", self._row(self.dims))
        form.addRow("Spacing [mm]", self._row(self.spacing))
        form.addRow("HU offset", self.intercept)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        buttons.accepted.connect(self._accept)
        buttons.rejected.connect(self.reject)
        form.addRow(buttons)
        self.dtype.setCurrentText(side.get("dtype", "int16"))
        self.endian.setCurrentText(side.get("endian", "little"))
        self.offset.setValue(int(side.get("offset", 0)))
        for box, v in zip(self.spacing, side.get("spacing", [1.0, 1.0, 1.0])):
            box.setValue(float(v))
        self.intercept.setValue(float(side.get("intercept", 0.0)))
        self.dtype.currentTextChanged.connect(self.propose)
        self.offset.valueChanged.connect(self.propose)
        self.proposals.activated.connect(self._take_proposal)
        self.propose()
        if "dims" in side:
            for box, v in zip(self.dims, list(side["dims"]) + [1]):
                box.setValue(int(v))

    @staticmethod
    def _row(widgets) -> QWidget:
        box = QWidget()
        row = QHBoxLayout(box)
        row.setContentsMargins(0, 0, 0, 0)
        for w in widgets:
            row.addWidget(w)
        return box

    def propose(self, *_) -> None:
        """Refills the proposals for the chosen data type and header, and takes the first.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import tempfile, pathlib
        >>> d = tempfile.TemporaryDirectory(); p = pathlib.Path(d.name, "v.raw")
        >>> _ = p.write_bytes(bytes(32 * 32 * 32 * 2))
        >>> dlg = RawDialog(p); dlg.dtype.setCurrentText("uint8"); dlg.proposals.itemData(0)
        (64, 64, 16)
        >>> d.cleanup()
        """
        self.proposals.clear()
        found = proposed_dims(self.path, self.dtype.currentText(), self.offset.value())
        for d in found:
            self.proposals.addItem(" x ".join(map(str, d)), d)
        if not found:
            self.proposals.addItem("(no dims fit this size)", None)
        self._take_proposal()

    def _take_proposal(self, *_) -> None:
        d = self.proposals.currentData()
        if d:
            for box, v in zip(self.dims, d):
                box.setValue(int(v))

    def options(self) -> dict:
        """The raw reader's keyword arguments for what the dialog shows.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import tempfile, pathlib
        >>> d = tempfile.TemporaryDirectory(); p = pathlib.Path(d.name, "v.raw")
        >>> _ = p.write_bytes(bytes(32 * 32 * 32 * 2))
        >>> dlg = RawDialog(p); dlg.options()["dims"]
        (32, 32, 32)
        >>> d.cleanup()
        """
        opts = {"dims": tuple(b.value() for b in self.dims), "dtype": self.dtype.currentText(),
                "endian": self.endian.currentText(), "offset": self.offset.value(),
                "spacing": tuple(b.value() for b in self.spacing)}
        if self.intercept.value() != 0.0:
            opts["intercept"] = self.intercept.value()
        return opts

    def _accept(self) -> None:
        save_sidecar(self.path, **self.options())
        self.accept()
