"""Geometry of the Sponza-like atrium behind :func:`meshes.atrium`.

Layout (x along the length, z across, y up, centred on x = z = 0): two side
walls at z = +-W/2, a column row at z = +-0.3 W on each side, arched panels
resting on the capitals, a gallery slab on top of each arcade reaching the
wall, and banners hung from the gallery edge facing the nave. Everything but
the floor stays at |z| > 0.25 W, which keeps the centre free.

One integer ``s`` (segments around a column) drives every tessellation; the
triangle count is a closed-form function of it, so the generator picks the
``s`` whose count is nearest the target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._primitives import PartBuilder, grid, lathe, strip

FLOOR_ALBEDO = (0.62, 0.58, 0.52)
WALL_ALBEDO = (0.72, 0.68, 0.60)
COLUMN_ALBEDO = (0.78, 0.75, 0.68)
ARCH_ALBEDO = (0.74, 0.71, 0.64)
GALLERY_ALBEDO = (0.70, 0.66, 0.58)
BANNER_ALBEDO = (0.65, 0.08, 0.06)

TOLERANCE = 0.15
_MIN_SEGMENTS = 6
_MAX_SEGMENTS = 4096


@dataclass(frozen=True)
class Layout:
    """Dimensions (mm) of the atrium derived from its overall size."""

    length: float
    width: float
    height: float

    @property
    def n_columns(self):  # per row; bays about 0.32 height wide look Romanesque
        span = 0.8 * self.length
        return max(2, round(span / (0.32 * self.height)) + 1)

    @property
    def column_x(self):
        return np.linspace(-0.4 * self.length, 0.4 * self.length, self.n_columns)

    @property
    def pitch(self):
        return 0.8 * self.length / (self.n_columns - 1)

    @property
    def row_z(self):
        return 0.3 * self.width

    @property
    def shaft_radius(self):
        return min(0.03 * self.width, 0.12 * self.pitch)

    @property
    def spring(self):  # top of the capitals, where the arches start
        return 0.42 * self.height

    @property
    def arch_radius(self):
        return min(self.pitch / 2.0 - self.shaft_radius, 0.3 * self.height)

    @property
    def arch_depth(self):  # along z; its corners stay over the capital
        return 2.0 * self.shaft_radius

    @property
    def panel_top(self):
        return self.spring + self.arch_radius + 0.06 * self.height

    @property
    def gallery_thickness(self):
        return 0.03 * self.height

    @property
    def n_bays(self):
        return self.n_columns - 1

    @property
    def n_banners(self):  # every other bay, both rows
        return 2 * ((self.n_bays + 1) // 2)


@dataclass(frozen=True)
class Tessellation:
    """Segment counts derived from ``segments`` (around a column)."""

    layout: Layout
    segments: int

    @property
    def shaft_rings(self):  # roughly square quads on the shaft
        lay = self.layout
        shaft_height = 0.86 * lay.spring
        return max(1, round(self.segments * shaft_height / (2 * math.pi * lay.shaft_radius)))

    @property
    def arch_segments(self):  # same edge length on the arch as on the shaft
        lay = self.layout
        return max(3, round(self.segments * lay.arch_radius / (2.0 * lay.shaft_radius)))

    @property
    def grid_cells(self):  # floor is 2g x g cells, walls 2g x g, gallery 2g x 1
        return max(1, round(self.segments / 3))

    @property
    def banner_cells(self):
        return max(1, round(self.segments / 8)), max(2, round(self.segments / 4))

    def triangle_count(self):
        """Exact number of triangles :func:`build_atrium` makes with these counts."""
        lay, s = self.layout, self.segments
        g = self.grid_cells
        bx, by = self.banner_cells
        columns = 2 * lay.n_columns * (2 * s * self.shaft_rings + 9 * s)
        arches = 2 * lay.n_bays * (6 * self.arch_segments + 4) + 8
        floor_and_walls = 3 * 4 * g * g
        gallery = 2 * (12 * g + 4)
        banners = lay.n_banners * 2 * bx * by
        return columns + arches + floor_and_walls + gallery + banners


def _plan(target, layout):
    best = None
    for s in range(_MIN_SEGMENTS, _MAX_SEGMENTS + 1):
        tess = Tessellation(layout, s)
        count = tess.triangle_count()
        if best is None or abs(count - target) < abs(best[1] - target):
            best = (tess, count)
        if count > target:
            break
    tess, count = best
    if abs(count - target) > TOLERANCE * target:
        raise ValueError(
            f"target_triangles must be within {TOLERANCE:.0%} of a buildable count for "
            f"this atrium size; got {target!r}, the nearest is {count} "
            f"(the coarsest is {Tessellation(layout, _MIN_SEGMENTS).triangle_count()})"
        )
    return tess


def _column(tess, x, z):
    """Base, tapering shaft with a slight bulge (entasis), echinus and abacus."""
    lay = tess.layout
    r, top = lay.shaft_radius, lay.spring
    base_h, shaft_top, echinus_top = 0.05 * top, 0.91 * top, 0.96 * top
    t = np.linspace(0.0, 1.0, tess.shaft_rings + 1)
    shaft_r = r * (1.0 - 0.12 * t + 0.05 * np.sin(np.pi * t))
    shaft_y = base_h + t * (shaft_top - base_h)
    radii = [1.45 * r, 1.45 * r, *shaft_r, 1.5 * r, 1.5 * r, 0.0]
    heights = [0.0, base_h, *shaft_y, echinus_top, top, top]
    return lathe(radii, heights, tess.segments, (x, 0.0, z))


def _arc_angles(n, corner):
    """``n`` arc segments from 0 to pi with the two rectangle corner angles as nodes."""
    side = max(1, min(round(n * corner / math.pi), (n - 1) // 2))
    middle = n - 2 * side
    return np.concatenate(
        [
            np.linspace(0.0, corner, side + 1),
            np.linspace(corner, math.pi - corner, middle + 1)[1:],
            np.linspace(math.pi - corner, math.pi, side + 1)[1:],
        ]
    )


def _bay_outline(tess, x_mid):
    """Arc points (intrados) and matching points on the panel's outer edge, in (x, y)."""
    lay = tess.layout
    half, rise, rho = lay.pitch / 2.0, lay.panel_top - lay.spring, lay.arch_radius
    corner = math.atan2(rise, half)
    theta = _arc_angles(tess.arch_segments, corner)
    cos, sin = np.cos(theta), np.sin(theta)
    arc = np.stack([x_mid + rho * cos, lay.spring + rho * sin], 1)
    # Where the ray from the arch centre meets the rectangle (sides, then top).
    reach = np.minimum(
        np.divide(half, np.abs(cos), out=np.full_like(cos, np.inf), where=cos != 0),
        np.divide(rise, sin, out=np.full_like(sin, np.inf), where=sin > 0),
    )
    edge = np.stack([x_mid + reach * cos, lay.spring + reach * sin], 1)
    # Snap the corners exactly (the min above is exact only up to rounding).
    edge[:, 0] = np.clip(edge[:, 0], x_mid - half, x_mid + half)
    edge[:, 1] = np.clip(edge[:, 1], lay.spring, lay.panel_top)
    return arc, edge


