"""Shared fixtures: tiny scenes built in code, fixed seeds."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng():
    """A numpy generator with a fixed seed (tests must be reproducible)."""
    return np.random.default_rng(20261213)


def homogeneous_medium_scene(*, sigma_t: float, albedo=(0.8, 0.8, 0.8), size=(16, 16, 16), spacing=(2.0, 2.0, 2.0),
                             world_from_voxel=None, extinction_color=(1.0, 1.0, 1.0)):
    """A core scene holding one homogeneous medium with extinction ``sigma_t`` [1/mm].

    The transfer function maps every HU to opacity 1 and the density scale to sigma_t, so the box
    [-0.5, n - 0.5] (voxel coordinates) has constant sigma_t (times ``extinction_color`` per channel).
    """
    from lvox import _core

    nx, ny, nz = size
    hu = np.zeros((nz, ny, nx), np.int16)
    tf = _core.TransferFunction(np.array([[-1000, 1.0], [1000, 1.0]], np.float32),
                                np.array([[0, *albedo]], np.float32), sigma_t,
                                extinction_color=list(extinction_color))
    if world_from_voxel is None:
        world_from_voxel = np.diag([*spacing, 1.0])
        world_from_voxel[:3, 3] = [-(n - 1) / 2 * s for n, s in zip(size, spacing)]
    scene = _core.Scene()
    scene.add_medium(hu, tf, world_from_voxel)
    return scene, world_from_voxel


@pytest.fixture(autouse=True, scope="session")
def _app_files_in_a_temporary_folder(tmp_path_factory):
    """The app's recent files, presets and recovery file go to a temporary folder, never the home."""
    import os

    folder = tmp_path_factory.mktemp("lvox-config")
    old = os.environ.get("LVOX_CONFIG_DIR")
    os.environ["LVOX_CONFIG_DIR"] = str(folder)
    yield folder
    if old is None:
        os.environ.pop("LVOX_CONFIG_DIR", None)
    else:
        os.environ["LVOX_CONFIG_DIR"] = old
