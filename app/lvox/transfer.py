"""Transfer functions: Hounsfield units -> RGB single-scattering albedo and extinction sigma_t [1/mm].

A transfer function is two piecewise-linear curves over HU, constant beyond their end points:
``opacity`` (0..1) and ``color`` (the RGB albedo, 0..1). The extinction is
``sigma_t = opacity * density_scale * extinction_color`` (the colour, white by default, makes it vary
per RGB channel), so ``density_scale`` is the extinction [1/mm] of fully opaque material;
``sigma_s = albedo * sigma_t`` and ``sigma_a = sigma_t - sigma_s``. ``phase_g``, optional, is the
tissue's recommended Henyey-Greenstein anisotropy (a scene uses it for a volume that sets none of its
own), and ``physics`` says in words why the preset's albedo, extinction and g are what they are.

Presets are lvox's own, defined in HU for a global-illumination renderer (Phong-era presets of
other tools are too dark once shadows are real). They are JSON files shipped with lvox.

Examples
--------
>>> tf = preset("bone")
>>> sigma_t, albedo = tf.evaluate([-1000.0, 1500.0])
>>> float(sigma_t[0]), bool(sigma_t[1] > 0)
(0.0, True)
"""

from __future__ import annotations

import json
import os
from importlib import resources
from pathlib import Path
from typing import Annotated

import numpy as np
import pydantic
from pydantic import Field, field_validator

from lvox._validation import describe, read_json, ValidatedModel
from lvox.errors import TransferFunctionError
from lvox.atomic import write_text

#: HU values a control point may take (the CT range, with room for padding values).
HU_MIN, HU_MAX = -4096.0, 32767.0
#: Format tag and version written into transfer-function files.
FORMAT_KEY, FORMAT_VERSION = "lvox_transfer_function", 1

Unit = Annotated[float, Field(ge=0.0, le=1.0)]
HU = Annotated[float, Field(ge=HU_MIN, le=HU_MAX, allow_inf_nan=False)]


def _check_sorted(points: list, curve: str) -> list:
    if not points:
        raise ValueError(f"{curve} needs at least one control point")
    for i in range(1, len(points)):
        # Compared as the core stores them (float32): 1e-320 after 0 is increasing only in float64.
        if not np.float32(points[i][0]) > np.float32(points[i - 1][0]):
            raise ValueError(
                f"point {i} has HU {points[i][0]:g}, not greater than point {i - 1}'s {points[i - 1][0]:g}; "
                f"{curve} points must be sorted by strictly increasing HU"
            )
    return points


