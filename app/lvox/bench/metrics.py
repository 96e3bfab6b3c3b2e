"""Error metrics against a reference image."""

from __future__ import annotations

import numpy as np


def relative_mse(image: np.ndarray, reference: np.ndarray, eps: float = 1e-2) -> float:
    """Mean of (x - ref)^2 / (ref^2 + eps) over pixels and channels (linear values).

    Examples
    --------
    >>> import numpy as np
    >>> ref = np.ones((2, 2, 3))
    >>> round(relative_mse(ref * 1.1, ref), 6)
    0.009901
    """
    diff = np.asarray(image, np.float64) - np.asarray(reference, np.float64)
    return float(np.mean(diff**2 / (np.asarray(reference, np.float64) ** 2 + eps)))


def time_to_error(times, errors, target: float) -> float:
    """Time at which an error ladder reaches ``target``, interpolated on log-log axes (MC error
    falls as 1/time, a straight line there); extrapolated from the last two rungs when needed.

    Examples
    --------
    >>> round(time_to_error([1, 2, 4], [0.4, 0.2, 0.1], 0.05), 6)
    8.0
    """
    t = np.log(np.asarray(times, float))
    e = np.log(np.asarray(errors, float))
    order = np.argsort(e)[::-1]  # decreasing error
    t, e = t[order], e[order]
    x = np.log(target)
    for i in range(len(e) - 1):
        if e[i] >= x >= e[i + 1]:
            f = (x - e[i]) / (e[i + 1] - e[i]) if e[i + 1] != e[i] else 0.0
            return float(np.exp(t[i] + f * (t[i + 1] - t[i])))
    i, j = (0, 1) if x > e[0] else (len(e) - 2, len(e) - 1)
    slope = (t[j] - t[i]) / (e[j] - e[i]) if e[j] != e[i] else -1.0
    return float(np.exp(t[j] + slope * (x - e[j])))


def flip(image: np.ndarray, reference: np.ndarray, *, exposure: float = 0.0, threshold: float = 0.1):
    """LDR FLIP of linear images shown at ``exposure`` stops (sRGB-encoded, clipped to [0, 1]):
    ``(mean FLIP, share of pixels with FLIP > threshold, error map)``. The share is lvox's analogue of
    the thesis' pdiff percentage. Needs the ``flip-evaluator`` package.

    Examples
    --------
    >>> import numpy as np
    >>> ref = np.full((8, 8, 3), 0.2, np.float32)
    >>> mean, share, _ = flip(ref, ref)
    >>> mean, share
    (0.0, 0.0)
    """
    try:
        import flip_evaluator
    except ImportError:
        from lvox.errors import LvoxError

        raise LvoxError("FLIP needs the flip-evaluator package: pip install 'lvox[bench]'") from None

    from lvox.io.image import to_display

    ref = np.ascontiguousarray(to_display(reference, exposure), np.float32)
    test = np.ascontiguousarray(to_display(image, exposure), np.float32)
    error_map, mean, _ = flip_evaluator.evaluate(ref, test, "LDR", inputsRGB=True, applyMagma=False)
    error_map = np.asarray(error_map, np.float32)
    if error_map.ndim == 3:
        error_map = error_map[..., 0]
    return float(mean), float((error_map > threshold).mean()), error_map


def hdr_flip(image: np.ndarray, reference: np.ndarray) -> float:
    """Mean HDR-FLIP of linear images: FLIP over the range of exposures the reference needs (its
    median to its maximum, ACES tone mapping), so that errors in highlights and shadows both count.

    flip-evaluator derives that range from the reference's median and maximum luminance and ends the
    process when the range is empty; references that are black, or black at the median (a few lit
    pixels), get an explicit range instead: 4 stops up from the exposure that maps the maximum to 1.

    Examples
    --------
    >>> import numpy as np
    >>> ref = np.full((8, 8, 3), 0.2, np.float32)
    >>> hdr_flip(ref, ref)
    0.0
    >>> hdr_flip(np.zeros_like(ref), np.zeros_like(ref))
    0.0
    """
    import flip_evaluator

    ref = np.ascontiguousarray(np.clip(np.nan_to_num(reference), 0.0, None), np.float32)
    test = np.ascontiguousarray(np.clip(np.nan_to_num(image), 0.0, None), np.float32)
    luminance = ref @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    peak = float(max(luminance.max(), (test @ np.array([0.2126, 0.7152, 0.0722], np.float32)).max()))
    if peak <= 0.0:
        return 0.0
    params = {}
    if float(np.median(luminance)) <= 0.0 or float(luminance.max()) <= float(np.median(luminance)):
        start = float(np.log2(1.0 / peak))
        params = {"startExposure": start, "stopExposure": start + 4.0, "numExposures": 5}
    _, mean, _ = flip_evaluator.evaluate(ref, test, "HDR", inputsRGB=False, applyMagma=False, parameters=params)
    return float(mean)
