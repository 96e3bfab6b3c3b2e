"""The 3D preview: a scene's volume (GPU ray casting with lvox's transfer function), meshes and light
glyphs in any PyVista plotter (``pyvistaqt.QtInteractor`` in the app, an off-screen ``Plotter`` in
tests and scripts), with its camera kept equal to the render camera.

The volume's opacity is the render's physics: a sample of the ray caster's unit distance ``u``
(one voxel) gets opacity ``1 - exp(-sigma_t u)``, with ``sigma_t = opacity * density_scale`` the
transfer function's extinction, so what the preview shows as dense is what the render finds dense.
Scans above ``max_voxels`` are previewed downsampled (every k-th voxel), and the preview says so."""

from __future__ import annotations

import numpy as np
import pyvista as pv
from vtkmodules.vtkCommonDataModel import vtkPiecewiseFunction
from vtkmodules.vtkRenderingCore import vtkColorTransferFunction, vtkVolume, vtkVolumeProperty
from vtkmodules.vtkRenderingVolumeOpenGL2 import vtkSmartVolumeMapper

#: Scans with more voxels than this are previewed downsampled (the app stays responsive).
MAX_PREVIEW_VOXELS = 256**3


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
        self.unit_distance = 1.0
        self.note = ""
        self._mesh_actors: list = []
        self._light_actors: list = []
        self.overlay_actors: dict[str, object] = {}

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
        mapper = vtkSmartVolumeMapper()
        mapper.SetInputData(grid)
        mapper.SetBlendModeToComposite()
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
        for hu, r, g, b in tf.color:
            self.color_function.AddRGBPoint(hu, r, g, b)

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

    def render(self, interactive: bool = False) -> None:
        """Draws a frame. ``interactive`` asks VTK for 20 frames a second, which its volume mapper meets
        with coarser rays and pixels (for drags); otherwise it draws at full quality.

        Examples
        --------
        >>> ScenePreview.render.__name__
        'render'
        """
        rate = 20.0 if interactive else 0.0001
        window = getattr(self.plotter, "render_window", None) or getattr(self.plotter, "ren_win", None)
        if window is not None:
            window.SetDesiredUpdateRate(rate)
        # Qt's repaints render through the interactor at its "still" rate: keep that coarse during a drag.
        interactor = window.GetInteractor() if window is not None else None
        if interactor is not None:
            interactor.SetStillUpdateRate(rate)
        self.plotter.render()

    def screenshot(self) -> np.ndarray:
        """The preview as an (H, W, 3) uint8 image.

        Examples
        --------
        >>> ScenePreview.screenshot.__name__
        'screenshot'
        """
        return np.asarray(self.plotter.screenshot(return_img=True))[..., :3]
