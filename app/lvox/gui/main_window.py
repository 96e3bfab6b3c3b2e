"""The main window: slices and 3D preview in a 2x2 grid, the transfer-function dock, the render and
compare tabs, menus, drag and drop, recent files, an error banner and the minute-by-minute autosave."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt, QTimer
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import (QComboBox, QDockWidget, QFileDialog, QGridLayout, QHBoxLayout, QLabel, QMainWindow,
                               QPushButton, QSizePolicy, QTabWidget, QToolBar, QVBoxLayout, QWidget)

from lvox.errors import LvoxError
from lvox.gui.compare_view import CompareView
from lvox.gui.render_panel import RenderPanel
from lvox.gui.slice_view import SliceView
from lvox.gui.tf_panel import TransferFunctionPanel
from lvox.model.session import Session
from lvox.model.slices import VIEWS, SliceGeometry
from lvox.model.user_files import add_recent, recent_files
from lvox.io.raw import MAYBE_RAW_EXTENSIONS, RAW_EXTENSIONS
from lvox.model.windowing import WINDOW_PRESETS

AUTOSAVE_MS = 60_000
#: The views File > Export view saves as PNG screenshots.
EXPORTABLE_VIEWS = ("axial", "coronal", "sagittal", "3D view", "render", "compare", "window")
# What the window/level preset box says when the window is none of the presets (after a drag).
CUSTOM_WINDOW = "custom"
# Keys of the options of a load that are the window's, not the reader's.
_DATA_PATH, _REMEMBER = "_data_path", "_remember_raw"


class MainWindow(QMainWindow):
    """The lvox app's window over one :class:`~lvox.model.session.Session`.

    ``choose_series`` and ``ask_raw`` are the dialogs used when a folder holds several DICOM series
    or a raw file or slice folder has no sidecar; tests replace them with functions that answer at
    once. ``ask_raw(path)`` answers None (cancelled), the raw reader's options, or (the path to read,
    options) when the user chose to read the whole folder of a slice file.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> w = MainWindow(preview_3d=False)
    >>> [w.tabs.tabText(i) for i in range(w.tabs.count())]
    ['Views', 'Render', 'Compare']
    """

    def __init__(self, session: Session | None = None, *, preview_3d: bool = True) -> None:
        super().__init__()
        self.session = session or Session()
        self.setWindowTitle("lvox")
        self.setObjectName("lvox-main")
        self.resize(1400, 900)
        self.setAcceptDrops(True)
        self.choose_series = self._dialog_series
        self.ask_raw = self._dialog_raw
        self.last_error = ""

        # Error banner (non-modal: the window stays usable).
        self.banner = QLabel()
        self.banner.setStyleSheet("background:#7a1f1f; color:white; padding:4px")
        self.banner.setWordWrap(True)
        self.banner.hide()
        dismiss = QPushButton("×")
        dismiss.setFixedWidth(24)
        dismiss.clicked.connect(self._dismiss_banner)
        # What the banner offers to do about its error (e.g. load a series without its broken slice).
        self.banner_action = QPushButton()
        self.banner_action.hide()
        self.banner_action.clicked.connect(self._banner_action_clicked)
        self._banner_offer = None
        self._banner_row = QWidget()
        banner_row = QHBoxLayout(self._banner_row)
        banner_row.setContentsMargins(0, 0, 0, 0)
        banner_row.addWidget(self.banner, 1)
        banner_row.addWidget(self.banner_action)
        banner_row.addWidget(dismiss)
        self._banner_row.hide()
        # The notice: what an open left out (files that are not slices of the series), in blue, not an error.
        self.notice = QLabel()
        self.notice.setStyleSheet("background:#1f4a7a; color:white; padding:4px")
        self.notice.setWordWrap(True)
        self.notice.setAccessibleName("notice")
        self.notice.hide()

        # The views: three slices and the 3D preview.
        self.slice_views = {v: SliceView(self.session, v) for v in VIEWS}
        grid_box = QWidget()
        grid = QGridLayout(grid_box)
        grid.setContentsMargins(0, 0, 0, 0)
        grid.setSpacing(2)
        for (r, c), v in zip(((0, 0), (0, 1), (1, 0)), VIEWS):
            grid.addWidget(self.slice_views[v], r, c)
            self.slice_views[v].cursor_moved.connect(self.set_cursor)
            self.slice_views[v].hovered.connect(lambda text: self.statusBar().showMessage(text))
        for r in (0, 1):
            grid.setRowStretch(r, 1)
            grid.setColumnStretch(r, 1)
        self.preview = None
        self.render_panel = RenderPanel(self.session, self.report_error)
        if preview_3d:
            from lvox.gui.preview_panel import PreviewPanel

            self.preview = PreviewPanel(self.session, self.report_error, busy=lambda: self.render_panel.running)
            self.render_panel.stopped.connect(self.preview.render_stopped)
            grid.addWidget(self.preview, 1, 1)
        # The grid's columns keep their widths when a text under the 3D view grows (the point cloud's
        # counts, a gather's summary): those labels wrap instead of asking for more width.
        if self.preview is not None:
            for label in (self.preview.cloud_info, self.preview.note):
                label.setWordWrap(True)
                label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)
                # Three lines kept for it, never more: the rows do not jump either.
                label.setFixedHeight(3 * label.fontMetrics().lineSpacing() + 2)
        self.compare = CompareView()
        compare_box = QWidget()
        cb = QVBoxLayout(compare_box)
        cb.addWidget(self.compare.use_buttons(self.render_panel))
        cb.addWidget(self.compare, 1)
        self.tabs = QTabWidget()
        self.tabs.addTab(grid_box, "Views")
        self.tabs.addTab(self.render_panel, "Render")
        self.tabs.addTab(compare_box, "Compare")
        central = QWidget()
        col = QVBoxLayout(central)
        col.setContentsMargins(2, 2, 2, 2)
        col.addWidget(self._banner_row)
        col.addWidget(self.notice)
        col.addWidget(self.tabs, 1)
        self.setCentralWidget(central)
        if self.preview is not None:
            self.render_panel.view.pixel_clicked.connect(self._pixel_clicked)

        self.tf_panel = TransferFunctionPanel(self.session, self.report_error)
        dock = QDockWidget("Transfer function", self)
        dock.setWidget(self.tf_panel)
        self.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, dock)

        self._menus()
        self.session.volume_changed.connect(self._volume_changed)
        self.session.window_changed.connect(self._window_changed)
        self.render_panel.scene_saved.connect(self._scene_saved)
        self.session.error.connect(self.report_error)
        self.loading = None  # a LoadTask reading a file on its thread
        self._load_timer = QTimer(self)
        self._load_timer.setInterval(30)
        self._load_timer.timeout.connect(self._poll_loading)
        self.autosave_timer = QTimer(self)
        self.autosave_timer.setInterval(AUTOSAVE_MS)
        self.autosave_timer.timeout.connect(self.session.autosave)
        self.autosave_timer.start()
        self.statusBar().showMessage("Open a DICOM folder, a volume, a mesh or a scene (or drop one here).")

    # ----------------------------------------------------------------------------- menus

    def _menus(self) -> None:
        file_menu = self.menuBar().addMenu("&File")
        for text, shortcut, slot in (("&Open…", QKeySequence.StandardKey.Open, self._ask_open_file),
                                     ("Open &DICOM folder…", QKeySequence("Ctrl+Shift+O"), self._ask_open_folder),
                                     ("Open r&aw volume…", None, self._ask_open_raw),
                                     ("Open raw s&lice folder…", None, self._ask_open_raw_folder),
                                     ("Add &mesh…", None, self._ask_add_mesh),
                                     ("&Save scene…", QKeySequence.StandardKey.Save, self.render_panel._ask_save_scene),
                                     ("Save &image…", None, self.render_panel._ask_save_image)):
            action = QAction(text, self)
            if shortcut is not None:
                action.setShortcut(shortcut)
            action.triggered.connect(slot)
            file_menu.addAction(action)
        self.export_menu = file_menu.addMenu("&Export view")
        for name in EXPORTABLE_VIEWS:
            action = QAction(f"{name}…", self)
            if name == "window":
                action.setShortcut(QKeySequence("Ctrl+E"))
            action.triggered.connect(lambda _=False, n=name: self._ask_export_view(n))
            self.export_menu.addAction(action)
        recover = QAction("Open the &recovery file (autosaved)", self)
        recover.triggered.connect(self.open_recovery)
        file_menu.addAction(recover)
        self.recent_menu = file_menu.addMenu("&Recent")
        self._fill_recent()
        quit_action = QAction("&Quit", self)
        quit_action.setShortcut(QKeySequence.StandardKey.Quit)
        quit_action.triggered.connect(self.close)
        file_menu.addAction(quit_action)
        edit = self.menuBar().addMenu("&Edit")
        for text, shortcut, slot in (("&Undo", QKeySequence.StandardKey.Undo, self.session.undo),
                                     ("&Redo", QKeySequence.StandardKey.Redo, self.session.redo)):
            action = QAction(text, self)
            action.setShortcut(shortcut)
            action.triggered.connect(slot)
            edit.addAction(action)
        render_menu = self.menuBar().addMenu("&Render")
        for text, shortcut, slot in (("&Render", "Ctrl+R", self.render_panel.start),
                                     ("&Cancel render", "Ctrl+.", self.render_panel.cancel)):
            action = QAction(text, self)
            action.setShortcut(QKeySequence(shortcut))
            action.triggered.connect(slot)
            render_menu.addAction(action)
        from lvox.gui.clip_panel import ClipMenu

        self.clip_menu = ClipMenu(self.session, self.report_error, self)  # the volume's crop box and clip planes
        self.menuBar().addMenu(self.clip_menu)
        help_menu = self.menuBar().addMenu("&Help")
        keys = QAction("&Keyboard and mouse…", self)
        keys.setShortcut(QKeySequence("F1"))
        keys.triggered.connect(self._show_keys)
        help_menu.addAction(keys)
        bar = QToolBar("Window/level")
        bar.addWidget(QLabel(" Window/level "))
        self.window_presets = QComboBox()
        self.window_presets.addItems([*WINDOW_PRESETS, CUSTOM_WINDOW])
        self.window_presets.setCurrentText("soft tissue")
        self.window_presets.activated.connect(self._window_preset_chosen)
        bar.addWidget(self.window_presets)
        self.auto_window_button = QPushButton("Auto")
        self.auto_window_button.setToolTip("window/level from the scan's histogram (the non-air voxels' 2nd..98th "
                                           "percentile; key A in a slice view)")
        self.auto_window_button.clicked.connect(self.auto_window)
        bar.addWidget(self.auto_window_button)
        self.addToolBar(bar)

    def auto_window(self) -> tuple[float, float] | None:
        """Sets window/level from the scan's histogram; returns it (None without a scan).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> MainWindow(preview_3d=False).auto_window() is None
        True
        """
        return self.slice_views["axial"].apply_auto_window()

    def keys_text(self) -> str:
        """What the keys and the mouse do, view by view (the Help menu shows it).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> "Page Up" in MainWindow(preview_3d=False).keys_text()
        True
        """
        from lvox.gui.slice_view import SLICE_VIEW_KEYS
        from lvox.gui.tf_editor import EDITOR_KEYS

        lines = ["Slice views"] + [f"  {k}: {what}" for k, what in SLICE_VIEW_KEYS]
        lines += ["", "Transfer-function editor"] + [f"  {k}: {what}" for k, what in EDITOR_KEYS]
        lines += ["", "3D view", "  Left drag: rotate; Shift + left drag or middle drag: pan; wheel: zoom",
                  "  Crop box (Volume menu): drag a face's green handle to move that face, the centre one to "
                  "move the box", "  Clip plane: drag the plane to move it, its arrow (to the kept side) to turn it",
                  "", "Menus"]

        def walk(menu, where):
            for action in menu.actions():
                name = action.text().replace("&", "")
                if action.menu() is not None:
                    walk(action.menu(), f"{where} > {name}")
                elif not action.shortcut().isEmpty():
                    lines.append(f"  {action.shortcut().toString()}: {where} > {name}")

        for top in self.menuBar().actions():
            if top.menu() is not None:
                walk(top.menu(), top.text().replace("&", ""))
        return "\n".join(lines)

    def _show_keys(self) -> None:
        from PySide6.QtWidgets import QMessageBox

        box = QMessageBox(QMessageBox.Icon.Information, "Keyboard and mouse", self.keys_text(),
                          QMessageBox.StandardButton.Close, self)
        box.setModal(False)
        box.show()

    def export_view(self, name: str, path: str | Path) -> Path:
        """Saves a screenshot of one view (see ``EXPORTABLE_VIEWS``) as a PNG, written atomically.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import tempfile, pathlib
        >>> w = MainWindow(preview_3d=False); d = tempfile.mkdtemp()
        >>> w.export_view("axial", pathlib.Path(d, "axial.png")).name
        'axial.png'
        >>> w.export_view("sky", pathlib.Path(d, "x.png"))
        Traceback (most recent call last):
        ...
        ValueError: no view 'sky'; views: axial, coronal, sagittal, 3D view, render, compare, window
        """
        widgets = {**self.slice_views, "3D view": self.preview, "render": self.render_panel.view,
                   "compare": self.compare, "window": self}
        if name not in EXPORTABLE_VIEWS or widgets.get(name) is None:
            raise ValueError(f"no view {name!r}; views: {', '.join(EXPORTABLE_VIEWS)}")
        path = Path(path)
        if path.suffix.lower() != ".png":
            path = path.with_name(path.name + ".png")
        if name == "3D view":  # an OpenGL widget: grab() would give a black or stale frame; VTK reads it back
            from lvox.gui.qimage import to_qimage

            image = to_qimage(self.preview.preview.screenshot())
        else:  # the 3D view's own pixels painted in (Qt's grab leaves its native window black)
            from lvox.gui.qimage import grab

            image = grab(widgets[name]).toImage()
        from lvox.atomic import atomic_destination

        with atomic_destination(path) as tmp:
            if not image.save(str(tmp), "PNG"):
                raise OSError(f"{path}: could not write the screenshot")
        return path

    def _ask_export_view(self, name: str) -> None:
        default = name.replace(" ", "_") + ".png"
        path, _ = QFileDialog.getSaveFileName(self, f"Export the {name}", default, "PNG images (*.png)")
        if path:
            try:
                saved = self.export_view(name, path)
            except (ValueError, OSError) as e:
                self.report_error(str(e))
                return
            self.statusBar().showMessage(f"saved {saved}", 8000)

    def _window_preset_chosen(self, _=None) -> None:
        name = self.window_presets.currentText()
        if name in WINDOW_PRESETS:
            self.session.set_window(*WINDOW_PRESETS[name])
        else:  # "custom" names what a drag made; choosing it keeps the window as it is
            self._window_changed()

    def _scene_saved(self, path: str) -> None:
        add_recent(path)
        self._fill_recent()
        self.setWindowTitle(f"lvox: {Path(path).name}")
        self.statusBar().showMessage(f"saved {path}", 8000)

    def _fill_recent(self) -> None:
        self.recent_menu.clear()
        for path in recent_files():
            action = QAction(path, self)
            action.triggered.connect(lambda _=False, p=path: self.open_path(p, wait=False))
            self.recent_menu.addAction(action)

    # ----------------------------------------------------------------------------- opening

    def report_error(self, message: str) -> None:
        """Shows an error in the banner (and the status bar); the session is left as it was.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> w = MainWindow(preview_3d=False); w.report_error("scan.nrrd: truncated"); w.last_error
        'scan.nrrd: truncated'
        """
        self.last_error = str(message)
        self.banner.setText(self.last_error)
        self.banner.show()
        self._banner_row.show()
        self.offer(None)
        self.statusBar().showMessage(self.last_error, 10_000)

    def offer(self, text: str | None, action=None) -> None:
        """Puts a button beside the banner's error that does ``action`` (None removes it).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> w = MainWindow(preview_3d=False); w.report_error("x.dcm: truncated")
        >>> w.offer("Load without x.dcm", lambda: None); w.banner_action.text()
        'Load without x.dcm'
        """
        self._banner_offer = action
        self.banner_action.setText(text or "")
        self.banner_action.setVisible(action is not None)

    def _banner_action_clicked(self) -> None:
        action = self._banner_offer
        self._dismiss_banner()
        if action is not None:
            action()

    def _dismiss_banner(self) -> None:
        self.offer(None)
        self.banner.hide()
        self._banner_row.hide()

    def _offer_without_broken_file(self, task) -> None:
        """After a DICOM folder failed on one broken file: offer to load the series without it."""
        folder, bad = Path(task.path), task.error_path
        if not folder.is_dir() or bad is None:
            return
        bad = Path(bad)
        try:
            name = bad.resolve().relative_to(folder.resolve()).as_posix()
        except ValueError:
            return  # the error names no file of this folder
        if not bad.is_file() or bad.suffix.lower() == ".json":
            return
        from lvox.io.load import detect

        try:
            if detect(folder).reader != "dicom":
                return
        except LvoxError:
            return
        options = dict(task.options)
        options["exclude"] = [*options.get("exclude", []), name]
        # A slice inside the series leaves a gap that the loader refuses (and says so): hence "try".
        self.offer(f"Try without {name}", lambda: self._open_with(folder, options, False))

    def open_path(self, path: str | Path, *, wait: bool = True) -> bool:
        """Opens a scene, DICOM folder, volume or mesh file; True on success (or, with ``wait=False``,
        once reading has started on a thread: the window stays responsive and ``loading`` holds the
        task until it is done).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> w = MainWindow(preview_3d=False); w.open_path("no/such/scan.nrrd")
        False
        >>> w.last_error
        'no/such/scan.nrrd: no such file or folder'
        """
        path = Path(path)
        try:
            options = self._options_for(path)
        except (LvoxError, OSError, ValueError) as e:
            self.report_error(str(e))
            return False
        if options is None:  # a dialog was cancelled
            return False
        return self._open_with(path, options, wait)

    def _open_with(self, path: Path, options: dict, wait: bool) -> bool:
        from lvox.model.load_task import LoadTask

        options = dict(options)
        path = options.pop(_DATA_PATH, path)
        remember = options.pop(_REMEMBER, False)
        task = LoadTask(path, **options)
        task.remember_raw = remember
        if wait:
            task.wait()
            return self._loaded(task)
        self.loading = task
        self.statusBar().showMessage(f"reading {path}…")
        self.setCursor(Qt.CursorShape.BusyCursor)
        self._load_timer.start()
        return True

    def _options_for(self, path: Path) -> dict | None:
        """The reader's options for ``path``, asking for a series or a raw layout when needed."""
        options: dict = {}
        if path.is_dir():
            from lvox.io.dicom import list_series

            try:
                series = [s for s in list_series(path) if s.is_image]
            except LvoxError:
                series = []
            if len(series) > 1:
                uid = self.choose_series(series)
                if uid is None:
                    return None
                options["series"] = uid
            elif not series and self._needs_raw_answers(path):
                return self._raw_answers(path)
        elif path.suffix.lower() in MAYBE_RAW_EXTENSIONS and self._needs_raw_answers(path):
            return self._raw_answers(path)
        return options

    @staticmethod
    def _needs_raw_answers(path: Path) -> bool:
        """A raw file or slice folder that no sidecar describes."""
        from lvox.io.load import detect
        from lvox.io.raw import read_sidecar

        if read_sidecar(path) is not None:
            return False
        if path.is_dir():
            return detect(path).reader == "raw_folder"
        return True

    def _raw_answers(self, path: Path) -> dict | None:
        """Asks the raw dialog; its answers go with the load and reach the sidecar only if it succeeds."""
        try:
            answer = self.ask_raw(path)
        except (LvoxError, OSError) as e:  # e.g. a "slice folder" that holds no slices
            self.report_error(str(e))
            return None
        if answer is None:
            return None
        data_path, options = answer if isinstance(answer, tuple) else (path, answer)
        return {**options, _DATA_PATH: Path(data_path), _REMEMBER: True}

    def _poll_loading(self) -> None:
        task = self.loading
        if task is None or task.status == "running":
            return
        self._load_timer.stop()
        self.loading = None
        self.unsetCursor()
        self._loaded(task)

    def _loaded(self, task) -> bool:
        path = Path(task.path)
        if task.status != "done":
            self.report_error(task.error)
            self._offer_without_broken_file(task)
            return False
        try:
            self.session.set_scene(task.scene, volume=task.volume)
        except (LvoxError, OSError, ValueError) as e:
            self.report_error(str(e))
            return False
        self._dismiss_banner()
        self._show_notice(path, task.volume)
        remembered = ""
        if getattr(task, "remember_raw", False):
            remembered = self._remember_raw(path, task.options)
        add_recent(path)
        self._fill_recent()
        self.setWindowTitle(f"lvox: {path.name}")
        self.statusBar().showMessage(f"opened {path} (read in {task.seconds:.1f} s){remembered}")
        return True

    def _show_notice(self, path: Path, volume) -> None:
        """Says which files an open skipped (not slices of the series, notes, other series)."""
        meta = getattr(volume, "metadata", None) or {}
        said = [m for m in [*meta.get("warnings", []), *meta.get("notes", [])]
                if m.startswith(("skipped", "left out"))]
        self.notice.setText(f"{path.name}: " + "; ".join(said) if said else "")
        self.notice.setToolTip("\n".join(said))
        self.notice.setVisible(bool(said))

    def _remember_raw(self, path: Path, options: dict) -> str:
        """Writes the sidecar of a raw volume that has just opened with the dialog's answers; returns
        what the status bar says of it."""
        from lvox.io.raw import SPEC_FIELDS, save_sidecar

        from lvox.io.raw import read_sidecar

        try:
            kept = read_sidecar(path) or {}  # fields the dialog does not show (origin, slope, ...) stay
            side = save_sidecar(path, **{**kept, **{k: v for k, v in options.items() if k in SPEC_FIELDS}})
        except (LvoxError, OSError) as e:
            self.report_error(f"opened, but the raw layout could not be remembered: {e}")
            return ""
        return f"; its layout is remembered in {side.name}"

    def open_recovery(self) -> bool:
        """Opens the session autosaved in the recovery file (the last minute before a crash).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import tempfile
        >>> from lvox.model.user_files import using_config_dir
        >>> with using_config_dir(tempfile.mkdtemp()):
        ...     w = MainWindow(preview_3d=False); print(w.open_recovery())
        False
        >>> w.last_error.endswith("no recovery file: nothing was autosaved yet")
        True
        """
        from lvox.model.user_files import recovery_path

        path = recovery_path()
        if not path.is_file():
            self.report_error(f"{path}: no recovery file: nothing was autosaved yet")
            return False
        return self.open_path(path)

    def _dialog_series(self, series):
        from lvox.gui.series_dialog import SeriesDialog

        dialog = SeriesDialog(series, self)
        return dialog.chosen_uid() if dialog.exec() else None

    def _dialog_raw(self, path):
        from lvox.gui.raw_dialog import RawDialog

        dialog = RawDialog(path, self)
        return (dialog.data_path, dialog.options()) if dialog.exec() else None

    def _ask_open_file(self) -> None:
        raw = " ".join(f"*{e}" for e in RAW_EXTENSIONS)
        path, _ = QFileDialog.getOpenFileName(self, "Open", "", "Scenes, volumes and meshes (*.json *.nrrd *.nhdr "
                                              f"*.nii *.nii.gz *.mha *.mhd *.vti *.vtk {raw} *.obj *.ply "
                                              "*.stl *.dcm);;All files (*)")
        if path:
            self.open_path(path, wait=False)

    def _ask_open_folder(self) -> None:
        path = QFileDialog.getExistingDirectory(self, "Open a DICOM folder")
        if path:
            self.open_path(path, wait=False)

    def _ask_open_raw(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open a raw volume", "", "All files (*)")
        if path:
            self.open_raw(path)

    def _ask_open_raw_folder(self) -> None:
        path = QFileDialog.getExistingDirectory(self, "Open a folder of raw slice files")
        if path:
            self.open_raw(path)

    def open_raw(self, path: str | Path, *, wait: bool = False) -> bool:
        """Opens any file, or a folder of slice files, as raw voxels through the raw dialog (which
        guesses dims, byte order and signedness from the data), whatever its name; the answers are
        remembered in the sidecar once the volume has opened.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> import numpy as np, tempfile, pathlib
        >>> from lvox.model.user_files import using_config_dir
        >>> d = tempfile.TemporaryDirectory(); p = pathlib.Path(d.name, "scan.data")
        >>> _ = p.write_bytes(np.zeros(8 ** 3, np.int16).tobytes())
        >>> w = MainWindow(preview_3d=False)
        >>> w.ask_raw = lambda path: {"dims": (8, 8, 8), "dtype": "int16"}
        >>> with using_config_dir(d.name):  # where this example's recent-files list goes
        ...     w.open_raw(p, wait=True), w.session.volume.dims
        (True, (8, 8, 8))
        >>> d.cleanup()
        """
        options = self._raw_answers(Path(path))
        if options is None:
            return False
        return self._open_with(Path(path), options, wait)

    def _ask_add_mesh(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Add a mesh", "", "Meshes (*.obj *.ply *.stl *.vtk *.vtp)")
        if path:
            try:
                self.session.add_mesh(path)
            except (LvoxError, OSError) as e:
                self.report_error(str(e))

    def dragEnterEvent(self, event) -> None:  # noqa: N802
        if event.mimeData().hasUrls():
            event.acceptProposedAction()

    def dropEvent(self, event) -> None:  # noqa: N802
        urls = [u.toLocalFile() for u in event.mimeData().urls() if u.isLocalFile()]
        if urls:
            self.open_path(urls[0], wait=False)

    # ----------------------------------------------------------------------------- views

    def _volume_changed(self) -> None:
        vol = self.session.volume
        geometry = SliceGeometry(vol.world_from_voxel, vol.hu.shape) if vol is not None else None
        for view in self.slice_views.values():
            view.set_geometry(geometry)
        if vol is not None:
            self.set_cursor(*(self.session.cursor or tuple(n // 2 for n in vol.dims)))

    def set_cursor(self, i: int, j: int, k: int) -> None:
        """Moves the linked crosshair of the three slice views to voxel (i, j, k) (the session keeps it).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> w = MainWindow(preview_3d=False); w.set_cursor(1, 2, 3); w.slice_views["axial"].cursor
        (1, 2, 3)
        """
        self.session.set_cursor((i, j, k))
        for view in self.slice_views.values():
            view.set_cursor((i, j, k))

    def _pixel_clicked(self, x: int, y: int) -> None:
        """A click on the render: the gather rays of that pixel in the 3D view (once a cloud is built)."""
        if self.preview.cloud is None:
            self.statusBar().showMessage("build the point cloud (3D view, 'Build point cloud') to see the gather "
                                         f"rays of pixel ({x}, {y})", 8000)
            return
        self.preview.show_gather(x, y)
        self.tabs.setCurrentIndex(0)

    def _window_changed(self) -> None:
        for view in self.slice_views.values():
            view.refresh()
        # The preset box names the preset the window is, or says it is one of the user's own.
        current = (self.session.window, self.session.level)
        name = next((n for n, wl in WINDOW_PRESETS.items() if tuple(map(float, wl)) == current), CUSTOM_WINDOW)
        self.window_presets.blockSignals(True)
        self.window_presets.setCurrentText(name)
        self.window_presets.blockSignals(False)

    def closeEvent(self, event) -> None:  # noqa: N802
        if self.render_panel.task is not None:
            self.render_panel.task.cancel()
            self.render_panel.task.wait(5)
        self.session.autosave()
        if self.preview is not None:
            self.preview.view.close()
        super().closeEvent(event)
