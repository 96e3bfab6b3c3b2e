"""The render panel: integrator, quality preset and the settings behind it, resolution, denoise; Render
and Cancel; progress, ETA and the image as it refines (a coarse direct-light image first); the stats;
exposure; save image and save scene. Renders run on a thread (lvox.model.render_task), polled here."""

from __future__ import annotations

from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDoubleSpinBox, QFileDialog, QFormLayout, QHBoxLayout, QLabel,
                               QPlainTextEdit, QProgressBar, QPushButton, QSpinBox, QSplitter, QVBoxLayout, QWidget)

from lvox.errors import LvoxError
from lvox.gui.image_view import ImageView, display_bytes
from lvox.gui.settings_form import SettingsForm
from lvox.integrators import available_integrators, integrator_doc, MAX_FILM_SIZE
from lvox.model.render_settings import QUALITY, RenderSettings
from lvox.model.render_task import RenderTask
from lvox.model.session import LIGHTINGS, lighting_of


#: The lighting box's entry for a scene file's own lights.
CUSTOM_LIGHTING = "the scene's own"
LIGHTING_TIPS = ("a sun from the front and above: hard shadows",
                 "the built-in sky (a clear day, its sun in front and above): soft light, coloured shadows",
                 "a white overcast sky: light without direction",
                 "the lights the scene file came with")


