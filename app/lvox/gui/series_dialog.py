"""The series picker for DICOM folders that hold more than one series."""

from __future__ import annotations

from PySide6.QtWidgets import QDialog, QDialogButtonBox, QListWidget, QListWidgetItem, QVBoxLayout


class SeriesDialog(QDialog):
    """Lists the image series of a folder (from headers only); ``chosen_uid()`` is the selection.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> from lvox.io.dicom import SeriesInfo
    >>> series = [SeriesInfo("1.2", "head", "CT", 512, 512, 234, (), True),
    ...           SeriesInfo("1.3", "scout", "CT", 512, 512, 2, (), True)]
    >>> dlg = SeriesDialog(series); dlg.list.count()
    2
    """

    def __init__(self, series, parent=None) -> None:
        super().__init__(parent)
        self.setWindowTitle("Choose a DICOM series")
        self.list = QListWidget()
        for s in series:
            item = QListWidgetItem(f"{s.modality} {s.description or '(no description)'}: {s.columns}x{s.rows}, "
                                   f"{s.slices} slices  [{s.uid}]")
            item.setData(256, s.uid)
            self.list.addItem(item)
        self.list.setCurrentRow(0)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        self.list.itemDoubleClicked.connect(lambda _: self.accept())
        layout = QVBoxLayout(self)
        layout.addWidget(self.list)
        layout.addWidget(buttons)

    def chosen_uid(self) -> str | None:
        """The UID of the selected series (None when the list is empty).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.io.dicom import SeriesInfo
        >>> series = [SeriesInfo("1.2", "head", "CT", 512, 512, 234, (), True),
        ...           SeriesInfo("1.3", "scout", "CT", 512, 512, 2, (), True)]
        >>> dlg = SeriesDialog(series); dlg.list.setCurrentRow(1); dlg.chosen_uid()
        '1.3'
        """
        item = self.list.currentItem()
        return None if item is None else item.data(256)