class TransferFunction(ValidatedModel):
    """HU -> (sigma_t, albedo), validated when it is built.

    Parameters
    ----------
    opacity : list of (hu, opacity)
        Sorted by strictly increasing HU; opacity in [0, 1].
    color : list of (hu, r, g, b)
        Sorted by strictly increasing HU; the single-scattering albedo, each channel in [0, 1].
    density_scale : float
        Extinction [1/mm] where opacity is 1 (>= 0).
    extinction_color : (r, g, b), optional
        Per-channel factor on the extinction (spectrally varying sigma_t), each in [0, 1]; white by
        default. ``evaluate`` returns the gray extinction, before this factor.
    phase_g : float in (-1, 1), optional
        The recommended Henyey-Greenstein anisotropy of the tissue (mean cosine of the scattering
        angle: 0 isotropic, > 0 forward). None (the default) leaves it to the scene, whose volume
        entry may set its own. Note that ``pcbex`` caches indirect light in lvoxels only for
        isotropic media (|g| < 1e-3), so a non-zero g makes it gather at every march step.
    physics : str, optional
        One or two sentences on the physics behind the albedo, extinction and g (for people; no
        effect on rendering).

    Examples
    --------
    >>> tf = TransferFunction(opacity=[(0, 0), (1000, 1)], color=[(0, 1, 1, 1)], density_scale=2.0)
    >>> float(tf.evaluate([500.0])[0][0])
    1.0
    """

    _error_type = TransferFunctionError

    name: str = "custom"
    description: str = ""
    opacity: list[tuple[HU, Unit]]
    color: list[tuple[HU, Unit, Unit, Unit]]
    density_scale: Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
    extinction_color: tuple[Unit, Unit, Unit] = (1.0, 1.0, 1.0)
    phase_g: Annotated[float, Field(gt=-1.0, lt=1.0, allow_inf_nan=False)] | None = None
    physics: str = ""

    @field_validator("extinction_color")
    @classmethod
    def _some_extinction(cls, v):
        if max(v) <= 0:
            raise ValueError("extinction_color must have a channel > 0")
        return v

    @field_validator("opacity")
    @classmethod
    def _opacity_sorted(cls, v):
        return _check_sorted(v, "opacity")

    @field_validator("color")
    @classmethod
    def _color_sorted(cls, v):
        return _check_sorted(v, "color")

    # ----------------------------------------------------------------------------- evaluation

    def evaluate(self, hu) -> tuple[np.ndarray, np.ndarray]:
        """Exact (sigma_t [1/mm], albedo RGB) at each HU value (numpy reference of the C++ table).

        Examples
        --------
        >>> tf = TransferFunction(opacity=[(0, 0), (100, 0.5)], color=[(0, 0.2, 0.4, 0.6)], density_scale=1)
        >>> s, a = tf.evaluate([50.0, 1000.0])
        >>> s.tolist(), a[0].tolist()
        ([0.25, 0.5], [0.2, 0.4, 0.6])
        """
        return self.opacity_at(hu) * self.density_scale, self.albedo_at(hu)

    def opacity_at(self, hu) -> np.ndarray:
        """The opacity curve at each HU value (piecewise linear, constant beyond its end points).

        Examples
        --------
        >>> tf = TransferFunction(opacity=[(0, 0), (100, 0.5)], color=[(0, 1, 1, 1)], density_scale=1)
        >>> tf.opacity_at([50.0, -9.0]).tolist()
        [0.25, 0.0]
        """
        op = np.asarray(self.opacity, dtype=np.float64)
        return np.interp(np.asarray(hu, dtype=np.float64), op[:, 0], op[:, 1])

    def albedo_at(self, hu) -> np.ndarray:
        """The colour (albedo RGB) curve at each HU value, (..., 3).

        Examples
        --------
        >>> tf = TransferFunction(opacity=[(0, 0)], color=[(0, 0, 0, 0), (100, 1, 0.5, 0)], density_scale=1)
        >>> tf.albedo_at(50.0).tolist()
        [0.5, 0.25, 0.0]
        """
        hu = np.asarray(hu, dtype=np.float64)
        col = np.asarray(self.color, dtype=np.float64)
        return np.stack([np.interp(hu, col[:, 0], col[:, c]) for c in (1, 2, 3)], axis=-1)

    def to_core(self, lut_size: int = 4096):
        """The C++ transfer function (a lookup table baked from these curves).

        Examples
        --------
        >>> core_tf = preset("bone").to_core()
        >>> float(core_tf.max_sigma_t(-1000.0, -900.0))
        0.0
        """
        from lvox import _core

        try:
            return _core.TransferFunction(
                np.asarray(self.opacity, dtype=np.float32),
                np.asarray(self.color, dtype=np.float32),
                float(self.density_scale),
                lut_size,
                list(self.extinction_color),
            )
        except ValueError as e:  # the model mirrors the core's checks; this is the backstop
            raise TransferFunctionError(f"transfer function {self.name!r}: {e}") from None

    # ----------------------------------------------------------------------------- files

    def to_json_dict(self) -> dict:
        """The file form: the format tag and version, then the fields (``phase_g`` and ``physics``
        only where set, so a file that uses neither reads as it did before they existed).

        Examples
        --------
        >>> preset("bone").to_json_dict()["lvox_transfer_function"]
        1
        >>> "phase_g" in TransferFunction(opacity=[(0, 1)], color=[(0, 1, 1, 1)], density_scale=1).to_json_dict()
        False
        """
        data = self.model_dump(mode="json")
        if data.get("phase_g") is None:
            data.pop("phase_g", None)
        if not data.get("physics"):
            data.pop("physics", None)
        return {FORMAT_KEY: FORMAT_VERSION, **data}

    def save(self, path: str | os.PathLike) -> Path:
        """Writes the transfer function as JSON (atomically) and returns the path.

        Examples
        --------
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as d:
        ...     p = preset("skin").save(Path(d, "skin.json"))
        ...     TransferFunction.load(p) == preset("skin")
        True
        """
        return write_text(path, json.dumps(self.to_json_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike) -> "TransferFunction":
        """Reads a transfer-function JSON file; errors name the file and the field.

        Examples
        --------
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as d:
        ...     p = Path(d, "t.json")
        ...     _ = p.write_text('{"opacity": [[0, 0.5]], "color": [[0, 1, 1, 1]], "density_scale": 1}')
        ...     TransferFunction.load(p).density_scale
        1.0
        """
        data = read_json(path, TransferFunctionError, "transfer function")
        return cls.from_json_dict(data, path=path)

    @classmethod
    def from_json_dict(cls, data, *, path=None) -> "TransferFunction":
        """Validates the file form (format tag optional; a newer version is refused).

        Examples
        --------
        >>> TransferFunction.from_json_dict({"opacity": [[0, 1]], "color": [[0, 1, 1, 1]], "density_scale": 3}).density_scale
        3.0
        """
        if not isinstance(data, dict):
            raise TransferFunctionError(f"expected a JSON object, got {type(data).__name__}", path=path)
        data = dict(data)
        version = data.pop(FORMAT_KEY, FORMAT_VERSION)
        if version != FORMAT_VERSION:
            raise TransferFunctionError(
                f"{FORMAT_KEY}: version {version!r} is not supported (this lvox reads version {FORMAT_VERSION})",
                path=path,
            )
        try:
            return cls.model_validate(data)
        except pydantic.ValidationError as e:
            raise TransferFunctionError(describe(e, data), path=path) from None

    # --- pre-classified volumes (issue 17): the identity ramp -------------------------------------
    @classmethod
    def identity(cls, max_sigma_t: float) -> "TransferFunction":
        """The transfer function of a pre-classified volume, whose voxels hold sigma_t [1/mm]: opacity
        linear from (0, 0) to (max_sigma_t, 1) and ``density_scale = max_sigma_t``, so sigma_t equals the
        voxel value on [0, max_sigma_t]; white albedo (the volume's albedo grid replaces it). The core's
        table is linear between entries, so classifying the interpolated value equals interpolating the
        classified sigma_t. ``max_sigma_t`` <= 0 (an empty grid) gives a ramp to 1.

        Examples
        --------
        >>> tf = TransferFunction.identity(0.5)
        >>> tf.evaluate([0.0, 0.2, 0.5])[0].tolist()
        [0.0, 0.2, 0.5]
        """
        top = float(max_sigma_t) if float(max_sigma_t) > 0.0 else 1.0
        return cls(name="identity", description="pre-classified: the voxels hold sigma_t [1/mm]",
                   opacity=[(0.0, 0.0), (top, 1.0)], color=[(0.0, 1.0, 1.0, 1.0)], density_scale=top)


def _preset_files() -> dict[str, resources.abc.Traversable]:
    folder = resources.files("lvox") / "presets"
    return {p.name[: -len(".json")]: p for p in folder.iterdir() if p.name.endswith(".json")}


def preset_names() -> list[str]:
    """Names of lvox's built-in transfer-function presets.

    Examples
    --------
    >>> {"bone", "soft_tissue", "lung", "skin"} <= set(preset_names())
    True
    """
    return sorted(_preset_files())


def preset(name: str) -> TransferFunction:
    """A built-in preset by name; an unknown name lists the ones there are.

    Examples
    --------
    >>> preset("lung").name
    'lung'
    """
    files = _preset_files()
    if name not in files:
        raise TransferFunctionError(f"no transfer-function preset {name!r}; presets: {', '.join(sorted(files))}")
    data = json.loads(files[name].read_text(encoding="utf-8"))
    return TransferFunction.from_json_dict(data, path=f"<preset {name}>")
