"""Shared fixtures: tiny scenes built in code, fixed seeds."""

from __future__ import annotations

import os

import numpy as np
import pytest

# Every test that makes the app's 3D view (the window tests, and the gui modules' docstring examples)
# gets the Qt-composited one (pyvistaqt's QOpenGLWidget). The app's native VTK window keeps an X
# connection of VTK's own that outlives pytest-xvfb's server, which stops before the interpreter
# exits; Xlib then ends the run with a fatal I/O error or a crash. tests/gui/test_native_view.py
# runs the native view in a child process that exits before its server.
os.environ.setdefault("LVOX_PREVIEW_WIDGET", "opengl")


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


def assert_mc_agrees_with_mitsuba(scene, *, spp: int = 256, seeds: int = 4, max_depth: int = 2) -> None:
    """lvox's ``mc`` and Mitsuba 3's volpath (scalar_rgb) on the same scene, ``seeds`` renders each: the
    means agree within 1 % and 5 sigma, the pixels within both estimators' noise, each colour within 2 %.
    Pixels brighter than 2 (a light's own, whose edge coverage is noise of another kind) are left out."""
    import lvox
    from lvox.bench.mitsuba_peer import render_mitsuba

    def mean_and_variance(images):
        x = np.stack(images)
        return x.mean(axis=0), x.var(axis=0, ddof=1) / len(images)

    ma, va = mean_and_variance([lvox.render(scene, "mc", spp=spp, max_depth=max_depth, seed=k).image
                                for k in range(seeds)])
    mb, vb = mean_and_variance([render_mitsuba(scene, spp=spp, max_depth=max_depth, seed=k, variant="scalar_rgb")
                                for k in range(seeds)])
    assert ma.shape == mb.shape
    mask = (ma < 2) & (mb < 2)
    rel = ma[mask].mean() / mb[mask].mean() - 1
    sigma_rel = np.sqrt(va[mask].sum() + vb[mask].sum()) / mask.sum() / mb[mask].mean()
    assert abs(rel) < 0.01, (rel, sigma_rel)
    assert abs(rel) < 5 * sigma_rel + 1e-3, (rel, sigma_rel)
    z = (ma - mb)[mask] / np.sqrt(va[mask] + vb[mask] + 1e-12)
    assert np.abs(z).mean() < 1.0, np.abs(z).mean()
    assert (np.abs(z) > 5).mean() < 0.01
    for c in range(3):
        assert ma[..., c][mask[..., c]].mean() == pytest.approx(mb[..., c][mask[..., c]].mean(), rel=0.02)

