"""The app's whole state: the scene, the scan shown in the slice views, the transfer function being
edited (with undo/redo), the camera and the render settings. Views watch its events; it never
imports Qt. It saves as an ordinary lvox scene file and loads back identically."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from lvox._validation import read_json
from lvox.errors import LoadError, LvoxError, SceneError
from lvox.model.events import Event
from lvox.model.history import History
from lvox.model.render_settings import QUALITY, RenderSettings
from lvox.model.windowing import WINDOW_PRESETS
from lvox.scene import Scene
from lvox.transfer import TransferFunction


def _looks_like_scene(path: Path) -> bool:
    if path.suffix.lower() != ".json" or not path.is_file():
        return False
    try:
        head = read_json(path, LoadError, "scene")
    except LvoxError:
        return False
    return isinstance(head, dict) and "lvox_scene" in head


#: The light of a scene built around one scan or mesh: a sun from the front (-y) and above.
SUN_LIGHT = {"type": "directional", "direction": [0.3, 0.8, -0.5], "intensity": 3.0}
#: The built-in sky turned to the patient's frame (LPS: +z superior is its zenith), its sun in front
#: (-y) and above like SUN_LIGHT's; it gives the same irradiance to a surface facing up.
#: Hidden from the camera: the scan stays on the viewer's dark background.
SKY_LIGHT = {"type": "environment", "map": "builtin:sky", "rotate": [90.0, 0.0, -155.5], "visible": False}
#: A white overcast sky of the same irradiance (E = pi L): light without direction, no hard shadow.
OVERCAST_LIGHT = {"type": "environment", "intensity": 3.0 / 3.141592653589793, "visible": False}
#: The viewer's background behind a scan.
VIEWER_BACKGROUND = [0.02, 0.02, 0.025]
#: The app's lighting choices, by name: the scene's lights (and background) for each.
LIGHTINGS = {"sun": ([SUN_LIGHT], VIEWER_BACKGROUND), "sky": ([SKY_LIGHT], VIEWER_BACKGROUND),
             "overcast": ([OVERCAST_LIGHT], VIEWER_BACKGROUND)}


def lighting_of(scene: Scene) -> str:
    """Which of :data:`LIGHTINGS` a scene is lit by, or ``"custom"`` (a scene file's own lights).

    Examples
    --------
    >>> from lvox.scene import Camera
    >>> lighting_of(Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0)), lights=[SKY_LIGHT]))
    'sky'
    """
    for name, lights in _lighting_models().items():
        if scene.lights == lights:
            return name
    return "custom"


@functools.lru_cache(maxsize=1)
def _lighting_models() -> dict:
    """:data:`LIGHTINGS`' lights as validated scene models, made once (lighting_of runs at every scene change)."""
    from pydantic import TypeAdapter

    from lvox.scene import Light

    as_lights = TypeAdapter(list[Light])
    return {name: as_lights.validate_python(wanted) for name, (wanted, _) in LIGHTINGS.items()}


