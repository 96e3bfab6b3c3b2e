"""numpy images to QImage (copied, so the array may change afterwards)."""

from __future__ import annotations

import numpy as np
from PySide6.QtGui import QImage


def to_qimage(image: np.ndarray) -> QImage:
    """A QImage of an (H, W) gray or (H, W, 3) RGB uint8 array.

    Examples
    --------
    >>> import numpy as np
    >>> to_qimage(np.zeros((2, 3), np.uint8)).size().toTuple()
    (3, 2)
    """
    a = np.ascontiguousarray(image, dtype=np.uint8)
    h, w = a.shape[:2]
    if a.ndim == 2:
        return QImage(a.data, w, h, w, QImage.Format.Format_Grayscale8).copy()
    if a.shape[2] != 3:
        raise ValueError(f"expected (H, W) or (H, W, 3), got {a.shape}")
    return QImage(a.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()
