"""The 3D preview (VTK GPU ray casting through lvox.viz) with meshes, light glyphs and the debug
overlays of the point cloud; its camera is the render camera, both ways."""

from __future__ import annotations

import os
import threading

from PySide6.QtCore import QEvent, QTimer
from PySide6.QtGui import QGuiApplication, QPixmap
from PySide6.QtWidgets import (QCheckBox, QComboBox, QHBoxLayout, QLabel, QPushButton, QSpinBox, QVBoxLayout,
                               QWidget)

from lvox.gui.colormap import ColorBar
from lvox.gui.qimage import to_qimage

#: This long without interaction with the 3D view (drag, wheel, key, resize) or an edit is a pause: only
#: then is the still (the full-quality frame) drawn.
PAUSE_MS = 500
#: From a still's medium frame to its full one: input that came during the medium frame is handled in
#: between, and cancels the full frame.
STEP_MS = 40
#: A full frame faster than this is drawn without a medium one first.
MEDIUM_WORTH_S = 0.3
_T = QEvent.Type
#: Events of the 3D view that move its camera or need a new frame (mouse moves only with a button down).
_INTERACTIONS = {_T.MouseButtonPress, _T.MouseButtonRelease, _T.MouseButtonDblClick, _T.Wheel, _T.KeyPress,
                 _T.Resize}


#: Qt platforms where the 3D view is VTK's native child window (see :mod:`lvox.viz.qt_view`: repaints
#: of the other widgets then cost no composition of the whole window); elsewhere (Wayland, offscreen)
#: it is pyvistaqt's QOpenGLWidget. ``LVOX_PREVIEW_WIDGET=opengl`` or ``native`` chooses.
NATIVE_VIEW_PLATFORMS = ("xcb", "windows")


def native_view() -> bool:
    """Whether the 3D view is a native child window here (see :data:`NATIVE_VIEW_PLATFORMS`).

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> isinstance(native_view(), bool)
    True
    """
    choice = os.environ.get("LVOX_PREVIEW_WIDGET", "").strip().lower()
    if choice in ("native", "opengl"):
        return choice == "native"
    return QGuiApplication.platformName() in NATIVE_VIEW_PLATFORMS


