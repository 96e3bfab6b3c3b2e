"""The 3D preview: a scene's volume (GPU ray casting with lvox's transfer function), meshes and light
glyphs in any PyVista plotter (``pyvistaqt.QtInteractor`` in the app, an off-screen ``Plotter`` in
tests and scripts), with its camera kept equal to the render camera.

The volume's opacity is the render's physics: a sample of the ray caster's unit distance ``u``
(one voxel) gets opacity ``1 - exp(-sigma_t u)``, with ``sigma_t = opacity * density_scale`` the
transfer function's extinction, so what the preview shows as dense is what the render finds dense.
Scans above ``max_voxels`` are previewed downsampled (every k-th voxel), and the preview says so."""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np
import pyvista as pv
from vtkmodules.vtkCommonDataModel import vtkPiecewiseFunction
from vtkmodules.vtkRenderingCore import vtkColorTransferFunction, vtkVolume, vtkVolumeProperty
from vtkmodules.vtkRenderingVolumeOpenGL2 import vtkOpenGLGPUVolumeRayCastMapper

#: Scans with more voxels than this are previewed downsampled (the app stays responsive).
MAX_PREVIEW_VOXELS = 256**3

#: The frame qualities of the preview: (most rays a frame casts, None for one per pixel; the step along a
#: ray in preview voxels). A ray's cost is its samples (software OpenGL shades every one), so coarse
#: frames, drawn during drags and edits, cast few rays with long steps; medium frames are a cheap first
#: still; full frames are the final picture.
#: Coarse frames are also drawn unshaded (a shaded sample reads six more voxels for its gradient: most
#: of a shaded frame's cost) from a copy of the previewed volume averaged over COARSE_POOL^3 blocks
#: (smooth, so that long steps skip less of a thin skin), its step in preview voxels all the same.
#: Measured on the head CT (256x256x117 previewed) in a 453x400 view on two loaded cores of llvmpipe,
#: interleaved: coarse 160 ms shaded from the previewed volume at a step of 4, 52 ms as now (``lvox
#: bench gui``'s rotate-drag frame 143 -> 30 ms, medians of five runs each); medium 0.55 s, full 2.2 s
#: (unloaded).
QUALITIES = {"coarse": (12_000, 3.0), "medium": (60_000, 1.5), "full": (None, 1.0)}
#: The coarse frames' volume: the previewed one averaged over blocks of this many voxels a side.
COARSE_POOL = 2
#: Previewed volumes of at most this many voxels are drawn coarse from their own voxels.
COARSE_POOL_MIN_VOXELS = 64**3
#: Coarse frames are unshaded: their colours times this, about what the full frame's lighting (ambient
#: 0.3, diffuse 0.7) makes of them on average, so that the still does not darken the picture.
COARSE_BRIGHTNESS = 0.6

#: Most clipping planes VTK's GPU ray caster takes (its shader's ``in_clippingPlanes[49]``).
MAX_MAPPER_PLANES = 8


def image_sample_distance(quality: str, width: int, height: int) -> float:
    """Screen pixels per ray (VTK's image sample distance) for a ``width`` x ``height`` view at
    ``quality``: at least 1, larger where the view has more pixels than the quality's rays.

    Examples
    --------
    >>> image_sample_distance("full", 800, 600), round(image_sample_distance("coarse", 800, 600), 2)
    (1.0, 6.32)
    """
    rays = QUALITIES[quality][0]
    if rays is None:
        return 1.0
    return max(1.0, math.sqrt(max(1, width * height) / rays))


