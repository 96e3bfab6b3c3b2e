"""Reading and writing rendered images (EXR, PNG, TIFF) with OpenImageIO.

Conventions
-----------
* In memory an image is an ``H x W x 3`` ``float32`` array of **linear Rec.709 RGB**
  (row 0 is the top of the picture).
* The file format is chosen from the extension, case-insensitively:

  ============  ===============================  ==========================
  extension     pixel data                       ``bits``
  ============  ===============================  ==========================
  ``.exr``      linear float32 (never half),     ``None`` or 32
                zip-compressed (lossless),
                RGB plus the AOVs
  ``.png``      display-referred: exposure,      8 (default) or 16
                then sRGB-encoded, RGB only
  ``.tif``,     as ``.png``                      16 (default) or 8
  ``.tiff``
  ============  ===============================  ==========================

* AOVs (extra render outputs, EXR only) are stored as extra channels:
  ``"alpha"`` -> ``A``; ``"depth"`` -> ``Z``; ``"normal"`` -> ``normal.X``,
  ``normal.Y``, ``normal.Z``; any other 3-channel AOV ``name`` ->
  ``name.R``, ``name.G``, ``name.B``; any other 1-channel AOV -> ``name.Y``; any
  other ``C``-channel AOV -> ``name.0`` ... ``name.{C-1}``. :func:`read_image`
  inverts this mapping (1-channel AOVs come back as ``H x W``).
* The display transform (:func:`to_display`) multiplies by ``2**exposure``, maps NaN
  to 0 and +Inf to 1, clips to [0, 1] and applies the piecewise sRGB curve
  (:func:`srgb_encode`). 8/16-bit files hold ``round(display * (2**bits - 1))``.
* Writes are atomic: the pixels go to a hidden temporary file in the destination
  directory (``.{stem}.tmp-{random}{suffix}``, which keeps the extension because
  OpenImageIO picks the format from it) which is then ``os.replace``-d onto the
  destination. On any failure the temporary file is removed and an existing
  destination is left untouched; the failure is an :class:`~lvox.errors.ImageWriteError`.

Examples
--------
>>> import tempfile, pathlib
>>> import numpy as np
>>> from lvox.io.image import write_image, read_image
>>> rgb = np.full((2, 3, 3), 0.18, dtype=np.float32)
>>> with tempfile.TemporaryDirectory() as d:
...     p = write_image(pathlib.Path(d) / "beauty.exr", rgb, aovs={"depth": np.ones((2, 3))})
...     back, aovs = read_image(p)
>>> bool(np.array_equal(back, rgb)), sorted(aovs)
(True, ['depth'])
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Callable, Mapping
from typing import NoReturn

import numpy as np
import OpenImageIO as oiio

from lvox.errors import ImageWriteError, LoadError
from lvox.atomic import atomic_destination
from lvox.io.files import regular_file
from lvox.io.memory import require_memory

__all__ = ["srgb_encode", "srgb_decode", "to_display", "write_image", "read_image"]

#: Allowed ``bits`` per extension; the first entry is the default.
_BITS = {
    ".exr": (32,),
    ".png": (8, 16),
    ".tif": (16, 8),
    ".tiff": (16, 8),
}
_ALLOWED_EXT = ", ".join(_BITS)

# Colour-space names as OpenImageIO 3 spells them (they are stored as metadata only;
# OpenImageIO never converts pixel values on its own here).
_CS_LINEAR = "lin_rec709_scene"
_CS_SRGB = "srgb_rec709_scene"

_SRGB_LIN_BREAK = 0.0031308  # linear-side breakpoint of the sRGB curve
# Encoded-side breakpoint. The standard quotes the rounded 0.04045; using the exact image
# of the linear breakpoint (0.040449936) makes srgb_decode the exact inverse of
# srgb_encode (the two differ only for codes in (0.040449936, 0.04045], by < 3e-8).
_SRGB_ENC_BREAK = 12.92 * _SRGB_LIN_BREAK


# --------------------------------------------------------------------------- sRGB


def _float_array(x) -> tuple[np.ndarray, np.dtype]:
    """Return ``x`` as float64 plus the floating dtype the result should have."""
    a = np.asarray(x)
    out_dtype = a.dtype if np.issubdtype(a.dtype, np.floating) else np.dtype(np.float64)
    return a.astype(np.float64, copy=False), out_dtype


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Apply the piecewise sRGB transfer function (linear -> encoded).

    ``12.92 * x`` for ``x <= 0.0031308``, else ``1.055 * x**(1/2.4) - 0.055``. The input
    is clipped to [0, 1] first; NaN propagates (use :func:`to_display` for images that
    may contain NaN or Inf).

    Parameters
    ----------
    linear : array_like
        Linear values, any shape.

    Returns
    -------
    numpy.ndarray
        Encoded values in [0, 1], same shape; same dtype for floating input, float64
        otherwise (computed in float64 either way).

    Examples
    --------
    >>> import numpy as np
    >>> from lvox.io.image import srgb_encode
    >>> np.round(srgb_encode(np.array([0.0, 0.18, 0.5, 1.0, 2.0])), 4)
    array([0.    , 0.4614, 0.7354, 1.    , 1.    ])
    """
    x, out_dtype = _float_array(linear)
    x = np.clip(x, 0.0, 1.0)
    with np.errstate(invalid="ignore"):
        y = np.where(
            x <= _SRGB_LIN_BREAK,
            12.92 * x,
            1.055 * np.power(np.maximum(x, _SRGB_LIN_BREAK), 1.0 / 2.4) - 0.055,
        )
    return y.astype(out_dtype, copy=False)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """Invert :func:`srgb_encode` (encoded -> linear).

    ``x / 12.92`` for ``x <= 12.92 * 0.0031308`` (the standard's rounded 0.04045),
    else ``((x + 0.055) / 1.055)**2.4``. The input is clipped to [0, 1] first; NaN
    propagates.

    Parameters
    ----------
    encoded : array_like
        sRGB-encoded values, any shape.

    Returns
    -------
    numpy.ndarray
        Linear values in [0, 1], same shape; same dtype for floating input, float64
        otherwise.

    Examples
    --------
    >>> import numpy as np
    >>> from lvox.io.image import srgb_decode, srgb_encode
    >>> float(np.round(srgb_decode(0.7353569830524495), 6))
    0.5
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> bool(np.allclose(srgb_decode(srgb_encode(x)), x))
    True
    """
    x, out_dtype = _float_array(encoded)
    x = np.clip(x, 0.0, 1.0)
    with np.errstate(invalid="ignore"):
        y = np.where(
            x <= _SRGB_ENC_BREAK,
            x / 12.92,
            np.power((np.maximum(x, _SRGB_ENC_BREAK) + 0.055) / 1.055, 2.4),
        )
    return y.astype(out_dtype, copy=False)


