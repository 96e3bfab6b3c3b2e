"""The dialog for raw volumes, one file or a folder of slice files: dims, data type, byte order, header
offset, spacing and the HU offset, first guessed from the data (dims from the size and the file count,
byte order and signedness from how smoothly the values read), with a live preview of the middle
slice. It only asks: the window writes the sidecar once the volume has opened with these answers."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtGui import QPixmap
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDialog, QDialogButtonBox, QDoubleSpinBox, QFormLayout,
                               QHBoxLayout, QLabel, QSpinBox, QWidget)

from lvox.errors import LvoxError
from lvox.gui.qimage import to_qimage
from lvox.io.raw import candidate_dims, find_slices, read_sidecar
from lvox.io.raw_guess import guess_raw_layout, read_raw_slice, slice_planes

DTYPES = ("int16", "uint16", "uint8", "int8", "int32", "uint32", "float32", "float64")
# The preview's longest side in pixels.
PREVIEW_PIXELS = 256


def proposed_dims(path: str | os.PathLike, dtype: str, offset: int = 0) -> list[tuple[int, int, int]]:
    """Dims that fit a raw file's size, or a slice folder's slice size and file count, for ``dtype``
    after a header of ``offset`` bytes (in each slice file for a folder).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "v.raw"); _ = p.write_bytes(bytes(64 * 64 * 64 * 2))
    ...     proposed_dims(p, "int16")[0]
    (64, 64, 64)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     for z in range(5):
    ...         _ = pathlib.Path(d, f"{z + 1}").write_bytes(bytes(512 * 512 * 2))
    ...     proposed_dims(d, "int16")
    [(512, 512, 5), (1024, 256, 5), (256, 1024, 5)]
    """
    path = Path(path)
    itemsize = np.dtype(dtype).itemsize
    if path.is_dir():
        found = find_slices(path)
        values, rest = divmod(found.size - int(offset), itemsize)
        if rest or values < 1:
            return []
        return [(nx, ny, len(found.files)) for nx, ny in slice_planes(values)]
    size = path.stat().st_size - int(offset)
    return candidate_dims(size, itemsize) if size > 0 else []


# Slice files a folder must hold before "read all slices" starts ticked: two files of one pattern and
# size may be two scans (scan1.raw, scan2.raw), a stack of slices has more.
TICKED_SLICES = 3


def _folder_of_slices(path: Path):
    """The slice set of ``path``'s folder when ``path`` is one of two or more slices there, else None."""
    try:
        found = find_slices(path.parent)
    except (LvoxError, OSError):
        return None
    return found if len(found.files) > 1 and path in found.files else None


