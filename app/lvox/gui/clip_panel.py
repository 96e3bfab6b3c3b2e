"""The Volume menu: the first volume's clip (its crop box on or off, clip planes added, flipped and removed,
all reset). It drives the session and follows it (a scene loaded with a clip ticks the crop box); the
clip itself is dragged in the slice views and the 3D view."""

from __future__ import annotations

from PySide6.QtGui import QAction
from PySide6.QtWidgets import QMenu

from lvox.errors import LvoxError
from lvox.scene import MAX_CLIP_PLANES


class ClipMenu(QMenu):
    """The "Volume" menu of the main window, watching ``session`` (its ``scene_changed``); failures go to
    ``report_error(message)``.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> from lvox.model.session import Session
    >>> menu = ClipMenu(Session(), print)
    >>> [a.text() for a in menu.actions() if a.text()]
    ['&Crop box', '&Add clip plane', '&Flip the last clip plane', '&Remove the last clip plane', 'Reset c&lipping']
    >>> menu.crop_box.isEnabled()  # no scan yet
    False
    """

    def __init__(self, session, report_error, parent=None) -> None:
        super().__init__("&Volume", parent)
        self.session, self.report_error = session, report_error
        self.crop_box = QAction("&Crop box", self)
        self.crop_box.setCheckable(True)
        self.crop_box.setToolTip("crop the volume to a box (first at its bounds); drag its edges in the slice "
                                 "views or its handles in the 3D view")
        self.crop_box.toggled.connect(self._crop_box_toggled)
        self.add_plane = QAction("&Add clip plane", self)
        self.add_plane.triggered.connect(lambda: self._do(self.session.add_clip_plane))
        self.flip_plane = QAction("&Flip the last clip plane", self)
        self.flip_plane.setToolTip("keep the other side of the last clip plane")
        self.flip_plane.triggered.connect(lambda: self._do(self.flip_last_plane))
        self.remove_plane = QAction("&Remove the last clip plane", self)
        self.remove_plane.triggered.connect(lambda: self._do(self.session.remove_clip_plane))
        self.reset = QAction("Reset c&lipping", self)
        self.reset.setToolTip("no crop box, no clip planes: the whole volume")
        self.reset.triggered.connect(lambda: self._do(self.session.reset_clip))
        self.addAction(self.crop_box)
        self.addSeparator()
        for action in (self.add_plane, self.flip_plane, self.remove_plane):
            self.addAction(action)
        self.addSeparator()
        self.addAction(self.reset)
        session.scene_changed.connect(self.follow)
        self.follow()

    def flip_last_plane(self) -> None:
        """Turns the last clip plane round: the side it cut away is kept (nothing without a plane).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> ClipMenu(Session(), print).flip_last_plane()
        """
        clip = self.session.clip()
        if clip is None or not clip.planes:
            return
        data = clip.model_dump(mode="json", exclude_none=True)
        data["planes"][-1]["normal"] = [-float(v) + 0.0 for v in data["planes"][-1]["normal"]]
        self.session.set_clip(data)

    def follow(self) -> None:
        """Model -> menu: ticks the crop box when the clip has one; enables what can be done now.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> menu = ClipMenu(Session(), print); menu.follow(); menu.reset.isEnabled()
        False
        """
        scene = self.session.scene
        has_volume = scene is not None and bool(scene.volumes)
        clip = self.session.clip()
        planes = len(clip.planes) if clip is not None else 0
        self.crop_box.blockSignals(True)
        self.crop_box.setChecked(clip is not None and clip.box is not None)
        self.crop_box.blockSignals(False)
        self.crop_box.setEnabled(has_volume)
        self.add_plane.setEnabled(has_volume and planes < MAX_CLIP_PLANES)
        self.flip_plane.setEnabled(planes > 0)
        self.remove_plane.setEnabled(planes > 0)
        self.reset.setEnabled(clip is not None)

    def _crop_box_toggled(self, on: bool) -> None:
        self._do(lambda: self.session.set_clip_box(on))

    def _do(self, edit) -> None:
        try:
            edit()
        except LvoxError as e:
            self.report_error(f"clip: {e}")
            self.follow()