class RenderPanel(QWidget):
    """Starts, shows, cancels and saves renders of the session. ``finished(task)`` fires when a render
    completes (the compare view listens); ``stopped(task)`` whenever one ends (done, cancelled or failed);
    ``scene_saved(path)`` after the session was saved as a scene file.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> from lvox.model.session import Session
    >>> errors = []; panel = RenderPanel(Session(), errors.append)
    >>> panel.integrator.currentText()
    'pcbex'
    """

    finished = Signal(object)
    stopped = Signal(object)
    scene_saved = Signal(str)

    def __init__(self, session, report_error, parent=None) -> None:
        super().__init__(parent)
        self.session, self.report_error = session, report_error
        self.task: RenderTask | None = None
        self.last_done: RenderTask | None = None
        self.shown_task: RenderTask | None = None  # whose image the view shows: what "Save image" saves
        self.integrator = QComboBox()
        for i, name in enumerate(available_integrators()):
            self.integrator.addItem(name)
            self.integrator.setItemData(i, integrator_doc(name), Qt.ItemDataRole.ToolTipRole)
        self.quality = QComboBox()
        self.quality.addItems(list(QUALITY))
        # The scene's light: the app's sun, the built-in sky, an overcast sky, or a scene file's own.
        self.lighting = QComboBox()
        self.lighting.addItems(list(LIGHTINGS) + [CUSTOM_LIGHTING])
        for i, tip in enumerate(LIGHTING_TIPS):
            self.lighting.setItemData(i, tip, Qt.ItemDataRole.ToolTipRole)
        self.width_box, self.height_box = QSpinBox(), QSpinBox()
        for box in (self.width_box, self.height_box):
            box.setRange(8, MAX_FILM_SIZE)
        self.settings_form = SettingsForm()
        from lvox import denoise

        self.denoise = QCheckBox("denoise (Intel Open Image Denoise)")
        if not denoise.available():
            self.denoise.setEnabled(False)
            self.denoise.setToolTip(f"needs the pyoidn package: {denoise.INSTALL_HINT}")
        self.behind = QLabel()
        self.behind.setWordWrap(True)
        self.exposure = QDoubleSpinBox()
        self.exposure.setRange(-10, 10)
        self.exposure.setSingleStep(0.25)
        self.exposure.setSuffix(" stops")
        self.render_button, self.cancel_button = QPushButton("Render"), QPushButton("Cancel")
        self.save_image_button, self.save_scene_button = QPushButton("Save image…"), QPushButton("Save scene…")
        # As wide as its longest text, so that a new text does not move its neighbour.
        widest = self.save_image_button.fontMetrics().horizontalAdvance("Save last finished image…") + 24
        self.save_image_button.setMinimumWidth(widest)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.status = QLabel("idle")
        self.status.setWordWrap(True)  # two lines kept for it: a longer text does not move what is below
        self.status.setMinimumHeight(2 * self.status.fontMetrics().lineSpacing() + 4)
        self.stats = QPlainTextEdit()
        self.stats.setReadOnly(True)
        self.view = ImageView("no render yet: press Render")
        form = QFormLayout()
        form.addRow("Integrator", self.integrator)
        form.addRow("Quality", self.quality)
        form.addRow("Lighting", self.lighting)
        size = QHBoxLayout()
        size.addWidget(self.width_box)
        size.addWidget(QLabel("x"))
        size.addWidget(self.height_box)
        form.addRow("Resolution", size)
        form.addRow("", self.denoise)
        form.addRow("Exposure", self.exposure)
        buttons = QHBoxLayout()
        for b in (self.render_button, self.cancel_button):
            buttons.addWidget(b)
        saves = QHBoxLayout()
        for b in (self.save_image_button, self.save_scene_button):
            saves.addWidget(b)
        left = QWidget()
        col = QVBoxLayout(left)
        # The buttons sit under rows of a fixed height: a quality or integrator whose settings form has
        # more rows, or a longer "behind the preset" text, never moves them (a click lands on them).
        col.addLayout(form)
        col.addLayout(buttons)
        col.addWidget(self.progress)
        col.addWidget(self.status)
        col.addLayout(saves)
        col.addWidget(self.behind)
        col.addWidget(self.settings_form, 2)
        col.addWidget(self.stats, 1)
        split = QSplitter()
        split.addWidget(left)
        split.addWidget(self.view)
        split.setStretchFactor(1, 3)
        layout = QVBoxLayout(self)
        layout.addWidget(split)
        self.timer = QTimer(self)
        self.timer.setInterval(50)
        self.timer.timeout.connect(self._poll)
        for w in (self.integrator, self.quality):
            w.currentTextChanged.connect(self._settings_edited)
        for w in (self.width_box, self.height_box):
            w.valueChanged.connect(self._settings_edited)
        self.settings_form.edited.connect(self._settings_edited)
        self.denoise.toggled.connect(self._settings_edited)
        self.exposure.valueChanged.connect(self._show_image)
        self.render_button.clicked.connect(self.start)
        self.cancel_button.clicked.connect(self.cancel)
        self.save_image_button.clicked.connect(self._ask_save_image)
        self.save_scene_button.clicked.connect(self._ask_save_scene)
        session.render_settings_changed.connect(self._sync)
        self.lighting.currentTextChanged.connect(self._lighting_chosen)
        session.scene_changed.connect(self._sync_lighting)
        self._sync()
        self._sync_lighting()
        self._update_buttons()

    # ----------------------------------------------------------------------------- settings

    def _sync(self) -> None:
        r = self.session.render
        for w, v in ((self.integrator, r.integrator), (self.quality, r.quality)):
            w.blockSignals(True)
            w.setCurrentText(v)
            w.blockSignals(False)
        for w, v in ((self.width_box, r.width), (self.height_box, r.height)):
            w.blockSignals(True)
            w.setValue(v)
            w.blockSignals(False)
        behind = QUALITY[r.quality].get(r.integrator, {})
        self.settings_form.show_settings(r.integrator, behind, r.overrides)
        self.denoise.blockSignals(True)
        self.denoise.setChecked(r.denoise)
        self.denoise.blockSignals(False)
        self.behind.setText("behind the preset: " + (", ".join(f"{k}={v}" for k, v in behind.items()) or "defaults"))

    def _sync_lighting(self) -> None:
        scene = self.session.scene
        name = lighting_of(scene) if scene is not None else "sun"
        custom = self.lighting.findText(CUSTOM_LIGHTING)
        # "the scene's own" is offered only where the scene file came with lights of its own.
        self.lighting.model().item(custom).setEnabled(self.session.own_lighting is not None)
        self.lighting.blockSignals(True)
        self.lighting.setCurrentText(CUSTOM_LIGHTING if name == "custom" else name)
        self.lighting.blockSignals(False)
        self.lighting.setEnabled(scene is not None)

    def _lighting_chosen(self, name: str) -> None:
        if self.session.scene is None:
            return
        try:
            self.session.set_lighting("custom" if name == CUSTOM_LIGHTING else name)
        except LvoxError as e:
            self.report_error(str(e))
            self._sync_lighting()

    def _settings_edited(self, *_) -> None:
        integrator_changed = self.integrator.currentText() != self.session.render.integrator
        # A new integrator starts from its quality preset: the old one's settings may not exist in it.
        overrides = {} if integrator_changed else self.settings_form.overrides()
        try:
            settings = RenderSettings(self.integrator.currentText(), self.quality.currentText(),
                                      self.width_box.value(), self.height_box.value(), overrides,
                                      self.denoise.isChecked())
            from lvox.integrators import validate_settings

            validate_settings(settings.integrator, settings.settings())
        except (ValueError, LvoxError) as e:
            self.report_error(f"render settings: {e}")
            return
        self.session.set_render_settings(settings)

    # ----------------------------------------------------------------------------- rendering

    def start(self) -> None:
        """Starts a render of the session with the panel's settings (cancelling one in progress).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> errors = []; panel = RenderPanel(Session(), errors.append)
        >>> panel.start(); errors
        ['the session has no scene yet; open a scan, mesh or scene first']
        """
        if self.task is not None and self.task.status == "running":
            self.task.cancel()
        try:
            scene = self.session.to_scene()
        except LvoxError as e:
            self.report_error(str(e))
            return
        self.task = RenderTask(scene, self.session.render.integrator, self.session.render.settings())
        self.shown_task = self.task
        self._shown = None
        self.status.setText("rendering: coarse image…")
        self.timer.start()
        self._update_buttons()

    def cancel(self) -> None:
        """Cancels the render in progress; it stops within milliseconds.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> errors = []; panel = RenderPanel(Session(), errors.append)
        >>> panel.cancel(); panel.task is None
        True
        """
        if self.task is not None:
            self.task.cancel()

    def _poll(self) -> None:
        t = self.task
        if t is None:
            self.timer.stop()
            return
        if t.image is not None and t.image is not self._shown:
            self._shown = t.image
            self._show_image()
        self.progress.setValue(int(1000 * (t.fraction if t.stage == "final" else 0.0)))
        if t.status == "running":
            eta = t.eta_seconds
            stage = "coarse preview" if t.stage == "coarse" else self.session.render.integrator
            shown = f", showing pass {t.passes}" if t.stage == "final" and t.passes else ""
            denoised = f" (denoised in {t.denoise_seconds:.2f} s)" if t.denoise_seconds else ""
            self.status.setText(f"rendering ({stage}): {100 * t.fraction:.0f}%{shown}{denoised}"
                                + (f", about {eta:.0f} s left" if eta is not None else ""))
            return
        self.timer.stop()
        if t.status == "done":
            denoised = f", of which denoising {t.denoise_seconds:.2f} s" if t.denoise_seconds else ""
            self.status.setText(f"done in {t.result.total_seconds:.1f} s ({t.integrator}{denoised}); first image "
                                f"after {t.first_image_seconds:.2f} s")
            self.stats.setPlainText(t.result.summary())
            self.last_done = t
            self.finished.emit(t)
        else:
            self.status.setText(t.status + self._back_to_last_done())
            if t.status == "failed":
                self.report_error(f"render failed: {t.error}")
        self._update_buttons()
        self.stopped.emit(t)

    @property
    def running(self) -> bool:
        """Whether a render of this panel is in progress.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> RenderPanel(Session(), print).running
        False
        """
        return self.task is not None and self.task.status == "running"

    def _back_to_last_done(self) -> str:
        """After a cancelled or failed render: the view, the stats and "Save image" go back to the last
        finished render (what is saved is what is shown); returns what the status line adds."""
        done = self.last_done
        if done is None:
            return " (nothing finished to save: the partial image is shown)"
        self.shown_task = done
        self._show_image()
        return f"; showing the last finished render ({done.integrator}, {done.result.total_seconds:.1f} s)"

    def _show_image(self, *_) -> None:
        t = self.shown_task
        if t is not None and t.image is not None:
            self.view.set_bytes(display_bytes(t.image, self.exposure.value()))

    def _update_buttons(self) -> None:
        running = self.task is not None and self.task.status == "running"
        self.cancel_button.setEnabled(running)
        done = self.last_done
        self.save_image_button.setEnabled(done is not None)
        # While another image is shown (a render in progress), the button names what it saves.
        self.save_image_button.setText("Save image…" if done is None or self.shown_task is done
                                       else "Save last finished image…")
        self.save_image_button.setToolTip("" if done is None else
                                          f"saves the {done.integrator} render finished in "
                                          f"{done.result.total_seconds:.1f} s")

    # ----------------------------------------------------------------------------- saving

    def save_image(self, path: str) -> None:
        """Saves the last finished render (EXR keeps linear values; PNG is at the panel's exposure).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> errors = []; panel = RenderPanel(Session(), errors.append)
        >>> panel.save_image("out.png"); errors
        ['no finished render to save']
        """
        if self.last_done is None:
            self.report_error("no finished render to save")
            return
        try:
            self.last_done.result.save(path, exposure=self.exposure.value())
        except (LvoxError, OSError) as e:
            self.report_error(str(e))

    def _ask_save_image(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save the image", "render.exr", "Images (*.exr *.png)")
        if path:
            self.save_image(path)

    def _ask_save_scene(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save the scene", "scene.json", "lvox scenes (*.json)")
        if path:
            self.save_scene(path)

    def save_scene(self, path: str) -> bool:
        """Saves the session as a scene file (with the app's view: window/level, crosshair, quality).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> errors = []; panel = RenderPanel(Session(), errors.append)
        >>> panel.save_scene("scene.json"), errors
        (False, ['the session has no scene yet; open a scan, mesh or scene first'])
        """
        try:
            saved = self.session.save(path)
        except (LvoxError, OSError) as e:
            self.report_error(str(e))
            return False
        self.scene_saved.emit(str(saved))
        return True