class RawDialog(QDialog):
    """Asks how to read a raw file or a folder of raw slices. ``options()`` gives the raw reader's
    keyword arguments and ``data_path`` what to read (a file given inside a slice folder becomes the
    folder when "read all slices" is ticked).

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
        self.given_path = Path(path)
        self.data_path = self.given_path
        self._setting = False  # True while the dialog itself writes the dims boxes
        self.dims_typed = False  # the user typed dims: a new data type keeps them while they fit
        self._slices_of: dict[Path, object] = {}  # the folder's slice set, listed once (not per keystroke)
        self.setWindowTitle(f"Read raw volume: {self.given_path.name}")
        self.dims = [QSpinBox() for _ in range(3)]
        for box in self.dims:
            box.setRange(1, 65536)
            box.valueChanged.connect(self._dims_edited)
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
        self.whole_folder = QCheckBox()
        self.whole_folder.hide()
        self.source_label = QLabel()
        self.source_label.setWordWrap(True)
        self.guess_label = QLabel()
        self.guess_label.setWordWrap(True)
        self.note = QLabel()
        self.note.setWordWrap(True)
        self.note.setStyleSheet("color: #b06000")
        self.preview = QLabel("(no preview)")
        self.preview.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.preview.setFixedSize(PREVIEW_PIXELS, PREVIEW_PIXELS)
        self.preview.setStyleSheet("background: black; color: #aaa")
        self.preview.setAccessibleName("middle slice preview")
        self.preview_range: tuple[float, float] | None = None
        form = QFormLayout()
        form.addRow("Data", self.source_label)
        form.addRow("", self.whole_folder)
        form.addRow("Guess", self.guess_label)
        form.addRow("Data type", self.dtype)
        form.addRow("Byte order", self.endian)
        form.addRow("Header bytes", self.offset)
        form.addRow("Proposed dims", self.proposals)
        form.addRow("Dims (x, y, z)", self._row(self.dims))
        form.addRow("", self.note)
        form.addRow("Spacing [mm]", self._row(self.spacing))
        form.addRow("HU offset", self.intercept)
        self.buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        self.buttons.accepted.connect(self.accept)
        self.buttons.rejected.connect(self.reject)
        form.addRow(self.buttons)
        row = QHBoxLayout(self)
        row.addLayout(form, 1)
        row.addWidget(self.preview, 0, Qt.AlignmentFlag.AlignTop)

        slices = _folder_of_slices(self.given_path) if self.given_path.is_file() else None
        self.in_slice_folder = slices is not None
        if slices is not None:
            self.whole_folder.setText(f"read all {len(slices.files)} slices of this folder "
                                      f"({slices.files[0].name} .. {slices.files[-1].name})")
            try:
                own_sidecar = read_sidecar(self.given_path) is not None
            except LvoxError:
                own_sidecar = False
            self.whole_folder.setChecked(not own_sidecar and len(slices.files) >= TICKED_SLICES)
            self.whole_folder.show()
            self.whole_folder.toggled.connect(self._source_changed)
        self.dtype.currentTextChanged.connect(self._type_changed)
        self.offset.valueChanged.connect(self._type_changed)
        self.endian.currentTextChanged.connect(self.update_preview)
        self.intercept.valueChanged.connect(self.update_preview)
        self.proposals.activated.connect(self._take_proposal)
        self._source_changed()

    @staticmethod
    def _row(widgets) -> QWidget:
        box = QWidget()
        row = QHBoxLayout(box)
        row.setContentsMargins(0, 0, 0, 0)
        for w in widgets:
            row.addWidget(w)
        return box

    @property
    def is_folder(self) -> bool:
        """Whether the dialog reads a folder of slice files.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as d:
        ...     for name in ("1", "2"):
        ...         _ = open(f"{d}/{name}", "wb").write(bytes(8))
        ...     RawDialog(d).is_folder
        True
        """
        return self.data_path.is_dir()

    # ----------------------------------------------------------------------------- the source

    def _source_changed(self, *_) -> None:
        """A new data path (the file, or its folder): its sidecar or a guess fills the form."""
        folder = self.in_slice_folder and self.whole_folder.isChecked()
        self.data_path = self.given_path.parent if folder else self.given_path
        try:
            side = read_sidecar(self.data_path) or {}
        except LvoxError as e:
            side = {}
            self.note.setText(f"the sidecar is not used: {e}")
        self.dims[2].setEnabled(not self.is_folder)  # a folder's file count is nz
        if self.is_folder:
            found = self.slices()
            skipped = f"; not slices: {', '.join(s.name for s in found.skipped[:6])}" if found.skipped else ""
            more = " …" if len(found.skipped) > 6 else ""
            self.source_label.setText(f"folder {self.data_path.name}: {len(found.files)} slice files of "
                                      f"{found.size:,} bytes{skipped}{more}")
        else:
            self.source_label.setText(f"{self.data_path.name}: {self.data_path.stat().st_size:,} bytes")
        self._setting = True
        self.offset.setValue(int(side.get("offset", self.offset.value())))
        try:
            guess = guess_raw_layout(self.data_path, self.offset.value())
        except (LvoxError, OSError) as e:
            guess = None
            self.guess_label.setText(f"no guess: {e}")
        if guess is not None:
            self.guess_label.setText(guess.why + (" (the sidecar's answers are shown)" if side else ""))
        self.dtype.setCurrentText(side.get("dtype", guess.dtype if guess else "int16"))
        self.endian.setCurrentText(side.get("endian", guess.endian if guess else "little"))
        for box, v in zip(self.spacing, side.get("spacing", [b.value() for b in self.spacing])):
            box.setValue(float(v))
        self.intercept.setValue(float(side.get("intercept", self.intercept.value())))
        self._setting = False
        self.dims_typed = False
        self._fill_proposals()
        if "dims" in side:
            dims = tuple(side["dims"])
            self._set_dims(dims if len(dims) == 3 else dims + (len(self.slices().files),))
        elif guess is not None and guess.dims is not None and self.dtype.currentText() == guess.dtype:
            self._set_dims(guess.dims)
        elif self.proposals.currentData():
            self._set_dims(self.proposals.currentData())
        self.update_preview()

    # ----------------------------------------------------------------------------- dims

    def _set_dims(self, dims) -> None:
        self._setting = True
        for box, v in zip(self.dims, dims):
            box.setValue(int(v))
        self._setting = False

    def _dims_edited(self, *_) -> None:
        if not self._setting:
            self.dims_typed = True
        self.update_preview()

    def _fill_proposals(self) -> None:
        self.proposals.clear()
        try:
            found = proposed_dims(self.data_path, self.dtype.currentText(), self.offset.value())
        except (LvoxError, OSError):
            found = []
        for d in found:
            self.proposals.addItem(" x ".join(map(str, d)), d)
        if not found:
            self.proposals.addItem("(no dims fit this size)", None)

    def slices(self):
        """The slice set of the folder read (listed once per folder), for a folder; else None.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as d:
        ...     for name in ("1", "2", "notes.txt"):
        ...         _ = open(f"{d}/{name}", "wb").write(bytes(8))
        ...     [f.name for f in RawDialog(d).slices().files]
        ['1', '2']
        """
        if not self.is_folder:
            return None
        if self.data_path not in self._slices_of:
            self._slices_of[self.data_path] = find_slices(self.data_path)
        return self._slices_of[self.data_path]

    def current_dims(self) -> tuple[int, int, int]:
        """The dims the boxes show.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import tempfile, pathlib
        >>> d = tempfile.TemporaryDirectory(); p = pathlib.Path(d.name, "v.raw")
        >>> _ = p.write_bytes(bytes(16 * 16 * 16 * 2)); RawDialog(p).current_dims()
        (16, 16, 16)
        >>> d.cleanup()
        """
        return tuple(b.value() for b in self.dims)

    def dims_fit(self, dims=None) -> bool:
        """Whether ``dims`` (default the boxes') fit the data's size for the chosen type and header.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import tempfile, pathlib
        >>> d = tempfile.TemporaryDirectory(); p = pathlib.Path(d.name, "v.raw")
        >>> _ = p.write_bytes(bytes(16 * 16 * 16 * 2)); dlg = RawDialog(p)
        >>> dlg.dims_fit(), dlg.dims_fit((16, 16, 15))
        (True, False)
        >>> d.cleanup()
        """
        nx, ny, nz = dims or self.current_dims()
        itemsize = np.dtype(self.dtype.currentText()).itemsize
        try:
            if self.is_folder:
                found = self.slices()
                return found.size == self.offset.value() + nx * ny * itemsize and nz == len(found.files)
            return self.data_path.stat().st_size == self.offset.value() + nx * ny * nz * itemsize
        except (LvoxError, OSError):
            return False

    def _type_changed(self, *_) -> None:
        """A new data type or header: new proposals; typed dims stay while they still fit."""
        if self._setting:
            return
        self._fill_proposals()
        if self.dims_typed and self.dims_fit():
            self.note.setText("")
        else:
            typed, was_typed = " x ".join(map(str, self.current_dims())), self.dims_typed
            self._take_proposal()
            if was_typed:
                self.note.setText(f"the dims typed ({typed}) do not fit {self.dtype.currentText()} with a "
                                  f"{self.offset.value()}-byte header: the first proposal is shown")
        self.update_preview()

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
        self._fill_proposals()
        self._take_proposal()

    def _take_proposal(self, *_) -> None:
        d = self.proposals.currentData()
        if d:
            self._set_dims(d)
            self.dims_typed = False
            self.note.setText("")
        self.update_preview()

    # ----------------------------------------------------------------------------- preview

    def update_preview(self, *_) -> None:
        """Redraws the middle slice as the form reads it (windowed to its 1st..99th percentile), or
        says why it cannot; Ok is enabled only when the dims fit.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np, tempfile, pathlib
        >>> d = tempfile.TemporaryDirectory(); p = pathlib.Path(d.name, "v.raw")
        >>> _ = p.write_bytes(np.arange(16 ** 3, dtype="<i2").tobytes()); dlg = RawDialog(p)
        >>> dlg.preview_range
        (2050.55, 2300.45)
        >>> d.cleanup()
        """
        if self._setting or not hasattr(self, "buttons"):
            return
        fits = self.dims_fit()
        self.buttons.button(QDialogButtonBox.StandardButton.Ok).setEnabled(fits)
        plane = None
        if fits:
            try:
                slices = self.slices()
                plane = read_raw_slice(self.data_path, self.current_dims(), self.dtype.currentText(),
                                       self.endian.currentText(), self.offset.value(),
                                       files=slices.files if slices else None)
            except (LvoxError, OSError, ValueError):
                plane = None
        if plane is None:
            self.preview_range = None
            self.preview.setPixmap(QPixmap())
            self.preview.setText("the dims do not fit\nthe data's size" if not fits else "(no preview)")
            return
        plane = plane + self.intercept.value()
        finite = plane[np.isfinite(plane)]
        lo, hi = (float(np.percentile(finite, 1)), float(np.percentile(finite, 99))) if finite.size else (0.0, 1.0)
        self.preview_range = (round(lo, 3), round(hi, 3))
        gray = np.clip((plane - lo) / max(hi - lo, 1e-12), 0, 1) * 255
        image = to_qimage(np.nan_to_num(gray).astype(np.uint8)[::-1])  # y up, as the axial view shows it
        self.preview.setPixmap(QPixmap.fromImage(image).scaled(
            PREVIEW_PIXELS, PREVIEW_PIXELS, Qt.AspectRatioMode.KeepAspectRatio,
            Qt.TransformationMode.SmoothTransformation))

    # ----------------------------------------------------------------------------- answer

    def options(self) -> dict:
        """The raw reader's keyword arguments for what the dialog shows (for a folder, nz is its count).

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
        opts = {"dims": self.current_dims(), "dtype": self.dtype.currentText(),
                "endian": self.endian.currentText(), "offset": self.offset.value(),
                "spacing": tuple(b.value() for b in self.spacing)}
        if self.intercept.value() != 0.0:
            opts["intercept"] = self.intercept.value()
        return opts