def _at_z(points, z):
    return np.column_stack([points, np.full(len(points), z)])


def _arcade(part, tess, z_row):
    """Arched panels between neighbouring columns of one row."""
    lay = tess.layout
    h, half, rho = lay.arch_depth / 2.0, lay.pitch / 2.0, lay.arch_radius
    y0, rise = lay.spring, lay.panel_top - lay.spring
    xs = lay.column_x
    for x_left, x_right in zip(xs[:-1], xs[1:]):
        x_mid = 0.5 * (x_left + x_right)
        arc, edge = _bay_outline(tess, x_mid)
        # Faces at z_row +- h, normals +z and -z.
        part.add(strip(_at_z(arc, z_row + h), _at_z(edge, z_row + h)))
        part.add(strip(_at_z(arc, z_row - h), _at_z(edge, z_row - h)), flip=True)
        # Intrados, facing the opening.
        part.add(strip(_at_z(arc, z_row - h), _at_z(arc, z_row + h)))
        # Undersides resting on the capitals, facing down.
        foot = half - rho
        for x_from in (x_mid + rho, x_mid - half):
            part.add(grid((x_from, y0, z_row - h), (foot, 0, 0), (0, 0, 2 * h), 1, 1))
    # The two ends of the arcade (the top is covered by the gallery).
    part.add(grid((xs[0], y0, z_row - h), (0, 0, 2 * h), (0, rise, 0), 1, 1))
    part.add(grid((xs[-1], y0, z_row - h), (0, rise, 0), (0, 0, 2 * h), 1, 1))


