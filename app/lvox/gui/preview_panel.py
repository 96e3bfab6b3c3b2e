"""The 3D preview (VTK GPU ray casting through lvox.viz) with meshes, light glyphs and the debug
overlays of the point cloud; its camera is the render camera, both ways."""

from __future__ import annotations

import threading

from PySide6.QtCore import QTimer
from PySide6.QtWidgets import (QCheckBox, QComboBox, QHBoxLayout, QLabel, QPushButton, QSpinBox, QVBoxLayout,
                               QWidget)

from lvox.gui.colormap import ColorBar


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
        self.view = make_interactor(self)
        self.preview = ScenePreview(self.view)
        self.note = QLabel("")
        self.cloud = None
        self._cloud_thread = None
        self._cloud_result = None
        self.build_button = QPushButton("Build point cloud")
        self.show_surfels, self.show_lvoxels = QCheckBox("surfels"), QCheckBox("lvoxels")
        self.lvoxel_color = QComboBox()
        self.lvoxel_color.addItems(["density", "light"])
        self.show_nodes = QCheckBox("octree depth")
        self.node_depth = QSpinBox()
        self.node_depth.setRange(0, 30)
        self.node_depth.setValue(3)
        self.cloud_info = QLabel("overlays: build the point cloud first; click a render pixel for its gather rays")
        # What the lvoxels' colours mean, under the view while they are shown.
        self.lvoxel_legend = ColorBar()
        self.lvoxel_legend.setVisible(False)
        row = QHBoxLayout()
        for w in (self.build_button, self.show_surfels, self.show_lvoxels, self.lvoxel_color, self.show_nodes,
                  self.node_depth):
            row.addWidget(w)
        row.addStretch(1)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.view, 1)
        layout.addWidget(self.lvoxel_legend)
        layout.addWidget(self.note)
        layout.addLayout(row)
        layout.addWidget(self.cloud_info)
        self.build_button.clicked.connect(self.build_cloud)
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
        # Edits draw a coarse frame at once and a full-quality one once they pause.
        self._still = QTimer(self)
        self._still.setSingleShot(True)
        self._still.setInterval(300)
        self._still.timeout.connect(self._draw_still)
        self._pending_volume = False

    def request_render(self, interactive: bool) -> None:
        """A coarse frame now (``interactive``) and a full-quality one 300 ms after the last request,
        or a full-quality one soon.

        Examples
        --------
        >>> from lvox.gui import qapp; app = qapp()
        >>> from lvox.model.session import Session
        >>> panel = PreviewPanel(Session(), print); panel.request_render(True); panel._still.isActive()
        True
        >>> panel.view.close()
        """
        if interactive:
            self.preview.render(interactive=True)
            self._still.start(300)
        else:
            self._still.start(0)  # start(msec) sets the interval too: each call names its own

    def _draw_still(self) -> None:
        # A full-quality frame of VTK's volume mapper holds the UI thread: 0.15-0.3 s of CPU on
        # software OpenGL, and several times that in wall time while a render keeps every core busy
        # (measured under Xvfb). During a render, draw the coarse frame and owe the full one until it stops.
        if self.busy():
            self._still_owed = True
            self.preview.render(interactive=True)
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
        if structure != self._scene_key:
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

    def show_gather(self, x: int, y: int) -> dict:
        """Draws the gather rays of film pixel (x, y) of the render (coloured by what they hit).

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
        from lvox.viz import overlays

        if self.cloud is None:
            message = "no point cloud yet: build it first (the button above), then click a pixel"
            self.cloud_info.setText(message)
            raise RuntimeError(message)
        scene = self.cloud_scene
        g = overlays.gather_rays(self.cloud, self.assembled, scene.camera, x, y, scene.film.width, scene.film.height)
        if "gather" in self.preview.overlay_actors:
            self.view.remove_actor(self.preview.overlay_actors.pop("gather"))
        if g:
            lines = overlays.gather_lines(g)
            self.preview.overlay_actors["gather"] = self.view.add_mesh(lines, scalars="rgb", rgb=True, line_width=2,
                                                                       lighting=False, reset_camera=False)
            counts = {k: g["kinds"].count(k) for k in overlays.RAY_COLORS}
            self.cloud_info.setText(f"pixel ({x}, {y}): " + ", ".join(f"{v} {k}" for k, v in counts.items()) +
                                    " (yellow surfel, magenta cluster, cyan lvoxel, gray nothing)")
        else:
            self.cloud_info.setText(f"pixel ({x}, {y}) sees no surface")
        self.request_render(False)
        return g