class PreviewPanel(QWidget):
    """Watches the session: a new scene rebuilds the view; a transfer-function edit updates the
    volume's lookup tables in place; moving the camera here moves the render camera.

    Examples
    --------
    >>> from lvox.gui import qapp; app = qapp()
    >>> from lvox.model.session import Session
    >>> panel = PreviewPanel(Session(), print)
    >>> panel.cloud is None
    True
    >>> panel.view.close()
    """

    def __init__(self, session, report_error, parent=None, *, busy=None) -> None:
        super().__init__(parent)
        # ``busy()`` is true while a GI render runs: full-quality VTK frames, drawn on this (the UI)
        # thread, then wait for its end (see _draw_still).
        self.busy = busy or (lambda: False)
        self._still_owed = False
        from lvox.viz.preview import ScenePreview
        from lvox.viz.qt_view import make_interactor, on_interaction_end

        self.session, self.report_error = session, report_error
        self.view = make_interactor(self, native=native_view(),
                                    pixmap_from_rgb=lambda rgb: QPixmap.fromImage(to_qimage(rgb)))
        self.preview = ScenePreview(self.view)
        from lvox.viz.preview import ClipWidgets

        # The clip's handles: a drag's end sets the session's clip; during it only the view follows.
        self.clip_widgets = ClipWidgets(self.view, self._clip_dragged, self._clip_moving)
        self.show_clip = QCheckBox("clip handles")
        self.show_clip.setChecked(True)
        self.show_clip.setToolTip("show the crop box's and the clip planes' handles (Volume menu: crop box, "
                                  "clip planes); drag a handle to cut the volume")
        self._clip_key = None
        self.note = QLabel("")
        self.cloud = None
        self._cloud_thread = None
        self._cloud_result = None
        self.build_button = QPushButton("Build point cloud")
        self.show_surfels, self.show_lvoxels = QCheckBox("surfels"), QCheckBox("lvoxels")
        self.lvoxel_color = QComboBox()
        self.lvoxel_color.addItems(["density", "light"])
        self.show_nodes = QCheckBox("octree depth")
        self.show_volume = QCheckBox("volume")
        self.show_volume.setChecked(True)
        self.show_volume.setToolTip("hide the volume to see the overlays inside it (a ray's march, its lvoxels)")
        self.node_depth = QSpinBox()
        self.node_depth.setRange(0, 30)
        self.node_depth.setValue(3)
        self.cloud_info = QLabel("overlays: build the point cloud first; click a render pixel for its gather rays")
        # What the lvoxels' colours mean, under the view while they are shown.
        self.lvoxel_legend = ColorBar()
        self.lvoxel_legend.setVisible(False)
        # Two short rows rather than one long one: the 3D view's grid cell stays as narrow as the slices'.
        row = QVBoxLayout()
        for group in ((self.build_button, self.show_nodes, self.node_depth, self.show_clip),
                      (self.show_volume, self.show_surfels, self.show_lvoxels, self.lvoxel_color)):
            line = QHBoxLayout()
            for w in group:
                line.addWidget(w)
            line.addStretch(1)
            row.addLayout(line)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.view, 1)
        layout.addWidget(self.lvoxel_legend)
        layout.addWidget(self.note)
        layout.addLayout(row)
        layout.addWidget(self.cloud_info)
        self.build_button.clicked.connect(self.build_cloud)
        self.show_volume.toggled.connect(self._volume_shown)
        self.show_clip.toggled.connect(self._clip_shown)
        for w in (self.show_surfels, self.show_lvoxels, self.show_nodes):
            w.toggled.connect(self.refresh_overlays)
        self.lvoxel_color.currentTextChanged.connect(self.refresh_overlays)
        self.node_depth.valueChanged.connect(self.refresh_overlays)
        self._poll = QTimer(self)
        self._poll.setInterval(100)
        self._poll.timeout.connect(self._cloud_ready)
        session.scene_changed.connect(self._scene_changed)
        session.volume_changed.connect(self._volume_changed)
        session.tf_changed.connect(self._tf_changed)
        on_interaction_end(self.view, self._camera_moved)
        self._scene_key = None
        # Interaction and edits draw coarse frames; a pause draws the still: a medium frame, then, after
        # STEP_MS and unless interaction came meanwhile, the full-quality one.
        self._still = QTimer(self)
        self._still.setSingleShot(True)
        self._still.setInterval(PAUSE_MS)
        self._still.timeout.connect(self._draw_still)
        self._full = QTimer(self)
        self._full.setSingleShot(True)
        self._full.setInterval(STEP_MS)
        self._full.timeout.connect(self._draw_full)
        self._dragging = False
        self.preview.set_quality("coarse")
        self.view.installEventFilter(self)
        self._pending_volume = False

    def _volume_shown(self, visible: bool) -> None:
        self.preview.set_volume_visible(visible)
        self.request_render(False)

    def _clip_shown(self, visible: bool) -> None:
        self.clip_widgets.set_visible(visible)
        self.request_render(False)

    def request_render(self, interactive: bool) -> None:
        """Asks for frames. ``interactive`` (an edit): a coarse frame now and the still (the full-quality
        frame) once edits and interaction pause for PAUSE_MS. Otherwise (something changed): the still
        soon, unless the user is interacting, when a coarse frame shows the change now and the still
        waits for the pause.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> panel = PreviewPanel(Session(), print); panel.request_render(True)
        >>> panel._still.isActive(), panel._still.interval() == PAUSE_MS, panel.preview.quality
        (True, True, 'coarse')
        >>> panel.view.close()
        """
        if interactive or self._interacting():
            self._full.stop()
            self.preview.render(interactive=True)
            self._still.start(PAUSE_MS)
        elif not self._full.isActive():  # a full frame due within STEP_MS shows the change anyway
            self._still.start(0)  # start(msec) sets the interval too: each call names its own

    def eventFilter(self, watched, event) -> bool:
        """Notes the user's interaction with the 3D view before the view handles it: the frame VTK
        draws for it is coarse, a pending full-quality frame is cancelled and the still waits for the
        next pause. Filters nothing out (returns False for the view's events).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from PySide6.QtCore import QEvent
        >>> from lvox.model.session import Session
        >>> panel = PreviewPanel(Session(), print); panel.preview.set_quality("full")
        >>> panel.eventFilter(panel.view, QEvent(QEvent.Type.Wheel)), panel.preview.quality
        (False, 'coarse')
        >>> panel._still.isActive()
        True
        >>> panel.view.close()
        """
        if watched is self.view:
            kind = event.type()
            if kind == _T.MouseButtonPress:
                self._dragging = True
            elif kind == _T.MouseButtonRelease or (kind == _T.MouseMove and not event.buttons()):
                self._dragging = False  # (a move without buttons: a release that went elsewhere)
            if kind in _INTERACTIONS or (kind == _T.MouseMove and self._dragging):
                self._full.stop()
                self.preview.set_quality("coarse")
                self._still.start(PAUSE_MS)
        return super().eventFilter(watched, event)

    def _interacting(self) -> bool:
        # Dragging, or a pause being waited for (start(0), a still asked for, is no interaction).
        return self._dragging or (self._still.isActive() and self._still.interval() > 0)

    def _draw_still(self) -> None:
        # A full-quality frame of VTK's volume mapper holds the UI thread (seconds for a real scan on
        # software OpenGL, and several times that in wall time while a render keeps every core busy),
        # and no VTK frame can be stopped midway: the GPU ray caster never asks the render window's
        # AbortCheck. So during a render, draw the coarse frame and owe the full one until it stops;
        # otherwise draw a medium frame first where full ones are slow, and the full one only if no
        # input came between the two.
        if self._dragging:
            return  # a button held still: the drag goes on, and its release restarts the pause
        if self.busy():
            self._still_owed = True
            self.preview.render(interactive=True)
        elif self.preview.frame_seconds.get("full", float("inf")) > MEDIUM_WORTH_S:
            self.preview.render(quality="medium")
            self._full.start(STEP_MS)
        else:
            self._draw_full()

    def _draw_full(self) -> None:
        if self.busy():  # a render started since the medium frame
            self._still_owed = True
            self.preview.set_quality("coarse")
        else:
            self._still_owed = False
            self.preview.render(interactive=False)

    def render_stopped(self, *_) -> None:
        """Draws the full-quality frame that was put off while a render ran (the render panel's
        ``stopped`` signal calls this).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> panel = PreviewPanel(Session(), print, busy=lambda: True)
        >>> panel._draw_still(); panel._still_owed
        True
        >>> panel.busy = lambda: False; panel.render_stopped(); panel._still.isActive()
        True
        >>> panel.view.close()
        """
        if self._still_owed:
            self.request_render(False)

    # ----------------------------------------------------------------------------- model -> view

    def _volume_changed(self) -> None:
        # After the slices have painted: a new scan must not wait for the 3D preview.
        if not self._pending_volume:
            self._pending_volume = True
            QTimer.singleShot(0, self._load_volume)

    def _load_volume(self) -> None:
        self._pending_volume = False
        self.preview.set_volume(self.session.volume, self.session.transfer_function)
        self.preview.set_volume_visible(self.show_volume.isChecked())
        self._clip_key = None  # a new mapper: cut it again
        self._show_clip()
        self.note.setText(self.preview.note)
        self.request_render(False)

    def _tf_changed(self) -> None:
        self.preview.set_transfer_function(self.session.transfer_function)
        self.request_render(True)

    def _scene_changed(self) -> None:
        scene = self.session.scene
        if scene is None:
            return
        structure = [m.model_dump() for m in scene.meshes], [l.model_dump() for l in scene.lights]
        changed = structure != self._scene_key
        if changed:
            self._scene_key = structure
            from lvox._assemble import load_meshes
            import numpy as np

            meshes = []
            try:
                for i, entry in enumerate(scene.meshes):
                    meshes.extend(load_meshes(scene, entry, i))
            except Exception as e:  # noqa: BLE001 - shown, the preview keeps the rest
                self.report_error(f"3D preview: {e}")
            self.preview.set_meshes(meshes)
            extent = 100.0
            if self.session.volume is not None:
                lo, hi = self.session.volume.world_bounds()
                extent = float(np.linalg.norm(hi - lo))
            elif meshes:
                v = np.vstack([m.vertices for m in meshes])
                extent = float(np.linalg.norm(v.max(0) - v.min(0)))
            self.preview.set_lights(scene.lights, 0.5 * extent)
        if self.preview.camera()[:2] != (tuple(map(float, scene.camera.position)), tuple(map(float, scene.camera.look_at))):
            self.preview.set_camera(scene.camera)
            changed = True
        if self._show_clip():
            changed = True
        # Most scene edits (film, integrator, the camera echoed back from a drag here) show nothing new.
        if changed:
            self.request_render(False)

    # ----------------------------------------------------------------------------- clipping

    def _show_clip(self) -> bool:
        """Model -> view: cuts the preview's volume by the session's clip and places the handles; True
        when that changed anything."""
        clip = self.session.clip()
        bounds = self.session.clip_bounds() if self.session.volume is not None else None
        key = (None if clip is None else clip.model_dump(mode="json"),
               None if bounds is None else (tuple(bounds[0]), tuple(bounds[1])))
        if key == self._clip_key:
            return False
        self._clip_key = key
        missing = self.preview.set_clip(clip.half_spaces() if clip is not None else [], bounds)
        box = (clip.box.min, clip.box.max) if clip is not None and clip.box is not None else None
        planes = [(p.point, p.normal) for p in clip.planes] if clip is not None else []
        self.clip_widgets.set_clip(box, planes if bounds is not None else [], bounds)
        if missing:
            from lvox.viz.preview import MAX_MAPPER_PLANES

            self.report_error(f"3D preview: VTK takes at most {MAX_MAPPER_PLANES} clipping planes; {missing} of the "
                              "clip's are not shown here (the render has them all)")
        return True

    def clip_from_handles(self, box, planes) -> dict | None:
        """The clip (as scene data) that handles showing ``box`` ((lo, hi) or None) and ``planes``
        ([(point, normal)]) stand for; None when neither.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> panel = PreviewPanel(Session(), print)
        >>> panel.clip_from_handles(((0, 0, 0), (1, 2, 3)), [])
        {'box': {'min': [0.0, 0.0, 0.0], 'max': [1.0, 2.0, 3.0]}, 'planes': []}
        >>> panel.view.close()
        """
        if box is None and not planes:
            return None
        out = {"planes": [{"point": [float(v) for v in p], "normal": [float(v) for v in n]} for p, n in planes]}
        if box is not None:
            out = {"box": {"min": [float(v) for v in box[0]], "max": [float(v) for v in box[1]]}, **out}
        return out

    def _clip_moving(self, box, planes) -> None:
        # During a drag: the view only (the model changes when it ends).
        from lvox.scene import Clip

        data = self.clip_from_handles(box, planes)
        try:
            clip = Clip.model_validate(data) if data is not None else None
        except ValueError:
            return  # a box collapsed for a moment: keep the last cut
        self.preview.set_clip(clip.half_spaces() if clip is not None else [], self.session.clip_bounds())
        # The widget draws the frame itself after this event (coarse: the drag is interaction); only
        # the still waits for the pause. Drawing here too would draw every move twice.
        self._full.stop()
        self._still.start(PAUSE_MS)

    def _clip_dragged(self, box, planes) -> None:
        from lvox.errors import LvoxError

        try:
            self.session.set_clip(self.clip_from_handles(box, planes))
        except LvoxError as e:
            self.report_error(f"clip: {e}")
            self._clip_key = None
            self._show_clip()  # back to the model's
            self.request_render(False)

    def _camera_moved(self) -> None:
        position, look_at, up, fov = self.preview.camera()
        self.session.set_camera(position, look_at, up, fov)

    # ----------------------------------------------------------------------------- overlays

    def build_cloud(self) -> None:
        """Builds the point cloud of the current scene on a thread (the UI stays responsive).

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> panel = PreviewPanel(Session(), print)
        >>> panel.build_cloud(); panel.wait_for_cloud(1)  # no scene: nothing to build
        False
        >>> panel.view.close()
        """
        if self.session.scene is None or (self._cloud_thread and self._cloud_thread.is_alive()):
            return
        scene = self.session.to_scene()
        from lvox.integrators import point_cloud_integrators

        clouds = point_cloud_integrators()
        integrator = self.session.render.integrator if self.session.render.integrator in clouds else clouds[-1]
        settings = self.session.render.settings() if integrator == self.session.render.integrator else {}

        def work():
            from lvox.viz.overlays import build_cloud

            try:
                self._cloud_result = ("ok", build_cloud(scene, integrator, settings), scene)
            except Exception as e:  # noqa: BLE001
                self._cloud_result = ("error", str(e), scene)

        self._cloud_result = None
        self.cloud_info.setText(f"building the {integrator} point cloud…")
        self._cloud_thread = threading.Thread(target=work, daemon=True)
        self._cloud_thread.start()
        self._poll.start()

    def wait_for_cloud(self, timeout: float = 60.0) -> bool:
        """Waits for a cloud being built (tests); True when one is ready.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> panel = PreviewPanel(Session(), print)
        >>> panel.wait_for_cloud(0.1)
        False
        >>> panel.view.close()
        """
        if self._cloud_thread is not None:
            self._cloud_thread.join(timeout)
        self._cloud_ready()
        return self.cloud is not None

    def _cloud_ready(self) -> None:
        if self._cloud_result is None:
            return
        self._poll.stop()
        kind, value, scene = self._cloud_result
        self._cloud_result = None
        if kind == "error":
            self.report_error(f"point cloud: {value}")
            return
        self.cloud, self.assembled = value
        self.cloud_scene = scene
        st = self.cloud.stats
        self.cloud_info.setText(f"{int(st['surfels']):,} surfels, {int(st['lvoxels']):,} lvoxels, "
                                f"{int(st['octree_nodes']):,} nodes (depth {int(st['octree_depth'])}); "
                                "click a render pixel for its gather rays")
        self.node_depth.setMaximum(int(st["octree_depth"]))
        self.refresh_overlays()

    def refresh_overlays(self, *_) -> None:
        """Shows the overlays that are ticked.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> panel = PreviewPanel(Session(), print)
        >>> panel.refresh_overlays(); panel.preview.overlay_actors
        {}
        >>> panel.view.close()
        """
        from lvox.viz import overlays

        for name in list(self.preview.overlay_actors):
            if name != "gather":
                self.view.remove_actor(self.preview.overlay_actors.pop(name))
        if self.cloud is None:
            self.lvoxel_legend.setVisible(False)
            self.request_render(False)
            return
        surfels = self.cloud.surfels() if self.show_surfels.isChecked() else {"position": []}
        if len(surfels["position"]):
            discs = overlays.surfel_discs(surfels)
            self.preview.overlay_actors["surfels"] = self.view.add_mesh(discs, scalars="rgb", rgb=True,
                                                                        lighting=False, reset_camera=False)
        legend = None
        if self.show_lvoxels.isChecked():
            lv = self.cloud.lvoxels()
            if len(lv["center"]):
                pts = overlays.lvoxel_points(lv, self.lvoxel_color.currentText())
                self.preview.overlay_actors["lvoxels"] = self.view.add_mesh(
                    pts, scalars="rgb", rgb=True, point_size=4, render_points_as_spheres=True, reset_camera=False)
                legend = overlays.lvoxel_legend(lv, self.lvoxel_color.currentText())
        if legend is not None:
            self.lvoxel_legend.set_scale(legend["colors"], legend["lo"], legend["hi"], title=legend["title"])
        self.lvoxel_legend.setVisible(legend is not None)
        if self.show_nodes.isChecked():
            boxes = overlays.node_boxes(self.cloud.nodes(), self.node_depth.value())
            if boxes.n_points:
                self.preview.overlay_actors["nodes"] = self.view.add_mesh(boxes, color="cyan", opacity=0.5,
                                                                          reset_camera=False)
        self.request_render(False)

    def show_gather(self, x: int, y: int, step: int | None = None) -> dict:
        """Draws what film pixel (x, y) of the render gathers. On a surface: its gather rays, coloured
        by what they hit. In a medium (a CT scan): the camera ray's march steps coloured by the light
        stopped so far, the lvoxels it passes and the in-scatter gather rays of march step ``step``
        (default: the one the pixel's light mostly comes from). Returns the gather ({} if the pixel
        sees nothing), with ``what`` ("surface" or "medium") and, in a medium, ``march`` and ``passed``.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> panel = PreviewPanel(Session(), print)
        >>> panel.show_gather(0, 0)
        Traceback (most recent call last):
        ...
        RuntimeError: no point cloud yet: build it first (the button above), then click a pixel
        >>> panel.view.close()
        """
        import math

        from lvox.viz import overlays

        if self.cloud is None:
            message = "no point cloud yet: build it first (the button above), then click a pixel"
            self.cloud_info.setText(message)
            raise RuntimeError(message)
        scene = self.cloud_scene
        if "gather" in self.preview.overlay_actors:
            self.view.remove_actor(self.preview.overlay_actors.pop("gather"))
        march = overlays.camera_medium_march(self.assembled, scene, x, y)
        legend = " (rays: yellow surfel, magenta cluster, cyan lvoxel, gray nothing)"
        g: dict = {}
        if march["sees_medium"]:
            index = overlays.brightest_step(march) if step is None else step
            lv = self.cloud.lvoxels()
            passed = overlays.passed_lvoxels(lv, march["origin"], march["direction"], march["segments"][0][0],
                                             march["segments"][-1][1])
            g = overlays.medium_gather_rays(self.cloud, march, index,
                                            phase_g=overlays.phase_g_at(scene, self.assembled, march["positions"][index]))
            g.update(what="medium", march=march, passed=passed)
            mesh = overlays.medium_overlay(march, lv, passed, g)
            self.preview.overlay_actors["gather"] = self.view.add_mesh(
                mesh, scalars="rgb", rgb=True, line_width=2, point_size=7, render_points_as_spheres=True,
                lighting=False, reset_camera=False)
            counts = {k: g["kinds"].count(k) for k in overlays.RAY_COLORS}
            t_cam = float(march["transmittance"][index].mean())
            self.cloud_info.setText(
                f"pixel ({x}, {y}): medium from t={march['segments'][0][0]:.1f} to {march['segments'][-1][1]:.1f} mm, "
                f"{len(march['t'])} lit steps of {march['steps_taken']}"
                + (f" (shown: the first {len(march['t'])}, the march is longer)" if march.get("truncated") else "")
                + f", {len(passed)} lvoxels passed, gather at step {index} (T={t_cam:.2f}, "
                f"mean L={float(g['radiance'].mean()):.3g}): " + ", ".join(f"{v} {k}" for k, v in counts.items()) +
                legend + "; steps blue to orange as the light is stopped" + (f". {g['note']}" if g.get("note") else ""))
        else:
            g = overlays.gather_rays(self.cloud, self.assembled, scene.camera, x, y, scene.film.width, scene.film.height)
            if g:
                g["what"] = "surface"
                lines = overlays.gather_lines(g)
                self.preview.overlay_actors["gather"] = self.view.add_mesh(lines, scalars="rgb", rgb=True, line_width=2,
                                                                           lighting=False, reset_camera=False)
                counts = {k: g["kinds"].count(k) for k in overlays.RAY_COLORS}
                self.cloud_info.setText(f"pixel ({x}, {y}): " + ", ".join(f"{v} {k}" for k, v in counts.items()) +
                                        legend)
            elif math.isfinite(march["t_surface"]):
                self.cloud_info.setText(f"pixel ({x}, {y}) sees a surface, but the point cloud has no surfels")
            else:
                self.cloud_info.setText(f"pixel ({x}, {y}) sees neither a surface nor a medium")
        self.request_render(False)
        return g
