"""Denoising a render with Intel Open Image Denoise (OIDN, through the optional ``pyoidn`` package).

A render setting of every integrator: ``denoise`` is ``none`` (the default: the image is exactly the
integrator's) or ``oidn``; ``denoise_guides`` says how the albedo and normal guides are used: ``raw``
passes them as they are; ``prefilter`` denoises them first with their own filters and tells the main
filter they are clean (OIDN's advice for noisy guides, such as those of camera rays that first
interact inside a medium at a random depth). Prefiltering is the better image for a given render, but
costs three filter runs instead of one: 0.87 s against 0.12 s at 320x240 on two cores, for FLIP 0.035
against 0.038 on the demo at 4 spp, where 16 spp and raw guides reach 0.026 in the same time. So
``raw`` is the default, and the app's final quality prefilters.

The denoiser runs on the CPU with the render's thread count; devices and filters are kept per thread
count and reused (building one costs more than running it on a small image).

Examples
--------
>>> DENOISE_SETTINGS["denoise"]["choices"]
['none', 'oidn']
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from lvox.errors import MissingPackageError, SettingsError

#: The settings every integrator takes on top of its own, in the form of ``integrator_settings``' specs.
DENOISE_SETTINGS: dict[str, dict[str, Any]] = {
    "denoise": {"default": "none", "type": "str", "choices": ["none", "oidn"], "range": None,
                "doc": "denoiser applied to the finished image (and to each progressive preview): none keeps the "
                       "integrator's image bit for bit; oidn is Intel Open Image Denoise guided by the albedo and "
                       "normal AOVs (pip install pyoidn); the noisy image stays as the AOV color_noisy"},
    "denoise_guides": {"default": "raw", "type": "str", "choices": ["raw", "prefilter"], "range": None,
                       "doc": "how oidn uses the albedo and normal guides: raw as they are, or prefilter (denoise "
                              "them first: a cleaner image where they are noisy, as in media, for 7x the denoise "
                              "time; raw by default because more samples buy more in that time)"},
}

INSTALL_HINT = "pip install pyoidn (or pip install 'lvox[denoise]')"


def split_settings(settings: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Splits render settings into (denoise settings, the integrator's own), checking the former.

    Examples
    --------
    >>> split_settings({"spp": 4, "denoise": "oidn"})
    ({'denoise': 'oidn', 'denoise_guides': 'raw'}, {'spp': 4})
    >>> split_settings({"denoise": "fast"})
    Traceback (most recent call last):
    ...
    lvox.errors.SettingsError: setting 'denoise' got 'fast'; choices: none, oidn
    """
    post = {k: spec["default"] for k, spec in DENOISE_SETTINGS.items()}
    own = {}
    for key, value in settings.items():
        if key not in DENOISE_SETTINGS:
            own[key] = value
            continue
        choices = DENOISE_SETTINGS[key]["choices"]
        if value not in choices:
            raise SettingsError(f"setting {key!r} got {value!r}; choices: {', '.join(choices)}")
        post[key] = value
    return post, own


def _pyoidn():
    try:
        import pyoidn
    except ImportError as e:
        raise MissingPackageError(f"denoise='oidn' needs Intel Open Image Denoise: {INSTALL_HINT} ({e})") from None
    return pyoidn


def require() -> None:
    """Raises :class:`~lvox.errors.MissingPackageError` (naming the package) when ``pyoidn`` is missing.

    Examples
    --------
    >>> require() if available() else None
    """
    _pyoidn()


def available() -> bool:
    """Whether ``denoise="oidn"`` can run here (the ``pyoidn`` package imports).

    Examples
    --------
    >>> available() in (True, False)
    True
    """
    try:
        _pyoidn()
    except MissingPackageError:
        return False
    return True


@dataclass
class _Filters:
    device: Any
    main: Any
    albedo: Any
    normal: Any


_LOCK = threading.Lock()  # one denoise at a time per process: filters hold their images between calls
_FILTERS: dict[int, _Filters] = {}


def _check(device, what: str) -> None:
    error = device.get_error()
    if error:
        raise RuntimeError(f"Open Image Denoise: {what}: {error}")


def _filters(threads: int) -> _Filters:
    pyoidn = _pyoidn()
    if threads not in _FILTERS:
        device = pyoidn.Device(pyoidn.OIDN_DEVICE_TYPE_CPU)
        device.set_int("numThreads", int(threads))  # 0: every core, like the render
        device.set_bool("setAffinity", False)  # do not pin threads that the render's workers share
        device.commit()
        _check(device, "device")
        made = [pyoidn.Filter(device, pyoidn.OIDN_FILTER_TYPE_RT) for _ in range(3)]
        _check(device, "filters")
        _FILTERS[threads] = _Filters(device, *made)
    return _FILTERS[threads]


