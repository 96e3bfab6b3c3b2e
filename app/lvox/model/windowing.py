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
