"""Slice geometry against hand-made scans: orientation labels from world_from_voxel, the voxel
under a pixel and its inverse, true aspect; window/level presets and drags."""

from __future__ import annotations

import numpy as np
import pytest

from lvox.model.slices import VIEWS, SliceGeometry, direction_label
from lvox.model.windowing import WINDOW_PRESETS, drag_window, window_to_uint8


def _scan(shape=(5, 6, 7)):
    nz, ny, nx = shape
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return (100 * k + 10 * j + i).astype(np.int16)  # each voxel names itself


def test_axial_slice_is_the_k_plane_with_patient_right_on_screen_left():
    hu = _scan()
    g = SliceGeometry(np.diag([0.7, 0.7, 2.5, 1.0]), hu.shape)
    img = g.slice(hu, "axial", 3)
    assert img.shape == (6, 7)
    assert img[0, 0] == 300 and img[0, 6] == 306 and img[5, 0] == 350  # +i right, +j down
    assert g.labels("axial") == {"left": "R", "right": "L", "top": "A", "bottom": "P"}
    assert g.pixel_mm("axial") == pytest.approx((0.7, 0.7))
    assert g.pixel_mm("coronal") == pytest.approx((2.5, 0.7))


def test_coronal_and_sagittal_put_superior_up():
    hu = _scan()
    g = SliceGeometry(np.eye(4), hu.shape)
    cor = g.slice(hu, "coronal", 2)        # j = 2 plane: rows are k, top row the largest k
    assert cor.shape == (5, 7) and cor[0, 0] == 420 and cor[-1, 0] == 20
    sag = g.slice(hu, "sagittal", 4)       # i = 4 plane: columns are j (anterior on the left)
    assert sag.shape == (5, 6) and sag[0, 0] == 404 and sag[0, -1] == 454
    assert g.labels("coronal") == {"left": "R", "right": "L", "top": "S", "bottom": "I"}
    assert g.labels("sagittal") == {"left": "A", "right": "P", "top": "S", "bottom": "I"}


def test_a_flipped_axis_is_shown_the_right_way_round():
    """A scan stored feet-first (k runs inferior) and with i running to the patient's right."""
    hu = _scan()
    m = np.diag([-1.0, 1.0, -1.0, 1.0])
    g = SliceGeometry(m, hu.shape)
    ax = g.slice(hu, "axial", 0)
    assert ax[0, 0] == 6  # screen left is the patient's right: the largest i (+i is -x, to the right)
    assert g.labels("axial") == {"left": "R", "right": "L", "top": "A", "bottom": "P"}
    cor = g.slice(hu, "coronal", 0)
    assert cor[0, 6] == 0  # top row is superior: k = 0 (k runs inferior)


@pytest.mark.parametrize("view", VIEWS)
def test_voxel_and_locate_are_inverse(view):
    hu = _scan()
    for m in (np.eye(4), np.diag([-1.0, 1.0, -1.0, 1.0]), np.array(
            [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]], float)):
        g = SliceGeometry(m, hu.shape)
        index = g.count(view) // 2
        img = g.slice(hu, view, index)
        for row in range(img.shape[0]):
            for col in range(img.shape[1]):
                i, j, k = g.voxel(view, index, row, col)
                assert hu[k, j, i] == img[row, col]
                assert g.locate(view, (i, j, k)) == (index, row, col)


def test_oblique_directions_take_the_nearest_letter():
    assert direction_label([0.9, 0.3, 0.1]) == "L"
    assert direction_label([0.1, 0.2, -0.95]) == "I"


def test_window_presets_and_drag():
    assert set(WINDOW_PRESETS) == {"brain", "soft tissue", "bone", "lung"}
    w, l = WINDOW_PRESETS["bone"]
    out = window_to_uint8(np.array([l - w / 2 - 1, l, l + w / 2 + 1]), w, l)
    assert out.tolist() == [0, 128, 255]
    assert drag_window(10, 0, -100, 0) == (1.0, 0.0)  # the window never closes
