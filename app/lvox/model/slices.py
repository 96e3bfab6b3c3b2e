"""Axial, coronal and sagittal slices of a scan, their orientation labels, and the voxel under a pixel.

World coordinates of scans are patient LPS in mm (DICOM's convention): +x is the patient's left, +y
posterior, +z superior. Each view is shown as radiologists expect it: axial from the feet (patient
right on screen left, anterior up), coronal from the front, sagittal from the patient's left side
(anterior on screen left), superior up in both. A scan's voxel axes are matched to the nearest world
axes, so oblique acquisitions are shown along their own axes, labelled by the nearest direction."""

from __future__ import annotations

import numpy as np

VIEWS = ("axial", "coronal", "sagittal")
# view -> ((world axis, sign) to screen right, (world axis, sign) to screen down, world axis it slices)
_LAYOUT = {"axial": ((0, 1), (1, 1), 2), "coronal": ((0, 1), (2, -1), 1), "sagittal": ((1, 1), (2, -1), 0)}
_LETTERS = (("R", "L"), ("A", "P"), ("I", "S"))  # (negative, positive) for x, y, z


def direction_label(direction) -> str:
    """The anatomical letter of a world (LPS) direction: its largest component.

    Examples
    --------
    >>> direction_label([0.1, -0.9, 0.2])
    'A'
    """
    d = np.asarray(direction, float)
    axis = int(np.argmax(np.abs(d)))
    return _LETTERS[axis][1 if d[axis] > 0 else 0]


class SliceGeometry:
    """How a (nz, ny, nx) scan with ``world_from_voxel`` is cut into the three views.

    Examples
    --------
    >>> import numpy as np
    >>> g = SliceGeometry(np.diag([0.5, 0.5, 2.0, 1.0]), (10, 20, 30))
    >>> g.count("axial"), g.slice(np.zeros((10, 20, 30)), "axial", 3).shape
    (10, (20, 30))
    >>> g.labels("axial")
    {'left': 'R', 'right': 'L', 'top': 'A', 'bottom': 'P'}
    """

    def __init__(self, world_from_voxel: np.ndarray, shape_zyx: tuple[int, int, int]) -> None:
        m = np.asarray(world_from_voxel, float)[:3, :3]
        self.shape = tuple(int(s) for s in shape_zyx)
        self.spacing = np.linalg.norm(m, axis=0)  # along voxel i, j, k
        # For each world axis, the voxel axis (0: i, 1: j, 2: k) closest to it and its sign.
        unit = m / self.spacing
        order = np.argsort(-np.abs(unit), axis=None)
        taken_w, taken_v = set(), set()
        self._voxel_axis = [None, None, None]
        for flat in order:
            w, v = divmod(int(flat), 3)
            if w in taken_w or v in taken_v:
                continue
            taken_w.add(w)
            taken_v.add(v)
            self._voxel_axis[w] = (v, 1 if unit[w, v] >= 0 else -1)
        self._unit = unit

    def _axes(self, view: str):
        if view not in _LAYOUT:
            raise ValueError(f"unknown view {view!r}; views: {', '.join(VIEWS)}")
        (rw, rs), (dw, ds), sw = _LAYOUT[view]
        right = (self._voxel_axis[rw][0], rs * self._voxel_axis[rw][1])
        down = (self._voxel_axis[dw][0], ds * self._voxel_axis[dw][1])
        return right, down, self._voxel_axis[sw][0]

    def _size(self, voxel_axis: int) -> int:
        return self.shape[2 - voxel_axis]  # i is the array's last axis

    def count(self, view: str) -> int:
        """Number of slices of a view.

        Examples
        --------
        >>> SliceGeometry(np.eye(4), (4, 5, 6)).count("sagittal")
        6
        """
        return self._size(self._axes(view)[2])

    def slice(self, hu: np.ndarray, view: str, index: int) -> np.ndarray:
        """The 2D image of slice ``index`` (rows top to bottom, columns left to right on screen).

        Examples
        --------
        >>> hu = np.arange(8).reshape(2, 2, 2)
        >>> SliceGeometry(np.eye(4), (2, 2, 2)).slice(hu, "axial", 1).tolist()
        [[4, 5], [6, 7]]
        """
        (ra, rs), (da, ds), sa = self._axes(view)
        index = int(np.clip(index, 0, self.count(view) - 1))
        plane = np.take(hu, index, axis=2 - sa)
        # The plane's remaining array axes, in array order, correspond to the remaining voxel axes.
        remaining = [a for a in (2, 1, 0) if a != sa]  # voxel axes k, j, i minus the sliced one
        rows_axis, cols_axis = remaining.index(da), remaining.index(ra)
        image = np.transpose(plane, (rows_axis, cols_axis))
        if ds < 0:
            image = image[::-1]
        if rs < 0:
            image = image[:, ::-1]
        return image

    def pixel_mm(self, view: str) -> tuple[float, float]:
        """(row height, column width) of a slice pixel in mm, for a true-aspect display.

        Examples
        --------
        >>> SliceGeometry(np.diag([0.5, 0.5, 3.0, 1]), (2, 2, 2)).pixel_mm("coronal")
        (3.0, 0.5)
        """
        (ra, _), (da, _), _ = self._axes(view)
        return float(self.spacing[da]), float(self.spacing[ra])

    def voxel(self, view: str, index: int, row: int, col: int) -> tuple[int, int, int]:
        """The voxel (i, j, k) shown at (row, col) of slice ``index``.

        Examples
        --------
        >>> SliceGeometry(np.eye(4), (2, 3, 4)).voxel("axial", 1, 2, 3)
        (3, 2, 1)
        """
        (ra, rs), (da, ds), sa = self._axes(view)
        ijk = [0, 0, 0]
        ijk[sa] = int(index)
        ijk[da] = int(row) if ds > 0 else self._size(da) - 1 - int(row)
        ijk[ra] = int(col) if rs > 0 else self._size(ra) - 1 - int(col)
        return tuple(ijk)

    def locate(self, view: str, ijk) -> tuple[int, int, int]:
        """Where voxel (i, j, k) is in a view: (slice index, row, col); the inverse of :meth:`voxel`.

        Examples
        --------
        >>> g = SliceGeometry(np.eye(4), (2, 3, 4))
        >>> g.locate("sagittal", g.voxel("sagittal", 2, 1, 1))
        (2, 1, 1)
        """
        (ra, rs), (da, ds), sa = self._axes(view)
        row = ijk[da] if ds > 0 else self._size(da) - 1 - ijk[da]
        col = ijk[ra] if rs > 0 else self._size(ra) - 1 - ijk[ra]
        return int(ijk[sa]), int(row), int(col)

    def labels(self, view: str) -> dict[str, str]:
        """Anatomical letters at the four edges of a view, from the scan's own axes.

        Examples
        --------
        >>> SliceGeometry(np.eye(4), (2, 2, 2)).labels("sagittal")
        {'left': 'A', 'right': 'P', 'top': 'S', 'bottom': 'I'}
        """
        (ra, rs), (da, ds), _ = self._axes(view)
        right = rs * self._unit[:, ra]
        down = ds * self._unit[:, da]
        return {"left": direction_label(-right), "right": direction_label(right),
                "top": direction_label(-down), "bottom": direction_label(down)}
