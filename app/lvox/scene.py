"""The scene model and its file format (JSON, versioned, validated).

A scene file is a JSON object with ``"lvox_scene": 1`` and the fields of :class:`Scene`. Paths in
it are relative to the file. Every mistake is reported with the field path, the bad value and what
was expected; unknown fields are errors (they are usually typos).

Examples
--------
>>> s = Scene.model_validate({
...     "lvox_scene": 1,
...     "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]},
...     "lights": [{"type": "point", "position": [0, 5, 0], "intensity": 100}],
...     "meshes": [{"source": {"kind": "generator", "name": "box"}}],
... })
>>> s.film.width, s.lights[0].type, s.integrator.name
(320, 'point', 'direct')
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
import pydantic
from pydantic import Discriminator, Field, PrivateAttr, Tag, field_validator, model_validator

from lvox._validation import describe, read_json, ValidatedModel
from lvox.errors import SceneError, TransferFunctionError
from lvox.integrators import check_integrator, MAX_FILM_SIZE, validate_settings
from lvox.atomic import write_text
from lvox.transfer import preset, preset_names, TransferFunction
from lvox.volume import MAX_WORLD_MM, world_from_voxel_problem

#: Format tag and version of scene files.
FORMAT_KEY, FORMAT_VERSION = "lvox_scene", 1

#: Largest radiance, intensity or irradiance (any unit) a scene may hold: the core adds and scales
#: them in float32 (largest 3.4e38), so a light of 1e300 would turn into inf.
MAX_RADIANCE = 1e15

Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
# A position in mm: within MAX_WORLD_MM of the origin, where float32 squares of lengths stay finite.
Coord = Annotated[float, Field(ge=-MAX_WORLD_MM, le=MAX_WORLD_MM, allow_inf_nan=False)]
Point3 = tuple[Coord, Coord, Coord]
Unit = Annotated[float, Field(ge=0.0, le=1.0)]
RGBUnit = tuple[Unit, Unit, Unit]
Radiance = Annotated[float, Field(ge=0.0, le=MAX_RADIANCE, allow_inf_nan=False)]
RGBRadiance = tuple[Radiance, Radiance, Radiance]
Matrix4 = tuple[tuple[Finite, Finite, Finite, Finite], ...]


class _Model(ValidatedModel):
    _error_type = SceneError


def _nonzero(v: Vec3, what: str) -> Vec3:
    if not any(v):
        raise ValueError(f"{what} must not be the zero vector")
    return v


def _check_affine(m: Matrix4) -> Matrix4:
    a = np.asarray(m, dtype=float)
    if a.shape != (4, 4):
        raise ValueError(f"expected a 4x4 matrix (4 rows of 4 numbers), got {len(m)} rows")
    if not np.allclose(a[3], [0, 0, 0, 1]):
        raise ValueError("the last row must be [0, 0, 0, 1] (an affine transform)")
    problem = world_from_voxel_problem(a, what="the matrix")
    if problem:
        raise ValueError(problem)
    return m


class Film(_Model):
    """Image size in pixels.

    Examples
    --------
    >>> Film(width=64, height=48).width
    64
    """

    width: Annotated[int, Field(ge=1, le=MAX_FILM_SIZE)] = 320
    height: Annotated[int, Field(ge=1, le=MAX_FILM_SIZE)] = 240


class Camera(_Model):
    """A pinhole camera: position, the point it looks at, the up direction, vertical fov in degrees.

    Examples
    --------
    >>> Camera(position=(0, 0, 1), look_at=(0, 0, 0)).fov_y
    40.0
    """

    position: Point3
    look_at: Point3
    up: Vec3 = (0.0, 1.0, 0.0)
    # Below a thousandth of a degree a pixel's footprint underflows float32 at scene distances.
    fov_y: Annotated[float, Field(ge=0.001, lt=180.0)] = 40.0

    @model_validator(mode="after")
    def _geometry(self):
        # In float32, as the core computes: a look_at 1e-6 mm from a position at 1e8 mm is the same point there.
        view = np.subtract(np.float32(self.look_at), np.float32(self.position)).astype(np.float64)
        if not np.linalg.norm(view) > 0:
            raise ValueError(f"look_at {list(self.look_at)} equals position; the camera needs a view direction")
        up = np.asarray(self.up, float) / (np.abs(self.up).max() or 1.0)
        if np.linalg.norm(np.cross(view / np.linalg.norm(view), up)) < 1e-5 * (np.linalg.norm(up) or 1):
            raise ValueError(f"up {list(self.up)} is zero or parallel to the view direction")
        return self


class _Light(_Model):
    color: RGBRadiance = (1.0, 1.0, 1.0)
    intensity: Radiance = 1.0

    @model_validator(mode="after")
    def _power(self):
        if max(self.color) * self.intensity > MAX_RADIANCE:
            raise ValueError(f"color x intensity reaches {max(self.color) * self.intensity:g}, above {MAX_RADIANCE:g}")
        return self

    @property
    def power_rgb(self) -> tuple[float, float, float]:
        return tuple(c * self.intensity for c in self.color)


class PointLight(_Light):
    """Isotropic point light; color x intensity is the radiant intensity [W/sr].

    Examples
    --------
    >>> PointLight(position=(0, 1, 0), intensity=2).power_rgb
    (2.0, 2.0, 2.0)
    """

    type: Literal["point"] = "point"
    position: Point3


class SpotLight(_Light):
    """Spot light: a point light limited to a cone around ``direction``, smoothly fading from
    ``falloff_start`` to ``cone_angle`` (half-angles in degrees).

    Examples
    --------
    >>> SpotLight(position=(0, 1, 0), direction=(0, -1, 0), cone_angle=30).falloff_start
    22.5
    """

    type: Literal["spot"] = "spot"
    position: Point3
    direction: Vec3
    # A narrower cone than a hundredth of a degree has a cosine of 1 in float32: no light at all.
    cone_angle: Annotated[float, Field(ge=0.01, le=180.0)] = 30.0
    falloff_start: Annotated[float, Field(ge=0.0, le=180.0)] | None = None

    @field_validator("direction")
    @classmethod
    def _dir(cls, v):
        return _nonzero(v, "direction")

    @model_validator(mode="after")
    def _falloff(self):
        if self.falloff_start is None:
            object.__setattr__(self, "falloff_start", 0.75 * self.cone_angle)
        elif self.falloff_start > self.cone_angle:
            raise ValueError(f"falloff_start {self.falloff_start} must not exceed cone_angle {self.cone_angle}")
        return self


class DirectionalLight(_Light):
    """A distant light; ``direction`` is where the light travels, color x intensity the irradiance.

    Examples
    --------
    >>> DirectionalLight(direction=(0, -1, 0)).type
    'directional'
    """

    type: Literal["directional"] = "directional"
    direction: Vec3

    @field_validator("direction")
    @classmethod
    def _dir(cls, v):
        return _nonzero(v, "direction")


class QuadLight(_Light):
    """A one-sided rectangular area light: ``corner + s*edge_u + t*edge_v`` for s, t in [0, 1],
    emitting radiance color x intensity toward ``edge_u x edge_v``.

    Examples
    --------
    >>> QuadLight(corner=(0, 1, 0), edge_u=(1, 0, 0), edge_v=(0, 0, 1)).normal
    (0.0, -1.0, 0.0)
    """

    type: Literal["quad"] = "quad"
    corner: Point3
    edge_u: Point3
    edge_v: Point3

    @model_validator(mode="after")
    def _edges(self):
        if not np.linalg.norm(np.cross(self.edge_u, self.edge_v)) > 0:
            raise ValueError(f"edge_u {list(self.edge_u)} and edge_v {list(self.edge_v)} are zero or parallel")
        return self

    @property
    def normal(self) -> tuple[float, float, float]:
        """Unit normal of the emitting side, ``edge_u x edge_v`` normalised.

        Examples
        --------
        >>> QuadLight(corner=(0, 0, 0), edge_u=(0, 2, 0), edge_v=(0, 0, 3)).normal
        (1.0, 0.0, 0.0)
        """
        n = np.cross(self.edge_u, self.edge_v)
        return tuple(float(x) + 0.0 for x in n / np.linalg.norm(n))


#: The transfer function of a pre-classified volume (its voxels hold sigma_t in 1/mm): sigma_t as it is.
#: Leaving ``transfer_function`` at its default does the same for such a volume.
IDENTITY_TF = "identity"

#: The map name of the sky lvox ships (generated: :func:`lvox.sky.sky_texels`).
BUILTIN_SKY = "builtin:sky"


class EnvironmentLight(_Light):
    """Light arriving from every direction at infinity: a constant radiance color x intensity, or an
    HDR latitude-longitude ``map`` (an EXR or Radiance HDR file of linear radiance, relative to the
    scene file, or ``"builtin:sky"``) times color x intensity, turned by ``rotate`` (degrees about x,
    then y, then z). The map follows Mitsuba 3's ``envmap``: its top row is the +Y pole, its middle row
    the horizon, and u = 0.5 looks along -Z; texels are interpolated bilinearly. Rays that leave the
    scene see it, and every integrator samples it as a light; with ``visible`` false the camera sees the
    scene's ``background`` instead (a dark viewer behind a sky-lit scan). A scene holds at most one, and
    with a visible one no ``background``.

    Examples
    --------
    >>> EnvironmentLight(color=(0.5, 0.6, 0.8)).constant
    True
    >>> EnvironmentLight(map="builtin:sky", rotate=(0, 90, 0)).world_from_local().round(6)[0].tolist()
    [0.0, 0.0, 1.0]
    """

    type: Literal["environment"] = "environment"
    map: Annotated[str, Field(min_length=1)] | None = None
    rotate: Vec3 = (0.0, 0.0, 0.0)
    visible: bool = True  # whether camera rays that leave the scene see it (else the background)

    @property
    def constant(self) -> bool:
        """True when the light has no map: the same radiance from every direction.

        Examples
        --------
        >>> EnvironmentLight(map="sky.exr").constant
        False
        """
        return self.map is None

    @property
    def builtin(self) -> bool:
        """True when the map is lvox's own sky rather than a file.

        Examples
        --------
        >>> EnvironmentLight(map="builtin:sky").builtin
        True
        """
        return self.map == BUILTIN_SKY

    @field_validator("map")
    @classmethod
    def _map_name(cls, v):
        if v is not None and v.startswith("builtin:") and v != BUILTIN_SKY:
            raise ValueError(f"unknown built-in map {v!r}; the built-in maps are {BUILTIN_SKY!r}")
        return v

    def world_from_local(self) -> np.ndarray:
        """The 3x3 rotation from the map's frame (+Y up) to the world.

        Examples
        --------
        >>> EnvironmentLight().world_from_local().tolist()
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        """
        return Transform(rotate=self.rotate).to_matrix()[:3, :3]


Light = Annotated[Union[PointLight, SpotLight, DirectionalLight, QuadLight, EnvironmentLight],
                  Field(discriminator="type")]


class Transform(_Model):
    """``world_from_object``: a 4x4 ``matrix``, or scale, then rotate (degrees about x, then y,
    then z), then translate.

    Examples
    --------
    >>> Transform(translate=(1, 2, 3), scale=2).to_matrix() @ [1, 0, 0, 1]
    array([3., 2., 3., 1.])
    """

    matrix: Matrix4 | None = None
    translate: Point3 = (0.0, 0.0, 0.0)
    rotate: Vec3 = (0.0, 0.0, 0.0)
    scale: Annotated[float, Field(gt=0, allow_inf_nan=False)] | tuple[Finite, Finite, Finite] = 1.0

    @field_validator("matrix")
    @classmethod
    def _matrix(cls, m):
        return None if m is None else _check_affine(m)

    @field_validator("scale")
    @classmethod
    def _scale(cls, s):
        if isinstance(s, tuple) and not all(abs(c) > 0 for c in s):
            raise ValueError("each scale factor must be non-zero")
        return s

    @model_validator(mode="after")
    def _exclusive(self):
        trs_given = self.translate != (0, 0, 0) or self.rotate != (0, 0, 0) or self.scale != 1.0
        if self.matrix is not None and trs_given:
            raise ValueError("give either 'matrix' or translate/rotate/scale, not both")
        return self

    def to_matrix(self) -> np.ndarray:
        """The 4x4 matrix this transform stands for.

        Examples
        --------
        >>> Transform(rotate=(0, 0, 90)).to_matrix()[:3, 0].round(6).tolist()
        [0.0, 1.0, 0.0]
        """
        if self.matrix is not None:
            return np.asarray(self.matrix, dtype=float)
        s = np.diag(list(np.broadcast_to(np.asarray(self.scale, float), (3,))) + [1.0])
        ax, ay, az = (math.radians(a) for a in self.rotate)
        rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
        ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
        rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
        r = np.eye(4)
        r[:3, :3] = rz @ ry @ rx
        t = np.eye(4)
        t[:3, 3] = self.translate
        return t @ r @ s


class GeneratorSource(_Model):
    """Procedural data from a named generator (see :mod:`lvox.generators`).

    Examples
    --------
    >>> GeneratorSource(name="box", params={"size": [1, 1, 1]}).kind
    'generator'
    """

    kind: Literal["generator"] = "generator"
    name: str
    params: dict[str, Any] = {}

    @field_validator("name")
    @classmethod
    def _known(cls, name):
        from lvox.generators import generator_names

        names = generator_names()
        if name not in names:
            raise ValueError(f"no generator named {name!r}; available: {', '.join(names)}")
        return name


PositiveInt = Annotated[int, Field(ge=1)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
PositiveVec3 = tuple[Positive, Positive, Positive]


class FileSource(_Model):
    """Data from a file or folder, by path relative to the scene file, read by :func:`lvox.io.load`:
    DICOM (a file or a folder), NRRD, NIfTI, MetaImage, VTI, NumPy, meshes, or raw volumes with a
    sidecar.

    ``series`` picks a DICOM series by UID; ``exclude`` names DICOM files to leave out (relative to
    the folder: broken slices the user chose to do without); ``downsample`` and ``storage`` apply to
    volumes.

    Examples
    --------
    >>> FileSource(path="head.npz").kind
    'file'
    >>> FileSource(path="ct/", series="1.2.3", downsample=2).load_options()
    {'series': '1.2.3', 'downsample': 2}
    """

    kind: Literal["file"] = "file"
    path: str
    series: str | None = None
    exclude: list[Annotated[str, Field(min_length=1)]] | None = None
    downsample: PositiveInt = 1
    storage: Literal["int16", "float32"] | None = None

    def load_options(self) -> dict:
        """The options to pass to the reader: only those set, so readers without them still work.

        Examples
        --------
        >>> FileSource(path="a.nrrd", storage="float32").load_options()
        {'storage': 'float32'}
        """
        out = {}
        if self.series is not None:
            out["series"] = self.series
        if self.exclude:
            out["exclude"] = list(self.exclude)
        if self.downsample != 1:
            out["downsample"] = self.downsample
        if self.storage is not None:
            out["storage"] = self.storage
        return out


class RawSource(_Model):
    """A headerless raw volume (one file or a folder of slice files): ``stored * slope + intercept``
    is HU.

    Fields left out come from the raw file's sidecar (``<file>.json``, see :mod:`lvox.io.raw`),
    else from the defaults: dtype int16, little endian, offset 0, spacing 1 mm, origin 0, slope 1,
    intercept 0, order x_fastest. ``dims`` is needed here or in the sidecar. ``outside_value``
    (a stored value marking voxels outside the field of view) becomes air.

    Examples
    --------
    >>> RawSource(path="bunny.raw", dims=(256, 256, 180), dtype="int16", endian="big").load_options()["endian"]
    'big'
    >>> RawSource(path="bunny.raw").dims is None  # from the sidecar
    True
    """

    kind: Literal["raw"] = "raw"
    path: str
    # (nx, ny, nz); (nx, ny) for a slice folder, whose file count is nz.
    dims: Annotated[tuple[PositiveInt, ...], Field(min_length=2, max_length=3)] | None = None
    dtype: Literal["uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64"] | None = None
    endian: Literal["little", "big"] | None = None
    offset: Annotated[int, Field(ge=0)] | None = None
    spacing: PositiveVec3 | None = None
    origin: Vec3 | None = None
    slope: Finite | None = None
    intercept: Finite | None = None
    order: Literal["x_fastest", "z_fastest"] | None = None
    outside_value: Finite | None = None
    downsample: PositiveInt = 1
    storage: Literal["int16", "float32"] | None = None

    @field_validator("slope")
    @classmethod
    def _slope(cls, v):
        if v == 0:
            raise ValueError("slope 0 would map every voxel to the intercept; expected a non-zero number")
        return v

    def load_options(self) -> dict:
        """Keyword arguments for :func:`lvox.io.raw.load_raw` (fields left out are not passed).

        Examples
        --------
        >>> RawSource(path="v.raw", dims=(2, 2, 2), downsample=2).load_options()
        {'dims': (2, 2, 2), 'downsample': 2}
        """
        out = {}
        for name in type(self).model_fields:
            value = getattr(self, name)
            if name not in ("kind", "path") and value is not None and not (name == "downsample" and value == 1):
                out[name] = value
        return out


MeshSource = Annotated[Union[GeneratorSource, FileSource], Field(discriminator="kind")]
VolumeSource = Annotated[Union[GeneratorSource, FileSource, RawSource], Field(discriminator="kind")]


class MeshEntry(_Model):
    """A mesh in the scene: its source, placement and material (overriding the source's own).

    Examples
    --------
    >>> MeshEntry(source={"kind": "file", "path": "bunny.obj"}, albedo=(0.5, 0.5, 0.5)).name
    'mesh'
    """

    name: str = "mesh"
    source: MeshSource
    transform: Transform = Transform()
    albedo: RGBUnit | None = None
    emission: RGBRadiance | None = None


class TransferFunctionFile(_Model):
    """A transfer function stored in its own JSON file.

    Examples
    --------
    >>> TransferFunctionFile(file="bone.json").file
    'bone.json'
    """

    file: str


def _transfer_function_kind(value: Any) -> str:
    # A preset name, a {"file": ...} reference, or the curves themselves.
    if isinstance(value, str):
        return "preset"
    if isinstance(value, TransferFunctionFile) or (isinstance(value, dict) and "file" in value):
        return "file"
    return "inline"


class ClipPlane(_Model):
    """A plane that cuts a volume: what lies on the side its ``normal`` points to is kept (world mm).

    Examples
    --------
    >>> ClipPlane(point=(0, 0, 10), normal=(0, 0, -1)).half_space()  # keeps z <= 10
    (0.0, 0.0, 1.0, 10.0)
    """

    point: Point3
    normal: Point3

    @field_validator("normal")
    @classmethod
    def _nonzero(cls, n):
        if not math.hypot(*n) > 0.0:
            raise ValueError("a clip plane's normal must not be zero")
        return n

    def half_space(self) -> tuple[float, float, float, float]:
        """``(nx, ny, nz, d)`` with the kept side ``n . x <= d`` (the core's form; n is unit).

        Examples
        --------
        >>> ClipPlane(point=(5, 0, 0), normal=(2, 0, 0)).half_space()  # keeps x >= 5
        (-1.0, 0.0, 0.0, -5.0)
        """
        length = math.hypot(*self.normal)
        n = [-c / length + 0.0 for c in self.normal]  # + 0.0: no -0.0 in the output
        return (*map(float, n), float(sum(a * b for a, b in zip(n, self.point))))


class ClipBox(_Model):
    """An axis-aligned crop box in world mm: only what lies inside is kept.

    Examples
    --------
    >>> len(ClipBox(min=(-10, -10, -10), max=(10, 10, 0)).half_spaces())
    6
    """

    min: Point3
    max: Point3

    @model_validator(mode="after")
    def _ordered(self):
        if not all(lo < hi for lo, hi in zip(self.min, self.max)):
            raise ValueError(f"a clip box's min must be below its max on every axis, got min {list(self.min)} and "
                             f"max {list(self.max)}")
        return self

    def half_spaces(self) -> list[tuple[float, float, float, float]]:
        """The six half-spaces whose intersection is the box.

        Examples
        --------
        >>> ClipBox(min=(0, 0, 0), max=(1, 2, 3)).half_spaces()[:2]  # x <= 1 and -x <= 0
        [(1.0, 0.0, 0.0, 1.0), (-1.0, 0.0, 0.0, 0.0)]
        """
        out = []
        for axis in range(3):
            e = [0.0, 0.0, 0.0]
            e[axis] = 1.0
            out.append((*e, float(self.max[axis])))
            e[axis] = -1.0
            out.append((*e, -float(self.min[axis]) + 0.0))
        return out


#: Most clip planes a volume takes (besides its crop box).
MAX_CLIP_PLANES = 6


class Clip(_Model):
    """What of a volume is kept: inside a crop box and on the kept side of each plane. Every integrator
    and the point cloud see the medium empty elsewhere.

    Examples
    --------
    >>> c = Clip(box={"min": [-50, -50, -50], "max": [50, 50, 0]}, planes=[{"point": [0, 0, 0], "normal": [1, 0, 0]}])
    >>> len(c.half_spaces())
    7
    """

    box: ClipBox | None = None
    planes: Annotated[list[ClipPlane], Field(max_length=MAX_CLIP_PLANES)] = []

    def half_spaces(self) -> list[tuple[float, float, float, float]]:
        """The box's half-spaces and the planes', in the core's form ``(nx, ny, nz, d)``: keep n . x <= d.

        Examples
        --------
        >>> Clip(planes=[{"point": [0, 0, 0], "normal": [0, 1, 0]}]).half_spaces()
        [(0.0, -1.0, 0.0, 0.0)]
        """
        return (self.box.half_spaces() if self.box else []) + [p.half_space() for p in self.planes]


class VolumeEntry(_Model):
    """A CT volume in the scene. Placement: ``world_from_voxel`` when given, else the source's own
    (spacing and origin); ``transform`` then moves it (world_from_scan).

    Examples
    --------
    >>> v = VolumeEntry(source={"kind": "generator", "name": "box"}, transfer_function="bone")
    >>> v.transfer_function
    'bone'
    """

    name: str = "volume"
    source: VolumeSource
    world_from_voxel: Matrix4 | None = None
    transform: Transform = Transform()
    transfer_function: Annotated[
        Union[Annotated[str, Tag("preset")], Annotated[TransferFunctionFile, Tag("file")],
              Annotated[TransferFunction, Tag("inline")]],
        Discriminator(_transfer_function_kind),
    ] = "skin_and_bone"
    # None: the transfer function's own phase_g (a preset's tissue anisotropy), else 0 (isotropic).
    phase_g: Annotated[float, Field(gt=-1.0, lt=1.0)] | None = None
    clip: Clip | None = None  # a crop box and clip planes, in world mm (after ``transform``)

    @field_validator("world_from_voxel")
    @classmethod
    def _affine(cls, m):
        return None if m is None else _check_affine(m)

    @field_validator("transfer_function")
    @classmethod
    def _preset_known(cls, tf):
        if isinstance(tf, str) and tf != IDENTITY_TF and tf not in preset_names():
            raise ValueError(f"no transfer-function preset {tf!r}; presets: {', '.join(preset_names())}, or "
                             f"{IDENTITY_TF!r} for a pre-classified volume")
        return tf


class IntegratorSpec(_Model):
    """Which integrator renders the scene, and its settings (checked against the integrator).

    Examples
    --------
    >>> IntegratorSpec(name="direct", settings={"spp": 4}).settings
    {'spp': 4}
    """

    name: str = "direct"  # one of lvox.available_integrators()
    settings: dict[str, Any] = {}

    @field_validator("name")
    @classmethod
    def _known(cls, name):
        check_integrator(name)
        return name

    @model_validator(mode="after")
    def _settings(self):
        validate_settings(self.name, self.settings)
        return self


class AppView(_Model):
    """What the app showed when it saved the scene, so that opening it shows the same: the slices'
    window and level [HU], the crosshair voxel (i, j, k) and the render quality preset. Renders
    ignore it.

    Examples
    --------
    >>> AppView(window=400, level=40, cursor=(10, 20, 5), quality="final").cursor
    (10, 20, 5)
    >>> AppView(cursor=(1, -2, 3))
    Traceback (most recent call last):
    ...
    lvox.errors.SceneError: invalid AppView: cursor[1]: Input should be greater than or equal to 0 (got -2)
    """

    window: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None  # any scan's values: no bound
    level: Finite | None = None
    cursor: tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)]] | None = None
    quality: Annotated[str, Field(min_length=1, max_length=64)] | None = None  # the session checks the name


class Scene(_Model):
    """Everything a render needs. Load with :meth:`load`, save with :meth:`save`.

    Examples
    --------
    >>> s = Scene(camera=Camera(position=(0, 0, 5), look_at=(0, 0, 0)))
    >>> len(s.meshes), s.seed
    (0, 0)
    """

    lvox_scene: Literal[1] = FORMAT_VERSION
    film: Film = Film()
    camera: Camera
    background: RGBRadiance = (0.0, 0.0, 0.0)
    lights: list[Light] = []
    meshes: list[MeshEntry] = []
    volumes: list[VolumeEntry] = []
    integrator: IntegratorSpec = IntegratorSpec()
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    app: AppView | None = None  # the app's view state; not part of the render

    _base_dir: Path | None = PrivateAttr(default=None)
    _source_path: Path | None = PrivateAttr(default=None)

    @field_validator("lvox_scene", mode="before")
    @classmethod
    def _version_is_an_integer(cls, v):
        if isinstance(v, bool):
            raise ValueError(f"expected the format version {FORMAT_VERSION}, an integer")
        return v

    @model_validator(mode="after")
    def _one_environment(self):
        found = [i for i, light in enumerate(self.lights) if light.type == "environment"]
        if len(found) > 1:
            raise ValueError(f"lights {found} are all environment lights; a scene takes at most one")
        if found and self.lights[found[0]].visible and max(self.background) > 0:
            raise ValueError(f"lights[{found[0]}] is a visible environment light and background is "
                             f"{list(self.background)}: rays that leave the scene see the environment, so give its "
                             "radiance there and leave background at 0, or set the light's visible to false to "
                             "show the background behind the scene")
        return self

    def environment(self) -> EnvironmentLight | None:
        """The scene's environment light, if it has one.

        Examples
        --------
        >>> Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0)),
        ...       lights=[{"type": "environment", "intensity": 2}]).environment().power_rgb
        (2.0, 2.0, 2.0)
        """
        return next((light for light in self.lights if light.type == "environment"), None)

    def __eq__(self, other: object) -> bool:
        # Same content is the same scene, wherever it was loaded from: file paths compare as the
        # files they name.
        return isinstance(other, Scene) and self._with_paths(self._absolute) == other._with_paths(other._absolute)

    def _absolute(self, p: str) -> str:
        return str(self.resolve(p).resolve())

    def _with_paths(self, rewrite) -> dict:
        """The scene as plain data with every file path passed through ``rewrite``."""
        data = self.model_dump(mode="json", exclude_none=True)
        for m in data["meshes"]:
            if "path" in m["source"]:
                m["source"]["path"] = rewrite(m["source"]["path"])
        for v in data["volumes"]:
            if "path" in v["source"]:
                v["source"]["path"] = rewrite(v["source"]["path"])
            if isinstance(v["transfer_function"], dict) and "file" in v["transfer_function"]:
                v["transfer_function"]["file"] = rewrite(v["transfer_function"]["file"])
        for light in data["lights"]:
            if light["type"] == "environment" and light.get("map") not in (None, BUILTIN_SKY):
                light["map"] = rewrite(light["map"])
        return data

    __hash__ = None  # mutable model

    @property
    def base_dir(self) -> Path:
        """Folder that relative paths in the scene are resolved against (the scene file's folder).

        Examples
        --------
        >>> Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0))).base_dir == Path.cwd()
        True
        """
        return self._base_dir if self._base_dir is not None else Path.cwd()

    def resolve(self, path: str) -> Path:
        """A scene-relative path made absolute.

        Examples
        --------
        >>> s = Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0)))
        >>> s.resolve("/data/x.npz")
        PosixPath('/data/x.npz')
        """
        p = Path(path).expanduser()
        return p if p.is_absolute() else (self.base_dir / p)

    def input_paths(self) -> list[Path]:
        """Every file the scene reads (so outputs can refuse to overwrite them).

        Examples
        --------
        >>> Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0))).input_paths()
        []
        """
        paths = [self.resolve(m.source.path) for m in self.meshes if not isinstance(m.source, GeneratorSource)]
        for v in self.volumes:
            if not isinstance(v.source, GeneratorSource):
                paths.append(self.resolve(v.source.path))
            if isinstance(v.transfer_function, TransferFunctionFile):
                paths.append(self.resolve(v.transfer_function.file))
        env = self.environment()
        if env is not None and not env.constant and not env.builtin:
            paths.append(self.resolve(env.map))
        return paths

    def transfer_function(self, volume: VolumeEntry) -> TransferFunction:
        """The transfer function of a volume entry, loading its preset or file.

        Examples
        --------
        >>> s = Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0)))
        >>> s.transfer_function(VolumeEntry(source={"kind": "generator", "name": "box"}, transfer_function="lung")).name
        'lung'
        """
        tf = volume.transfer_function
        if tf == IDENTITY_TF:
            raise TransferFunctionError(f"{IDENTITY_TF!r} classifies a pre-classified volume by its own sigma_t; it is "
                                        "made from the loaded volume (lvox._assemble), not by name")
        if isinstance(tf, str):
            return preset(tf)
        if isinstance(tf, TransferFunctionFile):
            return TransferFunction.load(self.resolve(tf.file))
        return tf

    def phase_g(self, volume: VolumeEntry, tf: TransferFunction | None = None) -> float:
        """The Henyey-Greenstein g a volume entry scatters with: its own, else that of the transfer
        function it is classified by (``tf`` where the caller has it, as the assembler does for a
        pre-classified volume's identity ramp; else the entry's), else 0 (isotropic).

        Examples
        --------
        >>> s = Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0)))
        >>> s.phase_g(VolumeEntry(source={"kind": "generator", "name": "box"}, phase_g=0.3))
        0.3
        >>> s.phase_g(VolumeEntry(source={"kind": "generator", "name": "box"}, transfer_function="identity"))
        0.0
        """
        if volume.phase_g is not None:
            return float(volume.phase_g)
        if tf is None:
            if volume.transfer_function == IDENTITY_TF:
                return 0.0  # the identity ramp carries no g
            tf = self.transfer_function(volume)
        return float(tf.phase_g) if tf.phase_g is not None else 0.0

    # ----------------------------------------------------------------------------- files

    @classmethod
    def from_dict(cls, data: Any, *, path: str | os.PathLike | None = None) -> "Scene":
        """Validates a scene given as plain data; errors name ``path`` and the field.

        Examples
        --------
        >>> Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 1], "look_at": [0, 0, 0]}}).film.height
        240
        """
        if not isinstance(data, dict):
            raise SceneError(f"expected a JSON object with {FORMAT_KEY!r}, got {type(data).__name__}", path=path)
        if FORMAT_KEY not in data:
            raise SceneError(f"{FORMAT_KEY}: required field is missing (is this an lvox scene file?)", path=path)
        version = data[FORMAT_KEY]
        if isinstance(version, int) and not isinstance(version, bool) and version > FORMAT_VERSION:
            raise SceneError(
                f"{FORMAT_KEY}: version {version} was written by a newer lvox; this one reads version {FORMAT_VERSION}",
                path=path,
            )
        try:
            scene = cls.model_validate(data)
        except pydantic.ValidationError as e:
            raise SceneError(describe(e, data), path=path) from None
        if path is not None:
            scene._source_path = Path(path)
            scene._base_dir = Path(path).resolve().parent
        return scene

    @property
    def source_path(self) -> Path | None:
        """The file this scene was loaded from (None when built in code).

        Examples
        --------
        >>> Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0))).source_path is None
        True
        """
        return self._source_path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Scene":
        """Reads and validates a scene file.

        Examples
        --------
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as d:
        ...     p = Path(d, "s.json")
        ...     _ = p.write_text('{"lvox_scene": 1, "camera": {"position": [0, 0, 1], "look_at": [0, 0, 0]}}')
        ...     Scene.load(p).camera.fov_y
        40.0
        """
        return cls.from_dict(read_json(path, SceneError, "scene"), path=path)

    def to_dict(self, *, relative_to: str | os.PathLike | None = None) -> dict:
        """Plain data for JSON; file paths rewritten relative to ``relative_to`` when given.

        Examples
        --------
        >>> Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0))).to_dict()["lvox_scene"]
        1
        """
        if relative_to is None:
            return self.model_dump(mode="json", exclude_none=True)
        target = Path(relative_to).resolve()

        def rel(p: str) -> str:
            absolute = self.resolve(p).resolve()
            try:
                return os.path.relpath(absolute, target)
            except ValueError:  # another drive on Windows
                return str(absolute)

        return self._with_paths(rel)

    def save(self, path: str | os.PathLike) -> Path:
        """Writes the scene as JSON (atomically); relative paths are rebased onto the new folder.

        Examples
        --------
        >>> import tempfile
        >>> s = Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0)))
        >>> with tempfile.TemporaryDirectory() as d:
        ...     Scene.load(s.save(Path(d, "s.json"))) == s
        True
        """
        path = Path(path)
        if path.is_dir():
            raise SceneError("is a directory; give a file name such as scene.json", path=path)
        if not path.parent.is_dir():
            raise SceneError(f"folder {str(path.parent)!r} does not exist", path=path)
        text = json.dumps(self.to_dict(relative_to=path.parent), indent=2) + "\n"
        return write_text(path, text)