#: Exposures beyond this many stops map every pixel to black or white (and 2**x overflows near 1024).
MAX_EXPOSURE_STOPS = 64


def _check_exposure(exposure) -> float:
    if isinstance(exposure, (bool, np.bool_)) or not isinstance(
        exposure, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"exposure: got {exposure!r}, expected a finite number of stops")
    value = float(exposure)
    if not math.isfinite(value) or abs(value) > MAX_EXPOSURE_STOPS:
        raise ValueError(f"exposure: got {exposure!r}, expected a number of stops in "
                         f"[-{MAX_EXPOSURE_STOPS}, {MAX_EXPOSURE_STOPS}]")
    return value


def to_display(image: np.ndarray, exposure: float = 0.0) -> np.ndarray:
    """Map linear RGB to display values: ``srgb_encode(clip(image * 2**exposure))``.

    NaN becomes 0, +Inf becomes 1 and -Inf becomes 0, so non-finite pixels never
    propagate to the output.

    Parameters
    ----------
    image : array_like
        Linear Rec.709 values, any shape (typically ``H x W x 3``).
    exposure : float, default 0.0
        Exposure in stops; +1 doubles the linear values before encoding.

    Returns
    -------
    numpy.ndarray
        float32 array of the same shape with values in [0, 1].

    Raises
    ------
    ValueError
        If ``exposure`` is not a finite number.

    Examples
    --------
    >>> import numpy as np
    >>> from lvox.io.image import to_display
    >>> d = to_display(np.array([0.0, 0.5, np.nan, np.inf]))
    >>> d.dtype, [round(float(v), 4) for v in d]
    (dtype('float32'), [0.0, 0.7354, 0.0, 1.0])
    >>> bool(to_display(np.array([0.25]), exposure=1.0)[0] == to_display(np.array([0.5]))[0])
    True
    """
    stops = _check_exposure(exposure)
    x = np.asarray(image)
    if not (np.issubdtype(x.dtype, np.floating) or np.issubdtype(x.dtype, np.integer)
            or x.dtype == np.bool_):
        raise ValueError(f"image: got dtype {x.dtype}, expected a real numeric array")
    x = x.astype(np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        x *= 2.0**stops
    x = np.nan_to_num(x, nan=0.0, posinf=1.0, neginf=0.0)
    return srgb_encode(x).astype(np.float32)


# --------------------------------------------------------------------------- write


def _aov_channels(name: str, channels: int) -> list[str]:
    """EXR channel names of an AOV called ``name`` with ``channels`` channels."""
    if name == "alpha":
        return ["A"]
    if name == "depth":
        return ["Z"]
    if name == "normal":
        return ["normal.X", "normal.Y", "normal.Z"]
    if channels == 3:
        return [f"{name}.R", f"{name}.G", f"{name}.B"]
    if channels == 1:
        return [f"{name}.Y"]
    return [f"{name}.{i}" for i in range(channels)]


def _prepare_aovs(aovs, height: int, width: int, fail: Callable[[str], NoReturn]) -> tuple[list[str], list[np.ndarray]]:
    """Validate ``aovs``; return channel names and ``H x W x C`` float32 planes."""
    if not isinstance(aovs, Mapping):
        fail(f"aovs: got {type(aovs).__name__}, expected a dict of name -> array")
    names: list[str] = []
    planes: list[np.ndarray] = []
    for name, value in aovs.items():
        if not isinstance(name, str) or not name:
            fail(f"aovs: AOV name {name!r} is not a non-empty string")
        a = np.asarray(value)
        if not np.issubdtype(a.dtype, np.floating):
            fail(f"aovs[{name!r}]: got dtype {a.dtype}, expected a floating-point array "
                 "(float16, float32 or float64)")
        if a.ndim == 2:
            a = a[:, :, np.newaxis]
        if a.ndim != 3 or a.shape[2] < 1:
            fail(f"aovs[{name!r}]: got shape {a.shape}, expected (H, W) or (H, W, C)")
        if a.shape[:2] != (height, width):
            fail(f"aovs[{name!r}]: got H x W = {a.shape[0]} x {a.shape[1]}, "
                 f"expected the image's {height} x {width}")
        channels = a.shape[2]
        if name in ("alpha", "depth") and channels != 1:
            fail(f"aovs[{name!r}]: got {channels} channels, expected 1 (shape (H, W))")
        if name == "normal" and channels != 3:
            fail(f"aovs['normal']: got {channels} channels, expected 3 (shape (H, W, 3))")
        names += _aov_channels(name, channels)
        planes.append(a.astype(np.float32, copy=False))
    return names, planes


def _oiio_write(tmp: pathlib.Path, spec: "oiio.ImageSpec", pixels: np.ndarray) -> None:
    """Write ``pixels`` (H x W x C, matching ``spec``) to ``tmp``; raise on failure."""
    out = oiio.ImageOutput.create(str(tmp))
    if out is None:
        raise RuntimeError(oiio.geterror() or "no OpenImageIO writer for this extension")
    if not out.open(str(tmp), spec):
        raise RuntimeError(out.geterror() or oiio.geterror() or "ImageOutput.open failed")
    try:
        wrote = out.write_image(pixels)
        error = "" if wrote else (out.geterror() or oiio.geterror() or "write_image failed")
    finally:
        closed = out.close()  # runs even if write_image raised
    if error:
        raise RuntimeError(error)
    if not closed:
        raise RuntimeError(out.geterror() or oiio.geterror() or "ImageOutput.close failed")


def write_image(
    path: str | os.PathLike,
    image: np.ndarray,
    *,
    aovs: Mapping[str, np.ndarray] | None = None,
    exposure: float = 0.0,
    bits: int | None = None,
) -> pathlib.Path:
    """Write a linear RGB image (and, for EXR, its AOVs) atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination. The extension picks the format (case-insensitive): ``.exr``
        (linear float32, zip-compressed, RGB + AOVs), ``.png`` or ``.tif``/``.tiff``
        (exposure-scaled, sRGB-encoded, RGB only). Its directory must exist.
    image : numpy.ndarray
        ``H x W x 3`` float32 linear Rec.709 RGB.
    aovs : dict of str to numpy.ndarray, optional
        EXR only: extra outputs, each ``H x W`` or ``H x W x C`` floating-point (stored
        as float32). ``"alpha"`` and ``"depth"`` must have one channel (stored as ``A``
        and ``Z``), ``"normal"`` three (``normal.X/Y/Z``); any other name is stored as
        ``name.R/G/B`` (3 channels), ``name.Y`` (1) or ``name.0..C-1``. Passing AOVs
        for a PNG or TIFF is an error rather than a silent loss of data.
    exposure : float, default 0.0
        PNG/TIFF only: exposure in stops applied before sRGB encoding (see
        :func:`to_display`). EXR files always store the unscaled linear values.
    bits : int, optional
        Bits per channel: PNG 8 (default) or 16; TIFF 16 (default) or 8; EXR 32 (the
        default, full float). Integer outputs hold ``round(to_display(image) * (2**bits - 1))``
        (computed in float64, ties to even).

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    lvox.errors.ImageWriteError
        For an unsupported extension, bad ``bits`` or ``exposure``, a wrong image or AOV
        shape/dtype, an AOV whose ``H x W`` differs from the image's, a missing
        directory, or a failure while writing. The message names the file; an existing
        file at ``path`` is never changed when this is raised, and no temporary file is
        left behind.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from lvox.io.image import write_image
    >>> rgb = np.zeros((4, 8, 3), dtype=np.float32)
    >>> rgb[..., 0] = np.linspace(0.0, 1.0, 8, dtype=np.float32)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     png = write_image(pathlib.Path(d) / "preview.png", rgb, exposure=1.0)
    ...     exr = write_image(pathlib.Path(d) / "beauty.EXR", rgb,
    ...                       aovs={"alpha": np.ones((4, 8), np.float32)})
    ...     print(png.name, exr.name, sorted(p.name for p in pathlib.Path(d).iterdir()))
    preview.png beauty.EXR ['beauty.EXR', 'preview.png']
    """
    dest = pathlib.Path(path)

    def fail(message: str) -> NoReturn:
        raise ImageWriteError(message, path=dest)

    ext = dest.suffix.lower()
    if ext not in _BITS:
        fail(f"unsupported extension {dest.suffix!r}, expected one of {_ALLOWED_EXT} "
             "(case-insensitive)")
    allowed_bits = _BITS[ext]
    if bits is None:
        nbits = allowed_bits[0]
    elif (isinstance(bits, (int, np.integer)) and not isinstance(bits, (bool, np.bool_))
          and int(bits) in allowed_bits):
        nbits = int(bits)
    else:
        fail(f"bits: got {bits!r}, expected one of {sorted(allowed_bits)} "
             f"(or None for {allowed_bits[0]}) for {ext}")
    try:
        stops = _check_exposure(exposure)
    except ValueError as exc:
        fail(str(exc))

    if not isinstance(image, np.ndarray):
        fail(f"image: got {type(image).__name__}, expected a numpy.ndarray of shape "
             "(H, W, 3) and dtype float32")
    if image.dtype != np.float32:
        fail(f"image: got dtype {image.dtype}, expected float32")
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 1 or image.shape[1] < 1:
        fail(f"image: got shape {image.shape}, expected (H, W, 3) with H, W >= 1")
    height, width = image.shape[:2]

    if ext == ".exr":
        aov_names, aov_planes = ([], []) if aovs is None else _prepare_aovs(aovs, height, width, fail)
        channel_names = ["R", "G", "B"] + aov_names
        pixels = np.ascontiguousarray(np.concatenate([image] + aov_planes, axis=2), np.float32)
        spec = oiio.ImageSpec(width, height, len(channel_names), oiio.FLOAT)
        spec.channelnames = tuple(channel_names)
        # Assigning channelnames does not update the alpha/depth channel indices.
        spec.alpha_channel = channel_names.index("A") if "A" in channel_names else -1
        spec.z_channel = channel_names.index("Z") if "Z" in channel_names else -1
        spec.attribute("compression", "zip")
        spec.set_colorspace(_CS_LINEAR)
    else:
        if aovs:
            fail(f"aovs {sorted(map(str, aovs))} given, but {ext} stores RGB only; "
                 "write an .exr to keep AOVs")
        maxval = (1 << nbits) - 1
        dtype = np.uint8 if nbits == 8 else np.uint16
        display = to_display(image, stops).astype(np.float64)
        pixels = np.ascontiguousarray(np.rint(display * maxval).astype(dtype))
        spec = oiio.ImageSpec(width, height, 3, oiio.UINT8 if nbits == 8 else oiio.UINT16)
        spec.channelnames = ("R", "G", "B")
        spec.alpha_channel = -1
        spec.set_colorspace(_CS_SRGB)
        if ext != ".png":
            spec.attribute("compression", "zip")

    directory = dest.parent
    if not directory.is_dir():
        fail(f"directory {str(directory)!r} does not exist")
    if dest.is_dir():
        fail("is a directory")

    try:
        with atomic_destination(dest) as tmp:
            _oiio_write(tmp, spec, pixels)
    except ImageWriteError:
        raise
    except Exception as exc:
        raise ImageWriteError(f"could not write the image: {exc}", path=dest) from exc
    return dest


# --------------------------------------------------------------------------- read


_GROUP_ORDERS = (
    ("R", "G", "B"),
    ("X", "Y", "Z"),
    ("R", "G", "B", "A"),
    ("X", "Y"),
)


def _group_aovs(names: list[str], data: np.ndarray) -> dict[str, np.ndarray]:
    """Rebuild the AOV dict from EXR channel names (the inverse of :func:`write_image`)."""
    groups: dict[str, list[tuple[str, int]]] = {}
    aovs: dict[str, np.ndarray] = {}
    for index, channel in enumerate(names):
        if channel in ("R", "G", "B"):
            continue
        if channel == "A":
            aovs["alpha"] = data[:, :, index].copy()
        elif channel == "Z":
            aovs["depth"] = data[:, :, index].copy()
        elif "." in channel:
            layer, suffix = channel.rsplit(".", 1)
            groups.setdefault(layer, []).append((suffix, index))
        else:  # a bare channel written by someone else: keep it under its own name
            aovs[channel] = data[:, :, index].copy()
    for layer, members in groups.items():
        suffixes = [s for s, _ in members]
        lookup = dict(members)
        if suffixes == ["Y"]:
            aovs[layer] = data[:, :, lookup["Y"]].copy()
            continue
        order = None
        for candidate in _GROUP_ORDERS:
            if sorted(suffixes) == sorted(candidate):
                order = list(candidate)
                break
        if order is None and all(s.isdigit() for s in suffixes):
            order = sorted(suffixes, key=int)
        if order is None:
            order = suffixes  # file order
        aovs[layer] = np.ascontiguousarray(data[:, :, [lookup[s] for s in order]])
    return aovs


def read_image(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read an image written by :func:`write_image` (or any compatible file).

    Parameters
    ----------
    path : str or os.PathLike
        An ``.exr``, ``.png``, ``.tif`` or ``.tiff`` file (format detected from the
        file's contents by OpenImageIO).

    Returns
    -------
    image : numpy.ndarray
        ``H x W x 3`` float32. For EXR: the linear R, G, B channels exactly as stored.
        For 8/16-bit PNG/TIFF: the stored code values divided by 255 or 65535, i.e.
        values in [0, 1] that are **still sRGB-encoded** (apply :func:`srgb_decode`
        for linear values). A single-channel file is replicated to RGB; any alpha or
        extra channels of a PNG/TIFF are ignored (alpha is not premultiplied in).
    aovs : dict of str to numpy.ndarray
        EXR: the extra channels regrouped by name (``A`` -> ``"alpha"`` and ``Z`` ->
        ``"depth"`` as ``H x W``; ``normal.X/Y/Z`` -> ``"normal"`` ``H x W x 3``;
        ``name.R/G/B`` -> ``H x W x 3``; ``name.Y`` -> ``H x W``; ``name.0..C-1`` ->
        ``H x W x C``), all float32. Empty for PNG/TIFF. Only the first subimage
        (part) of a multi-part EXR is read.

    Raises
    ------
    lvox.errors.LoadError
        If the file is missing, unreadable, not a valid image, or an EXR without R, G
        and B channels. The message names the file.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from lvox.io.image import read_image, write_image
    >>> rgb = np.full((2, 2, 3), 0.5, dtype=np.float32)
    >>> normal = np.zeros((2, 2, 3), dtype=np.float32)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     exr, aovs = read_image(write_image(pathlib.Path(d) / "a.exr", rgb,
    ...                                        aovs={"normal": normal}))
    ...     png, _ = read_image(write_image(pathlib.Path(d) / "a.png", rgb))
    >>> exr[0, 0], sorted(aovs), aovs["normal"].shape
    (array([0.5, 0.5, 0.5], dtype=float32), ['normal'], (2, 2, 3))
    >>> png[0, 0] * 255  # round(srgb_encode(0.5) * 255) == 188
    array([188., 188., 188.], dtype=float32)
    """
    src = pathlib.Path(path)
    if not src.exists():
        raise LoadError("no such file", path=src)
    if src.is_dir():
        raise LoadError("is a directory, expected an image file", path=src)
    regular_file(src, what="image")
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # never premultiply PNG/TIFF colour
    inp = oiio.ImageInput.open(str(src), config)
    if inp is None:
        raise LoadError(f"cannot read the image: {oiio.geterror() or 'unknown error'}",
                        path=src)
    try:
        spec = inp.spec()
        fmt = inp.format_name()
        # The header's size, checked before the pixels are read: float32 data plus the RGB copy.
        require_memory(int(spec.width) * int(spec.height) * (int(spec.nchannels) + 3) * 4,
                       f"a {spec.width}x{spec.height} image of {spec.nchannels} channels", "use a smaller image",
                       path=src)
        data = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
        if data is None:
            raise LoadError(f"cannot read the pixels: {inp.geterror() or oiio.geterror()}",
                            path=src)
    finally:
        inp.close()
    data = np.asarray(data, dtype=np.float32)
    if data.ndim == 2:
        data = data[:, :, np.newaxis]
    names = list(spec.channelnames)

    if fmt == "openexr":
        try:
            rgb_index = [names.index(c) for c in ("R", "G", "B")]
        except ValueError:
            raise LoadError(f"EXR has channels {names}, expected at least R, G and B",
                            path=src) from None
        image = np.ascontiguousarray(data[:, :, rgb_index])
        return image, _group_aovs(names, data)

    if data.shape[2] >= 3:
        image = data[:, :, :3]
    elif data.shape[2] in (1, 2):  # grey (+ alpha)
        image = np.repeat(data[:, :, :1], 3, axis=2)
    else:  # pragma: no cover - OpenImageIO never returns zero channels
        raise LoadError(f"image has {data.shape[2]} channels", path=src)
    return np.ascontiguousarray(image, dtype=np.float32), {}


#: OpenImageIO's names of the formats that hold linear HDR radiance, with what users call them.
_HDR_FORMATS = {"openexr": "EXR", "hdr": "Radiance HDR"}


def read_environment_map(path: str | os.PathLike) -> np.ndarray:
    """Read a latitude-longitude environment map: linear RGB radiance, H x W x 3 float32.

    Only files that hold linear HDR values are taken (EXR, Radiance ``.hdr``, float TIFF or PFM): an
    8-bit PNG or JPEG is display-encoded and clipped at 1, so it would light the scene with the wrong
    radiance.

    Raises
    ------
    lvox.errors.LoadError
        If the file cannot be read, holds integer (display-encoded) pixels, or negative, NaN or infinite values
        (the message names the file and how many texels are bad).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_image(pathlib.Path(d) / "env.exr", np.full((4, 8, 3), 2.0, dtype=np.float32))
    ...     read_environment_map(p).shape
    (4, 8, 3)
    """
    src = pathlib.Path(path)
    if src.exists() and src.is_file():
        inp = oiio.ImageInput.open(str(src))
        fmt = floating = None
        if inp is not None:
            fmt = inp.format_name()
            floating = inp.spec().format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE)
            # The core keeps its own copy and a sampling distribution: about 40 bytes a texel more.
            require_memory(int(inp.spec().width) * int(inp.spec().height) * 40,
                           f"a {inp.spec().width}x{inp.spec().height} environment map", "use a smaller map", path=src)
            inp.close()
        # Float TIFF or PFM hold linear values as EXR does; 8/16-bit images are display-encoded.
        if fmt is not None and fmt not in _HDR_FORMATS and not floating:
            raise LoadError(f"an environment map must hold linear HDR radiance (EXR, Radiance HDR, or a float TIFF "
                            f"or PFM); this is an integer {fmt} file, whose values are display-encoded and clipped "
                            "at 1", path=src)
    image, _ = read_image(src)  # a float file's values come as stored (OpenImageIO converts no colour)
    bad = ~np.isfinite(image) | (image < 0)
    if bad.any():
        count = int(bad.any(axis=2).sum())
        raise LoadError(f"{count} of {image.shape[0] * image.shape[1]} texels hold negative, NaN or infinite "
                        f"radiance; an environment map's values must be finite and >= 0", path=src)
    return image