def _clean(image: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Finite, clamped, contiguous float32: what OIDN accepts (NaN/Inf would spread over its kernel)."""
    out = np.nan_to_num(np.asarray(image, np.float32), nan=0.0, posinf=hi if np.isfinite(hi) else 0.0, neginf=lo)
    return np.ascontiguousarray(np.clip(out, lo, hi), dtype=np.float32)


def _run(flt, pyoidn, inputs: dict[str, np.ndarray], shape, *, hdr: bool | None, clean_aux: bool | None) -> np.ndarray:
    output = np.zeros(shape, np.float32)
    for name in (pyoidn.OIDN_IMAGE_COLOR, pyoidn.OIDN_IMAGE_ALBEDO, pyoidn.OIDN_IMAGE_NORMAL):
        if name in inputs:
            flt.set_image(name, inputs[name], pyoidn.OIDN_FORMAT_FLOAT3)
        else:
            flt.unset_image(name)  # never leave an earlier call's (freed) image bound
    flt.set_image(pyoidn.OIDN_IMAGE_OUTPUT, output, pyoidn.OIDN_FORMAT_FLOAT3)
    if hdr is not None:
        flt.set_bool("hdr", hdr)
    if clean_aux is not None:
        flt.set_bool("cleanAux", clean_aux)
    flt.set_quality(pyoidn.OIDN_QUALITY_HIGH)
    flt.commit()
    flt.execute()
    return output


def denoise_image(color: np.ndarray, albedo: np.ndarray | None = None, normal: np.ndarray | None = None, *,
                  emission: np.ndarray | None = None, prefilter: bool = False,
                  threads: int = 0) -> tuple[np.ndarray, float]:
    """The denoised HDR image (H x W x 3 float32, finite, >= 0) and the seconds it took.

    ``albedo`` and ``normal`` are the render's guides; with ``prefilter`` they are denoised first and the
    main filter is told they are clean. ``emission`` (the render's AOV of what the camera sees emit
    directly) is left out of the denoiser and added back: a light beside a dark wall is an edge of a
    hundredfold contrast that the filter would otherwise smear into the wall.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> noisy = (0.5 + 0.2 * rng.standard_normal((32, 32, 3))).clip(0).astype(np.float32)
    >>> clean, seconds = denoise_image(noisy, np.full_like(noisy, 0.5))  # doctest: +SKIP
    >>> float(np.abs(clean - 0.5).mean()) < float(np.abs(noisy - 0.5).mean())  # doctest: +SKIP
    True
    """
    pyoidn = _pyoidn()
    shape = color.shape
    if len(shape) != 3 or shape[2] != 3 or min(shape[:2]) < 1:
        raise SettingsError(f"denoise: expected an H x W x 3 image, got shape {shape}")
    start = time.perf_counter()
    color = _clean(color, 0.0, np.inf)
    direct = None
    if emission is not None:
        direct = np.minimum(_clean(emission, 0.0, np.inf), color)
        color = color - direct
    inputs = {pyoidn.OIDN_IMAGE_COLOR: color}
    guides = {}
    if albedo is not None:
        guides[pyoidn.OIDN_IMAGE_ALBEDO] = _clean(albedo, 0.0, 1.0)
    if normal is not None and albedo is not None:  # OIDN takes a normal only beside an albedo
        guides[pyoidn.OIDN_IMAGE_NORMAL] = _clean(normal, -1.0, 1.0)
    with _LOCK:
        f = _filters(int(threads))
        if prefilter:
            for name, flt in ((pyoidn.OIDN_IMAGE_ALBEDO, f.albedo), (pyoidn.OIDN_IMAGE_NORMAL, f.normal)):
                if name in guides:
                    guides[name] = _run(flt, pyoidn, {name: guides[name]}, shape, hdr=None, clean_aux=None)
                    _check(f.device, f"prefiltering the {name} guide")
        inputs.update(guides)
        out = _run(f.main, pyoidn, inputs, shape, hdr=True, clean_aux=bool(prefilter and guides))
        _check(f.device, "denoising")
    out = np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)
    np.maximum(out, 0.0, out=out)
    if direct is not None:
        out += direct
    return out, time.perf_counter() - start