def preview_stride(dims, max_voxels: int = MAX_PREVIEW_VOXELS) -> int:
    """The smallest stride k with at most ``max_voxels`` voxels in every k-th sample of ``dims``.

    Examples
    --------
    >>> preview_stride((512, 512, 234)), preview_stride((64, 64, 64))
    (2, 1)
    """
    k = 1
    while int(np.prod([-(-d // k) for d in dims])) > max_voxels:
        k += 1
    return k


def pooled(values: np.ndarray, k: int) -> np.ndarray:
    """``values`` (a 3D array) averaged over k x k x k blocks (float32; the last block of an axis that
    k does not divide repeats its edge voxels).

    Examples
    --------
    >>> pooled(np.arange(8, dtype=np.float32).reshape(2, 2, 2), 2).tolist()
    [[[3.5]]]
    >>> pooled(np.zeros((3, 4, 5)), 2).shape
    (2, 2, 3)
    """
    a = np.asarray(values, np.float32)
    if k <= 1:
        return np.ascontiguousarray(a)
    for axis in range(a.ndim):  # one axis at a time, each pass on the smaller result of the last
        v = np.moveaxis(a, axis, 0)
        total = v[0::k].copy()
        for j in range(1, k):
            part = v[j::k]
            total[: len(part)] += part
            total[len(part):] += v[-1]  # the short last block: its edge again
        a = np.moveaxis(total, 0, axis)
    return np.ascontiguousarray(a * np.float32(1.0 / k**3))


def opacity_points(tf, unit_distance: float, samples: int = 256) -> list[tuple[float, float]]:
    """(HU, opacity per unit distance) points of VTK's scalar-opacity function for a transfer function:
    ``1 - exp(-sigma_t(HU) * unit_distance)`` at its own breakpoints and ``samples`` between.

    Examples
    --------
    >>> from lvox.transfer import TransferFunction
    >>> tf = TransferFunction(opacity=[(0, 0), (100, 1)], color=[(0, 1, 1, 1)], density_scale=1.0)
    >>> [round(a, 3) for _, a in opacity_points(tf, 1.0, 2)]
    [0.0, 0.632]
    """
    hu = np.array(sorted({p[0] for p in tf.opacity}))
    if samples > 2 and hu[-1] > hu[0]:
        hu = np.union1d(hu, np.linspace(hu[0], hu[-1], samples))
    sigma, _ = tf.evaluate(hu)
    alpha = 1.0 - np.exp(-np.asarray(sigma, float) * float(unit_distance))
    return list(zip(hu.tolist(), alpha.tolist()))


class ScenePreview:
    """Shows an lvox scene in a PyVista plotter and keeps it up to date.

    Examples
    --------
    >>> import numpy as np, pyvista as pv
    >>> from lvox.volume import Volume
    >>> from lvox.transfer import preset
    >>> p = ScenePreview(pv.Plotter(off_screen=True, window_size=(64, 48)))
    >>> p.set_volume(Volume.from_spacing(np.zeros((4, 4, 4), np.int16)), preset("bone"))
    >>> p.stride, p.opacity_function.GetSize() > 0
    (1, True)
    >>> p.plotter.close()
    """

    def __init__(self, plotter, max_voxels: int = MAX_PREVIEW_VOXELS) -> None:
        self.plotter = plotter
        self.max_voxels = max_voxels
        self.stride = 1
        self.volume_actor: vtkVolume | None = None
        self.opacity_function = vtkPiecewiseFunction()
        self.color_function = vtkColorTransferFunction()
        #: The coarse frames' colours: :attr:`color_function` times COARSE_BRIGHTNESS (they are unshaded).
        self.coarse_color_function = vtkColorTransferFunction()
        #: quality kind ("coarse", "fine") -> (mapper, volume property) that the volume is drawn with.
        self._volume_pipelines: dict = {}
        self.unit_distance = 1.0
        self.note = ""
        self._mesh_actors: list = []
        self._light_actors: list = []
        self.overlay_actors: dict[str, object] = {}
        #: What the next frame is drawn at (see :data:`QUALITIES`); every frame, whoever asks for it
        #: (VTK's interactor during a drag, Qt's repaints, :meth:`render`), is drawn at this.
        self.quality = "full"
        #: Frames drawn, by quality, and the seconds the last one of each took.
        self.frames: Counter = Counter()
        self.frame_seconds: dict[str, float] = {}
        self._frame_start = None
        window = self._window()
        #: The window's multisampling, for full frames only: during drags and edits its resolve and
        #: depth copies cost more than the coarse frame's rays on software OpenGL, and it smooths only
        #: the edges of meshes and overlays, never the volume.
        self._multi_samples = window.GetMultiSamples() if window is not None else 0
        if window is not None:
            window.AddObserver("StartEvent", self._frame_started)
            window.AddObserver("EndEvent", self._frame_ended)

    # ----------------------------------------------------------------------------- the volume

    def set_volume(self, volume, tf) -> None:
        """Shows ``volume`` (an :class:`lvox.volume.Volume`) with transfer function ``tf``.

        Examples
        --------
        >>> ScenePreview.set_volume.__name__
        'set_volume'
        """
        if self.volume_actor is not None:
            self.plotter.remove_actor(self.volume_actor)
            self.volume_actor = None
        if volume is None:
            self.note = ""
            return
        nx, ny, nz = volume.dims
        self.stride = k = preview_stride((nx, ny, nz), self.max_voxels)
        hu = np.ascontiguousarray(volume.hu[::k, ::k, ::k], dtype=np.float32)
        grid = pv.ImageData(dimensions=(hu.shape[2], hu.shape[1], hu.shape[0]))
        grid.point_data["hu"] = hu.ravel(order="C")  # x fastest, as VTK stores points
        # World placement: the voxel axes (scaled by the stride) as the image's direction and spacing.
        m = np.asarray(volume.world_from_voxel, float)
        spacing = np.linalg.norm(m[:3, :3], axis=0) * k
        grid.spacing = spacing.tolist()
        grid.direction_matrix = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0)
        grid.origin = m[:3, 3].tolist()
        self.unit_distance = float(spacing.mean())
        # The GPU ray caster itself, not the smart mapper: only it takes an image sample distance, the
        # coarse frames' biggest saving on software OpenGL. Sample distances are set per frame.
        mapper = vtkOpenGLGPUVolumeRayCastMapper()
        mapper.SetInputData(grid)
        mapper.SetBlendModeToComposite()
        mapper.SetAutoAdjustSampleDistances(False)
        mapper.SetUseJittering(True)  # ray starts jittered: noise, not wood-grain rings, at a voxel's step
        prop = vtkVolumeProperty()
        prop.SetScalarOpacity(self.opacity_function)
        prop.SetColor(self.color_function)
        prop.SetScalarOpacityUnitDistance(self.unit_distance)
        prop.SetInterpolationTypeToLinear()
        prop.ShadeOn()
        prop.SetAmbient(0.3)
        prop.SetDiffuse(0.7)
        prop.SetSpecular(0.1)
        actor = vtkVolume()
        actor.SetMapper(mapper)
        actor.SetProperty(prop)
        self.volume_actor = actor
        # Coarse frames: the volume averaged over COARSE_POOL^3 blocks, unshaded (see QUALITIES).
        # (Small scans, cheap anyway, keep their voxels.)
        c = COARSE_POOL if hu.size > COARSE_POOL_MIN_VOXELS else 1
        coarse = pooled(hu, c)
        coarse_grid = pv.ImageData(dimensions=(coarse.shape[2], coarse.shape[1], coarse.shape[0]))
        coarse_grid.point_data["hu"] = coarse.ravel(order="C")
        coarse_grid.spacing = (spacing * c).tolist()
        coarse_grid.direction_matrix = grid.direction_matrix
        coarse_grid.origin = (m[:3, 3] + grid.direction_matrix @ (spacing * (c - 1) / 2.0)).tolist()
        coarse_mapper = vtkOpenGLGPUVolumeRayCastMapper()
        coarse_mapper.SetInputData(coarse_grid)
        coarse_mapper.SetBlendModeToComposite()
        coarse_mapper.SetAutoAdjustSampleDistances(False)
        coarse_mapper.SetUseJittering(True)
        coarse_prop = vtkVolumeProperty()
        coarse_prop.SetScalarOpacity(self.opacity_function)
        coarse_prop.SetColor(self.coarse_color_function)
        coarse_prop.SetScalarOpacityUnitDistance(self.unit_distance)
        coarse_prop.SetInterpolationTypeToLinear()
        coarse_prop.ShadeOff()
        self._volume_pipelines = {"fine": (mapper, prop), "coarse": (coarse_mapper, coarse_prop)}
        self.plotter.add_actor(actor, reset_camera=False, name="volume")
        self.note = (f"preview downsampled {k}x ({hu.shape[2]}x{hu.shape[1]}x{hu.shape[0]} of {nx}x{ny}x{nz} voxels)"
                     if k > 1 else "")
        self.set_transfer_function(tf)
        self.plotter.reset_camera_clipping_range()

    def set_transfer_function(self, tf) -> None:
        """Updates the volume's opacity and colour from ``tf`` in place (no rebuild: fast enough for
        every mouse move of the transfer-function editor). Like every ``set_`` method, it leaves the
        drawing to :meth:`render`.

        Examples
        --------
        >>> ScenePreview.set_transfer_function.__name__
        'set_transfer_function'
        """
        if tf is None:
            return
        self.opacity_function.RemoveAllPoints()
        for hu, alpha in opacity_points(tf, self.unit_distance):
            self.opacity_function.AddPoint(hu, alpha)
        self.color_function.RemoveAllPoints()
        self.coarse_color_function.RemoveAllPoints()
        for hu, r, g, b in tf.color:
            self.color_function.AddRGBPoint(hu, r, g, b)
            self.coarse_color_function.AddRGBPoint(hu, *(COARSE_BRIGHTNESS * v for v in (r, g, b)))

    # ----------------------------------------------------------------------------- meshes, lights

    def set_meshes(self, meshes) -> None:
        """Shows ``lvox.mesh.Mesh`` objects in their albedo (emitters in their emission).

        Examples
        --------
        >>> ScenePreview.set_meshes.__name__
        'set_meshes'
        """
        for a in self._mesh_actors:
            self.plotter.remove_actor(a)
        self._mesh_actors = []
        for mesh in meshes:
            faces = np.hstack([np.full((len(mesh.faces), 1), 3), mesh.faces]).astype(np.int64).ravel()
            poly = pv.PolyData(np.asarray(mesh.vertices, float), faces)
            emissive = max(mesh.emission) > 0
            color = np.clip(np.asarray(mesh.emission if emissive else mesh.albedo, float), 0, 1)
            if emissive:
                color = color / max(color.max(), 1e-6)
            self._mesh_actors.append(self.plotter.add_mesh(poly, color=color.tolist(), smooth_shading=False,
                                                           reset_camera=False, lighting=not emissive))

    def set_lights(self, lights, scale: float) -> None:
        """Glyphs for the scene's lights: spheres for point and spot lights, a rectangle for quad
        lights, an arrow for the sun (drawn ``scale`` long, pointing the way the light travels).

        Examples
        --------
        >>> ScenePreview.set_lights.__name__
        'set_lights'
        """
        for a in self._light_actors:
            self.plotter.remove_actor(a)
        self._light_actors = []
        for light in lights:
            if light.type == "environment":  # all around, at infinity: nothing to place
                continue
            if light.type in ("point", "spot"):
                glyph = pv.Sphere(radius=0.03 * scale, center=light.position)
            elif light.type == "quad":
                c = np.asarray(light.corner, float)
                u, v = np.asarray(light.edge_u, float), np.asarray(light.edge_v, float)
                glyph = pv.PolyData(np.array([c, c + u, c + u + v, c + v]), np.array([4, 0, 1, 2, 3]))
            else:
                d = np.asarray(light.direction, float)
                d = d / np.linalg.norm(d)
                glyph = pv.Arrow(start=-d * scale * 1.2, direction=d, scale=0.4 * scale)
            self._light_actors.append(self.plotter.add_mesh(glyph, color="yellow", lighting=False,
                                                            reset_camera=False))

    # ----------------------------------------------------------------------------- the camera

    def set_camera(self, camera) -> None:
        """Puts the plotter's camera where the render camera is (position, target, up, vertical fov).

        Examples
        --------
        >>> ScenePreview.set_camera.__name__
        'set_camera'
        """
        cam = self.plotter.camera
        cam.position = tuple(camera.position)
        cam.focal_point = tuple(camera.look_at)
        cam.up = tuple(camera.up)
        cam.view_angle = float(camera.fov_y)
        self.plotter.reset_camera_clipping_range()

    def camera(self) -> tuple[tuple, tuple, tuple, float]:
        """The plotter's camera as (position, look_at, up, fov_y), for the scene.

        Examples
        --------
        >>> ScenePreview.camera.__name__
        'camera'
        """
        cam = self.plotter.camera
        return tuple(cam.position), tuple(cam.focal_point), tuple(cam.up), float(cam.view_angle)

    def set_quality(self, quality: str) -> None:
        """Draws every frame from now on at ``quality`` ("coarse", "medium" or "full", see
        :data:`QUALITIES`), until told otherwise; draws nothing itself.

        Examples
        --------
        >>> import pyvista as pv
        >>> p = ScenePreview(pv.Plotter(off_screen=True, window_size=(64, 48)))
        >>> p.plotter.show(auto_close=False); p.frames.clear()  # an off-screen plotter renders once shown
        >>> p.set_quality("coarse"); p.render(quality=None); p.frames["coarse"], p.frames["full"]
        (1, 0)
        >>> p.plotter.close()
        """
        if quality not in QUALITIES:
            raise ValueError(f"unknown preview quality {quality!r}: one of {', '.join(QUALITIES)}")
        self.quality = quality
        window = self._window()
        if window is not None and self._multi_samples:
            window.SetMultiSamples(self._multi_samples if quality == "full" else 0)

    def render(self, interactive: bool = False, quality: str | None = "") -> None:
        """Draws a frame now: a coarse one (``interactive``, for drags and edits) or a full-quality one,
        or one at the ``quality`` named (None: at the current one). The quality stays for the frames
        that follow (Qt's repaints, VTK's interactor) until changed.

        Examples
        --------
        >>> import pyvista as pv
        >>> p = ScenePreview(pv.Plotter(off_screen=True, window_size=(64, 48)))
        >>> p.plotter.show(auto_close=False); p.frames.clear()  # an off-screen plotter renders once shown
        >>> p.render(interactive=True); p.render(quality="medium"); p.render()
        >>> p.frames["coarse"], p.frames["medium"], p.frames["full"], p.quality
        (1, 1, 1, 'full')
        >>> p.plotter.close()
        """
        if quality == "":
            quality = "coarse" if interactive else "full"
        if quality is not None:
            self.set_quality(quality)
        self.plotter.render()

    def _window(self):
        return getattr(self.plotter, "render_window", None) or getattr(self.plotter, "ren_win", None)

    def _frame_started(self, window, _event) -> None:
        # Set here, at the start of each frame, so that the view's current size counts.
        mapper = self.volume_actor.GetMapper() if self.volume_actor is not None else None
        pipeline = self._volume_pipelines.get("coarse" if self.quality == "coarse" else "fine")
        if mapper is not None and pipeline is not None and pipeline[0] is not mapper:
            # The coarse and the fine mapper swap on the one actor; clipping planes set on the one
            # that was on it (``volume_actor.GetMapper()``) go along (the two then share them).
            planes = mapper.GetClippingPlanes()
            if planes is not None:
                pipeline[0].SetClippingPlanes(planes)
            else:
                pipeline[0].RemoveAllClippingPlanes()
            self.volume_actor.SetMapper(pipeline[0])
            self.volume_actor.SetProperty(pipeline[1])
            mapper = pipeline[0]
        if mapper is not None:
            width, height = window.GetSize()
            mapper.SetImageSampleDistance(image_sample_distance(self.quality, width, height))
            mapper.SetSampleDistance(QUALITIES[self.quality][1] * self.unit_distance)
        self.frames[self.quality] += 1
        self._frame_start = (self.quality, time.perf_counter())

    def _frame_ended(self, *_) -> None:
        if self._frame_start is not None:
            quality, start = self._frame_start
            self.frame_seconds[quality] = time.perf_counter() - start
            self._frame_start = None

    def set_volume_visible(self, visible: bool) -> None:
        """Shows or hides the volume (overlays inside an opaque skin are seen with it hidden).

        Examples
        --------
        >>> ScenePreview.set_volume_visible.__name__
        'set_volume_visible'
        """
        if self.volume_actor is not None:
            self.volume_actor.SetVisibility(bool(visible))

    def set_clip(self, half_spaces, bounds=None) -> int:
        """Cuts the previewed volume like the render: ``half_spaces`` are the clip's ``(nx, ny, nz, d)``
        (keep ``n . x <= d``, n unit, world mm; see :meth:`lvox.scene.Clip.half_spaces`), set as the
        mapper's clipping planes. VTK's ray caster takes at most :data:`MAX_MAPPER_PLANES`: beyond that,
        half-spaces that cut nothing of ``bounds`` (the volume's (lo, hi)) are left out first. Returns
        how many of them the preview could not show (0: all).

        Examples
        --------
        >>> import numpy as np, pyvista as pv
        >>> from lvox.volume import Volume
        >>> from lvox.transfer import preset
        >>> p = ScenePreview(pv.Plotter(off_screen=True, window_size=(64, 48)))
        >>> p.set_volume(Volume.from_spacing(np.zeros((4, 4, 4), np.int16)), preset("bone"))
        >>> p.set_clip([(1.0, 0.0, 0.0, 2.0)]), p.clipping_planes()
        (0, [(1.0, 0.0, 0.0, 2.0)])
        >>> p.plotter.close()
        """
        from vtkmodules.vtkCommonDataModel import vtkPlane, vtkPlaneCollection

        self.clip_half_spaces = [tuple(float(v) for v in h) for h in half_spaces]
        shown = list(self.clip_half_spaces)
        if len(shown) > MAX_MAPPER_PLANES and bounds is not None:
            corners = np.array(np.meshgrid(*zip(*bounds), indexing="ij")).reshape(3, -1).T
            shown = [h for h in shown if (corners @ np.asarray(h[:3]) > h[3] + 1e-9).any()]
        missing = max(0, len(shown) - MAX_MAPPER_PLANES)
        planes = vtkPlaneCollection()  # one collection, never None, shared by every mapper of the volume
        for nx, ny, nz, d in shown[:MAX_MAPPER_PLANES]:
            plane = vtkPlane()  # VTK keeps the side its normal points to: -n
            plane.SetNormal(-nx, -ny, -nz)
            plane.SetOrigin(nx * d, ny * d, nz * d)
            planes.AddItem(plane)
        mappers = [self.volume_actor.GetMapper()] if self.volume_actor is not None else []
        mappers += [pipeline[0] for pipeline in getattr(self, "_volume_pipelines", {}).values()]
        for mapper in mappers:
            if mapper is not None:
                mapper.SetClippingPlanes(planes)
        return missing

    def clipping_planes(self) -> list[tuple[float, float, float, float]]:
        """The volume mapper's clipping planes as half-spaces ``(nx, ny, nz, d)``: keep ``n . x <= d``.

        Examples
        --------
        >>> import pyvista as pv
        >>> ScenePreview(pv.Plotter(off_screen=True, window_size=(64, 48))).clipping_planes()
        []
        """
        mapper = self.volume_actor.GetMapper() if self.volume_actor is not None else None
        planes = mapper.GetClippingPlanes() if mapper is not None else None
        out = []
        for i in range(planes.GetNumberOfItems() if planes is not None else 0):
            plane = planes.GetItem(i)
            n = -np.asarray(plane.GetNormal(), float)
            n = n / np.linalg.norm(n)
            out.append((*(float(c) + 0.0 for c in n), float(n @ np.asarray(plane.GetOrigin(), float)) + 0.0))
        return out

    def screenshot(self) -> np.ndarray:
        """The preview as an (H, W, 3) uint8 image.

        Examples
        --------
        >>> ScenePreview.screenshot.__name__
        'screenshot'
        """
        return np.asarray(self.plotter.screenshot(return_img=True))[..., :3]


#: Colours of the clip handles (the slice views draw the crop box and the planes in the same ones).
CLIP_BOX_COLOR, CLIP_PLANE_COLOR = (0.3, 0.9, 0.47), (1.0, 0.35, 0.86)


class ClipWidgets:
    """Draggable clip handles in a PyVista plotter with an interactor: a box widget for the crop box
    (axis-aligned: rotation and scaling off; drag a face's handle to move that face, the centre's to move
    the box) and a plane widget per clip plane (drag the plane to move it along its normal, the arrow to
    turn it; the arrow points to the side kept). ``on_change(box, planes)`` is called when a drag ends
    (``box``: (lo, hi) or None; ``planes``: [(point, normal)]); ``on_moving`` likewise on every move of
    the drag (for a view-only update). Without an interactor (an off-screen plotter) there are no
    widgets, and :meth:`set_clip` only remembers.

    Examples
    --------
    >>> import pyvista as pv
    >>> w = ClipWidgets(pv.Plotter(off_screen=True), print)
    >>> w.set_clip(((0, 0, 0), (1, 1, 1)), [((0, 0, 0), (1, 0, 0))], ((0, 0, 0), (2, 2, 2)))
    >>> w.box(), w.planes()
    (((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), [((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))])
    """

    def __init__(self, plotter, on_change, on_moving=None) -> None:
        self.plotter, self.on_change, self.on_moving = plotter, on_change, on_moving
        iren = getattr(plotter, "iren", None)
        self.interactor = getattr(iren, "interactor", None) if iren is not None else None
        self.box_widget = None
        self.plane_widgets: list = []
        self.visible = True
        self._box, self._planes, self._bounds = None, [], None

    # ----------------------------------------------------------------------------- model -> widgets

    def set_clip(self, box, planes, bounds) -> None:
        """Shows ``box`` ((lo, hi) or None) and ``planes`` ([(point, normal)]), the planes drawn across
        ``bounds`` (the volume's (lo, hi)); widgets are made or dropped to match.

        Examples
        --------
        >>> import pyvista as pv
        >>> w = ClipWidgets(pv.Plotter(off_screen=True), print); w.set_clip(None, [], None); w.box() is None
        True
        """
        as3 = lambda v: tuple(float(c) for c in v)  # noqa: E731
        self._box = None if box is None else (as3(box[0]), as3(box[1]))
        self._planes = [(as3(p), as3(n)) for p, n in planes]
        self._bounds = None if bounds is None else (as3(bounds[0]), as3(bounds[1]))
        if self.interactor is None:
            return
        if self._box is None:
            self._drop(self.box_widget)
            self.box_widget = None
        else:
            if self.box_widget is None:
                self.box_widget = self._make_box()
            rep = self.box_widget.GetRepresentation()
            (x0, y0, z0), (x1, y1, z1) = self._box
            rep.PlaceWidget([x0, x1, y0, y1, z0, z1])
        while len(self.plane_widgets) > len(self._planes):
            self._drop(self.plane_widgets.pop())
        while len(self.plane_widgets) < len(self._planes):
            self.plane_widgets.append(self._make_plane())
        lo, hi = self._bounds if self._bounds is not None else ((-1.0,) * 3, (1.0,) * 3)
        for widget, (point, normal) in zip(self.plane_widgets, self._planes):
            rep = widget.GetRepresentation()
            rep.PlaceWidget([lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]])
            rep.SetNormal(*normal)
            rep.SetOrigin(*point)
        self.set_visible(self.visible)

    def set_visible(self, visible: bool) -> None:
        """Shows or hides the handles (the clip itself stays).

        Examples
        --------
        >>> import pyvista as pv
        >>> w = ClipWidgets(pv.Plotter(off_screen=True), print); w.set_visible(False); w.visible
        False
        """
        self.visible = bool(visible)
        for widget in ([self.box_widget] if self.box_widget is not None else []) + self.plane_widgets:
            widget.SetEnabled(1 if self.visible else 0)

    # ----------------------------------------------------------------------------- widgets -> model

    def box(self):
        """The crop box the handles show, (lo, hi) in world mm, or None.

        Examples
        --------
        >>> import pyvista as pv
        >>> ClipWidgets(pv.Plotter(off_screen=True), print).box() is None
        True
        """
        if self.box_widget is None:
            return self._box
        from vtkmodules.vtkCommonDataModel import vtkPolyData

        poly = vtkPolyData()
        self.box_widget.GetRepresentation().GetPolyData(poly)
        from vtkmodules.util.numpy_support import vtk_to_numpy

        pts = vtk_to_numpy(poly.GetPoints().GetData())[:8]
        return tuple(float(v) for v in pts.min(0)), tuple(float(v) for v in pts.max(0))

    def planes(self) -> list:
        """The clip planes the handles show, [(point, normal)] in world mm.

        Examples
        --------
        >>> import pyvista as pv
        >>> ClipWidgets(pv.Plotter(off_screen=True), print).planes()
        []
        """
        if self.interactor is None:
            return list(self._planes)
        out = []
        for widget in self.plane_widgets:
            rep = widget.GetRepresentation()
            out.append((tuple(float(v) for v in rep.GetOrigin()), tuple(float(v) for v in rep.GetNormal())))
        return out

    def _moved(self, *_):
        if self.on_moving is not None:
            self.on_moving(self.box(), self.planes())

    def _ended(self, *_):
        self._box, self._planes = self.box(), self.planes()
        self.on_change(self._box, self._planes)

    def _observe(self, widget):
        widget.AddObserver("InteractionEvent", self._moved)
        widget.AddObserver("EndInteractionEvent", self._ended)

    def _make_box(self):
        from vtkmodules.vtkInteractionWidgets import vtkBoxRepresentation, vtkBoxWidget2

        rep = vtkBoxRepresentation()
        rep.SetPlaceFactor(1.0)
        rep.GetOutlineProperty().SetColor(*CLIP_BOX_COLOR)
        rep.GetOutlineProperty().SetLineWidth(2.0)
        rep.GetFaceProperty().SetOpacity(0.0)
        rep.GetSelectedFaceProperty().SetColor(*CLIP_BOX_COLOR)
        rep.GetSelectedFaceProperty().SetOpacity(0.15)
        rep.GetHandleProperty().SetColor(*CLIP_BOX_COLOR)
        rep.SetInsideOut(False)
        widget = vtkBoxWidget2()
        widget.SetInteractor(self.interactor)
        widget.SetRepresentation(rep)
        widget.SetRotationEnabled(False)  # the crop box is axis-aligned in world space
        widget.SetScalingEnabled(False)
        self._observe(widget)
        return widget

    def _make_plane(self):
        from vtkmodules.vtkInteractionWidgets import vtkImplicitPlaneRepresentation, vtkImplicitPlaneWidget2

        rep = vtkImplicitPlaneRepresentation()
        rep.SetPlaceFactor(1.0)
        rep.SetDrawOutline(False)
        rep.SetOutlineTranslation(False)
        rep.SetScaleEnabled(False)
        rep.SetConstrainToWidgetBounds(True)
        rep.GetPlaneProperty().SetColor(*CLIP_PLANE_COLOR)
        rep.GetPlaneProperty().SetOpacity(0.2)
        rep.GetSelectedPlaneProperty().SetColor(*CLIP_PLANE_COLOR)
        rep.GetSelectedPlaneProperty().SetOpacity(0.35)
        rep.GetNormalProperty().SetColor(*CLIP_PLANE_COLOR)
        rep.SetEdgeColor(*CLIP_PLANE_COLOR)
        widget = vtkImplicitPlaneWidget2()
        widget.SetInteractor(self.interactor)
        widget.SetRepresentation(rep)
        self._observe(widget)
        return widget

    def _drop(self, widget) -> None:
        if widget is not None:
            widget.SetEnabled(0)
            widget.RemoveAllObservers()
