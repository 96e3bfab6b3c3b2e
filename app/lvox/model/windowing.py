"""CT window/level: the HU range shown from black to white, and the usual presets."""

from __future__ import annotations

import numpy as np

#: (window width, level) in HU, as radiology viewers name them.
WINDOW_PRESETS: dict[str, tuple[float, float]] = {
    "brain": (80.0, 40.0),
    "soft tissue": (400.0, 40.0),
    "bone": (1800.0, 400.0),
    "lung": (1500.0, -600.0),
}


def window_to_uint8(hu: np.ndarray, window: float, level: float) -> np.ndarray:
    """Maps HU linearly from ``level - window/2`` (black) to ``level + window/2`` (white).

    Examples
    --------
    >>> import numpy as np
    >>> window_to_uint8(np.array([-1000, 40, 2000]), 400, 40).tolist()
    [0, 128, 255]
    """
    window = max(float(window), 1.0)
    low = float(level) - window / 2.0
    scaled = (np.asarray(hu, np.float32) - low) * (255.0 / window)
    return np.clip(scaled + 0.5, 0.0, 255.0).astype(np.uint8)


def drag_window(window: float, level: float, dx: float, dy: float, hu_per_pixel: float = 4.0) -> tuple[float, float]:
    """Window/level after a mouse drag of (dx, dy) pixels: right widens the window, down raises the level
    (the convention of most CT viewers).

    Examples
    --------
    >>> drag_window(400, 40, 10, -5)
    (440.0, 20.0)
    """
    return max(1.0, window + hu_per_pixel * dx), level + hu_per_pixel * dy


#: Voxels at or below this HU are air (and outside-the-scan padding) for :func:`auto_window`.
AUTO_AIR_HU = -900.0
#: Percentiles of the non-air voxels that :func:`auto_window` maps to black and white.
AUTO_PERCENTILES = (2.0, 98.0)


def auto_window(hu: np.ndarray, air_hu: float = AUTO_AIR_HU, percentiles: tuple[float, float] = AUTO_PERCENTILES,
                max_samples: int = 1_000_000) -> tuple[float, float]:
    """(window, level) from the scan's value histogram: the window spans the 2nd to 98th percentile of the
    voxels above ``air_hu`` (air would otherwise take most of the histogram of a CT), rounded to whole HU.

    Robust percentiles ignore the few very dense voxels (metal, noise) that a min-max window would follow.
    Where no voxel is above ``air_hu`` (a scan that is not in HU, or all air) all voxels count. Large scans
    are read at a fixed stride, ``max_samples`` voxels at most, so the answer is deterministic and quick.

    Examples
    --------
    >>> import numpy as np
    >>> hu = np.concatenate([np.full(5000, -1000), np.arange(0, 1001)])  # air, and tissue 0..1000 HU
    >>> auto_window(hu)
    (960.0, 500.0)
    >>> auto_window(np.full((2, 2, 2), 40))  # one value: the narrowest window at it
    (1.0, 40.0)
    """
    from lvox.model.value_range import subsample

    if np.asarray(hu).size == 0:
        return WINDOW_PRESETS["soft tissue"]
    values = subsample(hu, int(max_samples))  # a stride coprime with the slice: no aliasing with columns
    if values.size == 0:
        return WINDOW_PRESETS["soft tissue"]
    tissue = values[values > air_hu]
    if tissue.size:
        values = tissue
    low, high = np.percentile(values.astype(np.float64), percentiles)
    window = max(1.0, float(np.round(high - low)))
    return window, float(np.round((low + high) / 2.0))