def _camera_in_front(lo, hi, *, distance: float, height: float) -> dict:
    """A camera in front of the box (lo, hi) (LPS -y: anterior), ``distance`` and ``height`` bounding
    radii from its centre, looking at the centre, +z (superior) up."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    centre = 0.5 * (lo + hi)
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
    eye = centre + np.array([0.0, -distance * radius, height * radius])
    return {"position": eye.tolist(), "look_at": centre.tolist(), "up": [0.0, 0.0, 1.0]}


def scan_camera(volume, fov_y: float = 40.0) -> dict:
    """The app's camera for a scan: in front of the patient (anterior, LPS -y), superior up, at a
    distance that frames the scan's world bounds (the batch renders frame scans the same way).

    Examples
    --------
    >>> import numpy as np
    >>> from lvox.volume import Volume
    >>> scan_camera(Volume.from_spacing(np.zeros((4, 4, 4), np.int16)))["up"]
    [0.0, 0.0, 1.0]
    """
    lo, hi = volume.world_bounds()
    return {**_camera_in_front(lo, hi, distance=2.2, height=0.3), "fov_y": float(fov_y)}


def scene_around_volume(source: dict, volume, name: str = "volume", tf: str = "skin_and_bone") -> Scene:
    """A scene that shows one scan: the camera in front of the patient (anterior, LPS -y) at a
    distance that frames it, superior up, lit by a sun from the front and above.

    Examples
    --------
    >>> import numpy as np
    >>> from lvox.volume import Volume
    >>> v = Volume.from_spacing(np.zeros((4, 4, 4), np.int16), (1, 1, 1))
    >>> scene_around_volume({"kind": "generator", "name": "box"}, v).camera.up
    (0.0, 0.0, 1.0)
    """
    return Scene.from_dict({
        "lvox_scene": 1, "film": {"width": 320, "height": 240},
        "camera": scan_camera(volume),
        "background": list(VIEWER_BACKGROUND),
        "lights": [dict(SUN_LIGHT)],
        "volumes": [{"name": name, "source": source, "transfer_function": tf}],
        "integrator": {"name": "pcbex"}})


def scene_around_mesh(path: str, mesh) -> Scene:
    """A scene that shows one mesh, framed from its front (-y) with +z up.

    Examples
    --------
    >>> import numpy as np
    >>> from lvox.mesh import Mesh
    >>> m = Mesh(np.eye(3, dtype=np.float32), np.array([[0, 1, 2]], np.int32))
    >>> scene_around_mesh("m.obj", m).meshes[0].source.path
    'm.obj'
    """
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    return Scene.from_dict({
        "lvox_scene": 1, "camera": _camera_in_front(lo, hi, distance=2.8, height=0.35),
        "lights": [dict(SUN_LIGHT)],
        "meshes": [{"name": Path(path).stem, "source": {"kind": "file", "path": str(path)}}],
        "integrator": {"name": "pcbex"}})


def read_data(path: str | os.PathLike, **options) -> tuple[Scene, object]:
    """Reads what :meth:`Session.open` opens, without touching a session (so it may run on a thread):
    returns the scene and its first volume loaded (None without one).

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> d = tempfile.TemporaryDirectory(); p = pathlib.Path(d.name, "v.raw")
    >>> _ = p.write_bytes(np.zeros(4 ** 3, np.int16).tobytes())
    >>> scene, volume = read_data(p, dims=(4, 4, 4), dtype="int16")
    >>> scene.volumes[0].source.kind, volume.dims
    ('raw', (4, 4, 4))
    >>> d.cleanup()
    """
    from lvox._assemble import load_volume
    from lvox.io.load import load
    from lvox.mesh import Mesh

    path = Path(path)
    if not path.exists():
        raise LoadError("no such file or folder", path=path)
    if _looks_like_scene(path):
        scene = Scene.load(path)
        return scene, (load_volume(scene, scene.volumes[0], 0) if scene.volumes else None)
    data = load(path, **options)
    if isinstance(data, Mesh):
        return scene_around_mesh(str(path.resolve()), data), None
    raw_keys = {"dims", "dtype", "endian", "offset", "spacing", "origin", "slope", "intercept", "order"}
    if raw_keys & set(options):
        source = {"kind": "raw", "path": str(path.resolve()), **{k: (list(v) if isinstance(v, tuple) else v)
                                                                for k, v in options.items()}}
    else:
        source = {"kind": "file", "path": str(path.resolve()), **options}
    return scene_around_volume(source, data, name=path.stem or "volume"), data


class Session:
    """The model the app's views watch.

    Events: ``scene_changed()`` (a new scene or camera), ``volume_changed()`` (a new scan in the slice
    views), ``tf_changed()`` (every transfer-function edit, undo and redo), ``history_changed()`` (a
    drag's end recorded an undo step), ``window_changed()``,
    ``render_settings_changed()``, ``error(message)`` (a failed load; the session stays as it was).

    Examples
    --------
    >>> from lvox.bench import scenes  # doctest: +SKIP
    >>> s = Session()
    >>> s.scene is None, s.render.integrator
    (True, 'pcbex')
    """

    def __init__(self) -> None:
        self.scene: Scene | None = None
        self.volume = None  # the first volume of the scene, loaded (lvox.volume.Volume)
        self.tf_history: History[TransferFunction | None] = History(None)
        self.render = RenderSettings()
        self.window, self.level = WINDOW_PRESETS["soft tissue"]
        self.cursor: tuple[int, int, int] | None = None  # the slices' crosshair voxel (i, j, k)
        self.dirty = False
        self.scene_changed, self.volume_changed, self.tf_changed = Event(), Event(), Event()
        self.window_changed, self.render_settings_changed, self.error = Event(), Event(), Event()
        self.history_changed = Event()  # what undo/redo can do changed (a drag's end records a step)
        self.own_lighting = None  # (lights, background) of a scene file with lights of its own

    # ----------------------------------------------------------------------------- opening

    def open(self, path: str | os.PathLike, **options) -> None:
        """Opens a scene file, a DICOM folder, a volume file or a mesh (raw files take ``dims``,
        ``dtype`` and the rest as ``options``). A failure raises and leaves the session unchanged.

        Examples
        --------
        >>> s = Session()
        >>> s.open("no/such/file.nrrd")
        Traceback (most recent call last):
        ...
        lvox.errors.LoadError: no/such/file.nrrd: no such file or folder
        """
        self.set_scene(*read_data(path, **options))

    def set_scene(self, scene: Scene, volume=None) -> None:
        """Makes ``scene`` the session's (loading its first volume for the slice views when not given).

        Examples
        --------
        >>> from lvox.scene import Camera
        >>> s = Session(); s.set_scene(Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0))))
        >>> s.volume is None
        True
        """
        from lvox._assemble import load_volume

        if volume is None and scene.volumes:
            volume = load_volume(scene, scene.volumes[0], 0)
        tf = scene.transfer_function(scene.volumes[0]) if scene.volumes else None
        self.scene, self.volume = scene, volume
        self.tf_history.reset(tf)
        # A scene file's own lights, kept so that choosing them again after another lighting works.
        self.own_lighting = None
        if lighting_of(scene) == "custom":
            data = scene.to_dict()
            self.own_lighting = (data["lights"], data["background"])
        view = scene.app
        quality = view.quality if view is not None and view.quality else self.render.quality
        if quality not in QUALITY:  # view state only: the scene still opens, at the quality shown
            self.error.emit(f"app.quality: unknown quality {quality!r} (qualities: {', '.join(QUALITY)}); "
                            f"kept {self.render.quality!r}")
            quality = self.render.quality
        self.render = RenderSettings.from_scene_settings(scene.integrator.name, quality,
                                                         scene.film.width, scene.film.height,
                                                         dict(scene.integrator.settings))
        dims = volume.dims if volume is not None else None
        cursor = view.cursor if view is not None else None
        self.cursor = cursor if cursor is not None and dims is not None and all(
            c < n for c, n in zip(cursor, dims)) else (tuple(n // 2 for n in dims) if dims else None)
        if view is not None and view.window is not None:
            self.window = max(1.0, float(view.window))
        if view is not None and view.level is not None:
            self.level = float(view.level)
        self.dirty = False
        self.scene_changed.emit()
        self.volume_changed.emit()
        self.tf_changed.emit()
        self.render_settings_changed.emit()
        self.window_changed.emit()

    # ----------------------------------------------------------------------------- editing

    @property
    def transfer_function(self) -> TransferFunction | None:
        """The transfer function of the first volume, as edited.

        Examples
        --------
        >>> Session().transfer_function is None
        True
        """
        return self.tf_history.current

    def set_transfer_function(self, tf: TransferFunction, *, record: bool = True) -> None:
        """Replaces the transfer function; ``record=False`` during a drag (the drag's end records).

        Examples
        --------
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone")); s.transfer_function.name
        'bone'
        """
        if record:
            self.tf_history.push(tf)
        else:
            self.tf_history.current = tf
        self.dirty = True
        self.tf_changed.emit()

    def commit_transfer_function(self, before: TransferFunction) -> None:
        """Records a finished drag: undo goes back to ``before``.

        Examples
        --------
        >>> from lvox.transfer import preset
        >>> s = Session(); s.set_transfer_function(preset("bone"))
        >>> s.set_transfer_function(preset("lung"), record=False); s.commit_transfer_function(preset("bone"))
        >>> s.undo(); s.transfer_function.name
        'bone'
        """
        now = self.tf_history.current
        self.tf_history.current = before
        self.tf_history.push(now)
        self.history_changed.emit()

    def undo(self) -> None:
        """Undoes the last transfer-function edit.

        Examples
        --------
        >>> Session().undo()
        """
        if self.tf_history.can_undo:
            self.tf_history.undo()
            self.dirty = True
            self.tf_changed.emit()

    def redo(self) -> None:
        """Redoes the last undone transfer-function edit.

        Examples
        --------
        >>> Session().redo()
        """
        if self.tf_history.can_redo:
            self.tf_history.redo()
            self.dirty = True
            self.tf_changed.emit()

    def set_window(self, window: float, level: float) -> None:
        """Window width and level of the slice views [HU].

        Examples
        --------
        >>> s = Session(); s.set_window(80, 40); (s.window, s.level)
        (80.0, 40.0)
        """
        self.window, self.level = max(1.0, float(window)), float(level)
        self.window_changed.emit()

    def set_cursor(self, ijk) -> None:
        """Moves the slices' crosshair to voxel (i, j, k) (saved with the scene; the views follow).

        Examples
        --------
        >>> s = Session(); s.set_cursor((1, 2, 3)); s.cursor
        (1, 2, 3)
        """
        self.cursor = tuple(int(v) for v in ijk)

    def set_camera(self, position, look_at, up, fov_y: float | None = None) -> None:
        """Moves the render camera (the 3D preview's camera is this one).

        Examples
        --------
        >>> from lvox.scene import Camera
        >>> s = Session(); s.set_scene(Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0))))
        >>> s.set_camera((0, 0, 2), (0, 0, 0), (0, 1, 0)); s.scene.camera.position
        (0.0, 0.0, 2.0)
        """
        if self.scene is None:
            return
        cam = {"position": [float(v) for v in position], "look_at": [float(v) for v in look_at],
               "up": [float(v) for v in up], "fov_y": float(fov_y if fov_y is not None else self.scene.camera.fov_y)}
        data = self.scene.to_dict()
        data["camera"] = cam
        self._replace_scene(data)
        self.scene_changed.emit()

    def set_lighting(self, name: str) -> None:
        """Lights the scene by one of :data:`LIGHTINGS` (``sun``, ``sky``, ``overcast``), replacing its
        lights, or by ``"custom"``: the lights the scene file came with (kept from when it was opened).

        Examples
        --------
        >>> from lvox.scene import Camera
        >>> s = Session(); s.set_scene(Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0)),
        ...                                   lights=[{"type": "point", "position": [0, 1, 0]}]))
        >>> s.set_lighting("sky"); lighting_of(s.scene), s.scene.lights[0].map
        ('sky', 'builtin:sky')
        >>> s.set_lighting("custom"); s.scene.lights[0].type
        'point'
        """
        if name == "custom":
            if self.own_lighting is None:
                raise SceneError("the scene came with none of its own lights to go back to")
            lights, background = self.own_lighting
        elif name not in LIGHTINGS:
            raise SceneError(f"lighting {name!r} is not one of {', '.join(LIGHTINGS)} or custom")
        else:
            lights, background = LIGHTINGS[name]
        if self.scene is None:
            return
        data = self.scene.to_dict()
        data["lights"], data["background"] = [dict(light) for light in lights], list(background)
        self._replace_scene(data)
        self.scene_changed.emit()

    def add_mesh(self, path: str | os.PathLike) -> None:
        """Adds a mesh file to the scene (checked by loading it first; a bad file changes nothing).

        Examples
        --------
        >>> Session().add_mesh("m.obj")
        Traceback (most recent call last):
        ...
        lvox.errors.SceneError: the session has no scene yet; open a scan, mesh or scene first
        """
        from lvox.io.load import load
        from lvox.mesh import Mesh

        if self.scene is None:
            raise SceneError("the session has no scene yet; open a scan, mesh or scene first")
        mesh = load(path)
        if not isinstance(mesh, Mesh):
            raise LoadError("holds a volume, not a mesh; open it as a scan instead", path=path)
        data = self.scene.to_dict()
        data["meshes"].append({"name": Path(path).stem, "source": {"kind": "file", "path": str(Path(path).resolve())}})
        self._replace_scene(data)
        self.scene_changed.emit()

    def set_render_settings(self, settings: RenderSettings) -> None:
        """The render panel's choice.

        Examples
        --------
        >>> s = Session(); s.set_render_settings(RenderSettings("mc")); s.render.integrator
        'mc'
        """
        self.render = settings
        self.dirty = True
        self.render_settings_changed.emit()

    # ----------------------------------------------------------------------------- clipping

    def clip(self, volume: int = 0):
        """The clip (crop box and clip planes, world mm) of volume entry ``volume``; None when uncut.

        Examples
        --------
        >>> Session().clip() is None
        True
        """
        if self.scene is None or not 0 <= volume < len(self.scene.volumes):
            return None
        return self.scene.volumes[volume].clip

    def clip_bounds(self, volume: int = 0):
        """The world bounds (lo, hi) in mm of volume entry ``volume``, as placed in the scene (the crop
        box's default); None without that volume.

        Examples
        --------
        >>> Session().clip_bounds() is None
        True
        """
        if self.scene is None or not 0 <= volume < len(self.scene.volumes):
            return None
        if volume == 0 and self.volume is not None:
            vol = self.volume
        else:
            from lvox._assemble import load_volume

            vol = load_volume(self.scene, self.scene.volumes[volume], volume)
        lo, hi = vol.world_bounds()
        return np.asarray(lo, float), np.asarray(hi, float)

    def set_clip(self, clip, volume: int = 0) -> None:
        """Replaces the clip of volume entry ``volume`` (an :class:`lvox.scene.Clip`, its dict, or None to
        uncut it; one with neither box nor planes is None), validated by the scene model (a bad one
        raises SceneError and changes nothing); emits ``scene_changed``.

        Examples
        --------
        >>> import numpy as np
        >>> from lvox.volume import Volume
        >>> v = Volume.from_spacing(np.zeros((4, 4, 4), np.int16), (1, 1, 1))
        >>> s = Session(); s.set_scene(scene_around_volume({"kind": "generator", "name": "box"}, v), v)
        >>> s.set_clip({"planes": [{"point": [0, 0, 0], "normal": [1, 0, 0]}]}); s.clip().half_spaces()
        [(-1.0, 0.0, 0.0, 0.0)]
        >>> s.set_clip({"box": {"min": [1, 0, 0], "max": [0, 1, 1]}})  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        lvox.errors.SceneError: ...min must be below its max...
        """
        if self.scene is None:
            raise SceneError("the session has no scene yet; open a scan, mesh or scene first")
        if not 0 <= volume < len(self.scene.volumes):
            raise SceneError(f"volumes[{volume}]: the scene has {len(self.scene.volumes)} volume(s)")
        if clip is not None and not isinstance(clip, dict):
            clip = clip.model_dump(mode="json", exclude_none=True)
        if clip is not None and clip.get("box") is None and not clip.get("planes"):
            clip = None
        data = self.scene.to_dict()
        if clip is None:
            data["volumes"][volume].pop("clip", None)
        else:
            data["volumes"][volume]["clip"] = clip
        self._replace_scene(data)
        self.scene_changed.emit()

    def _clip_dict(self, volume: int) -> dict:
        clip = self.clip(volume)
        return clip.model_dump(mode="json", exclude_none=True) if clip is not None else {"planes": []}

    def set_clip_box(self, enabled: bool = True, volume: int = 0) -> None:
        """Turns the crop box of volume entry ``volume`` on (at the volume's world bounds, unless it has one)
        or off.

        Examples
        --------
        >>> import numpy as np
        >>> from lvox.volume import Volume
        >>> v = Volume.from_spacing(np.zeros((4, 4, 4), np.int16), (1, 1, 1))
        >>> s = Session(); s.set_scene(scene_around_volume({"kind": "generator", "name": "box"}, v), v)
        >>> s.set_clip_box(True); s.clip().box.max
        (3.5, 3.5, 3.5)
        >>> s.set_clip_box(False); s.clip() is None
        True
        """
        clip = self._clip_dict(volume)
        if enabled and clip.get("box") is None:
            bounds = self.clip_bounds(volume)
            if bounds is None:
                raise SceneError(f"volumes[{volume}]: no such volume to crop")
            clip["box"] = {"min": bounds[0].tolist(), "max": bounds[1].tolist()}
        elif not enabled:
            clip.pop("box", None)
        self.set_clip(clip, volume)

    def add_clip_plane(self, point=None, normal=None, volume: int = 0) -> None:
        """Adds a clip plane to volume entry ``volume``: through ``point`` (default: the volume's centre)
        keeping the side ``normal`` points to (default: posterior +y for the first plane, then +x, +z...).

        Examples
        --------
        >>> import numpy as np
        >>> from lvox.volume import Volume
        >>> v = Volume.from_spacing(np.zeros((4, 4, 4), np.int16), (1, 1, 1))
        >>> s = Session(); s.set_scene(scene_around_volume({"kind": "generator", "name": "box"}, v), v)
        >>> s.add_clip_plane(); s.clip().planes[0].point, s.clip().planes[0].normal
        ((1.5, 1.5, 1.5), (0.0, 1.0, 0.0))
        """
        clip = self._clip_dict(volume)
        planes = clip.setdefault("planes", [])
        if point is None:
            bounds = self.clip_bounds(volume)
            if bounds is None:
                raise SceneError(f"volumes[{volume}]: no such volume to cut")
            point = (0.5 * (bounds[0] + bounds[1])).tolist()
        if normal is None:
            normal = ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0])[len(planes) % 3]
        planes.append({"point": [float(v) for v in point], "normal": [float(v) for v in normal]})
        self.set_clip(clip, volume)

    def remove_clip_plane(self, index: int = -1, volume: int = 0) -> None:
        """Removes clip plane ``index`` (default: the last) of volume entry ``volume`` (none: nothing).

        Examples
        --------
        >>> Session().remove_clip_plane()
        """
        clip = self.clip(volume)
        if clip is None or not clip.planes:
            return
        data = self._clip_dict(volume)
        del data["planes"][index]
        self.set_clip(data, volume)

    def reset_clip(self, volume: int = 0) -> None:
        """Uncuts volume entry ``volume``: no crop box, no clip planes (nothing to reset: nothing happens).

        Examples
        --------
        >>> Session().reset_clip()
        """
        if self.clip(volume) is not None:
            self.set_clip(None, volume)

    def _replace_scene(self, data: dict) -> None:
        old = self.scene
        scene = Scene.from_dict(data)
        scene._base_dir, scene._source_path = old._base_dir, old._source_path
        self.scene = scene
        self.dirty = True

    # ----------------------------------------------------------------------------- saving

    def to_scene(self, *, with_view: bool = False) -> Scene:
        """The session as a scene: the edited transfer function inline, the camera, the film size and
        the integrator with the panel's settings; ``with_view`` adds the app's view (window/level,
        crosshair, quality: what a saved session keeps, and what a render does not need).

        Examples
        --------
        >>> Session().to_scene()
        Traceback (most recent call last):
        ...
        lvox.errors.SceneError: the session has no scene yet; open a scan, mesh or scene first
        """
        if self.scene is None:
            raise SceneError("the session has no scene yet; open a scan, mesh or scene first")
        data = self.scene.to_dict()
        if data["volumes"] and self.transfer_function is not None:
            data["volumes"][0]["transfer_function"] = self.transfer_function.model_dump(mode="json")
        data["film"] = {"width": self.render.width, "height": self.render.height}
        data["integrator"] = {"name": self.render.integrator, "settings": self.render.settings()}
        data.pop("app", None)  # the view as it was when the scene was opened is not today's
        if with_view:
            view = {"window": self.window, "level": self.level, "quality": self.render.quality}
            if self.cursor is not None:
                view["cursor"] = list(self.cursor)
            data["app"] = view
        scene = Scene.from_dict(data)
        scene._base_dir, scene._source_path = self.scene._base_dir, self.scene._source_path
        return scene

    def save(self, path: str | os.PathLike) -> Path:
        """Saves the session as an lvox scene file (atomically; paths relative to its folder).

        Examples
        --------
        >>> Session.save  # doctest: +ELLIPSIS
        <function Session.save at ...>
        """
        out = self.to_scene(with_view=True).save(path)
        self.dirty = False
        return out

    def autosave(self, path: str | os.PathLike | None = None) -> Path | None:
        """Writes the session to the recovery file (nothing without a scene); errors are swallowed
        into ``error`` so that autosave can never take the app down.

        Examples
        --------
        >>> Session().autosave() is None
        True
        """
        from lvox.model.user_files import recovery_path

        if self.scene is None:
            return None
        try:
            return self.to_scene(with_view=True).save(path or recovery_path())
        except (LvoxError, OSError) as e:
            self.error.emit(f"autosave failed: {e}")
            return None