def _gallery(part, tess, side):
    """Slab on top of one arcade, reaching the side wall (side = +1 or -1)."""
    lay = tess.layout
    g, length = tess.grid_cells, lay.length
    x0 = -length / 2.0
    y0, y1 = lay.panel_top, lay.panel_top + lay.gallery_thickness
    z_in, z_out = side * (lay.row_z - lay.arch_depth / 2.0), side * lay.width / 2.0
    z_lo, z_hi = min(z_in, z_out), max(z_in, z_out)
    dz, dy = z_hi - z_lo, y1 - y0
    part.add(grid((x0, y1, z_lo), (0, 0, dz), (length, 0, 0), 1, 2 * g))  # top, +y
    part.add(grid((x0, y0, z_lo), (length, 0, 0), (0, 0, dz), 2 * g, 1))  # soffit, -y
    edge = grid((x0, y0, z_in), (length, 0, 0), (0, dy, 0), 2 * g, 1)  # +z
    part.add(edge, flip=side > 0)  # the edge faces the nave
    part.add(grid((x0, y0, z_lo), (0, 0, dz), (0, dy, 0), 1, 1))  # end, -x
    part.add(grid((-x0, y0, z_lo), (0, dy, 0), (0, 0, dz), 1, 1))  # end, +x


def _banners(part, tess, side):
    """Cloth hung from the gallery edge in front of every other bay."""
    lay = tess.layout
    bx, by = tess.banner_cells
    z = side * (lay.row_z - lay.arch_depth / 2.0 - 0.2 * lay.shaft_radius)
    y_low, y_high = 0.55 * lay.spring, lay.panel_top
    wide = 0.6 * lay.pitch
    xs = lay.column_x
    for bay in range(0, lay.n_bays, 2):
        x_from = 0.5 * (xs[bay] + xs[bay + 1]) - wide / 2.0
        cloth = grid((x_from, y_low, z), (wide, 0, 0), (0, y_high - y_low, 0), bx, by)  # +z
        part.add(cloth, flip=side > 0)


def build_atrium(target, length, width, height):
    """Build the atrium parts with about ``target`` triangles (arguments checked)."""
    lay = Layout(length, width, height)
    tess = _plan(target, lay)
    g = tess.grid_cells
    x0, z0 = -length / 2.0, -width / 2.0

    floor = PartBuilder(FLOOR_ALBEDO)
    floor.add(grid((x0, 0, z0), (0, 0, width), (length, 0, 0), g, 2 * g))

    walls = PartBuilder(WALL_ALBEDO)
    walls.add(grid((x0, 0, z0), (length, 0, 0), (0, height, 0), 2 * g, g))  # +z
    walls.add(grid((x0, 0, -z0), (0, height, 0), (length, 0, 0), g, 2 * g))  # -z

    columns = PartBuilder(COLUMN_ALBEDO)
    arches = PartBuilder(ARCH_ALBEDO)
    gallery = PartBuilder(GALLERY_ALBEDO)
    banners = PartBuilder(BANNER_ALBEDO)
    for side in (-1.0, 1.0):
        for x in lay.column_x:
            columns.add(_column(tess, x, side * lay.row_z))
        _arcade(arches, tess, side * lay.row_z)
        _gallery(gallery, tess, side)
        _banners(banners, tess, side)

    return {
        "floor": floor.build(),
        "walls": walls.build(),
        "columns": columns.build(),
        "arches": arches.build(),
        "gallery": gallery.build(),
        "banners": banners.build(),
    }
