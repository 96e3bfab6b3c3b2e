"""Readers of pre-classified (sigma_t + albedo) and colour (RGB) volumes: .npz named arrays and VTK
images with named arrays round-trip through lvox.io.load; bad inputs are errors naming the file."""

from __future__ import annotations

import numpy as np
import pytest

from lvox.errors import LoadError
from lvox.io.load import load
from lvox.volume import LUMINANCE_WEIGHTS


def _grids(shape=(3, 4, 5)):
    rng = np.random.default_rng(5)
    sigma = rng.uniform(0.0, 0.2, shape).astype(np.float32)
    albedo = rng.uniform(0.0, 1.0, (*shape, 3)).astype(np.float32)
    return sigma, albedo


@pytest.mark.parametrize("name", ["sigma_t", "density"])
def test_npz_named_arrays_round_trip(tmp_path, name):
    sigma, albedo = _grids()
    m = np.diag([0.5, 0.75, 2.0, 1.0])
    m[:3, 3] = (10, -5, 3)
    path = tmp_path / "c.npz"
    np.savez_compressed(path, **{name: sigma, "albedo": albedo, "world_from_voxel": m})
    v = load(path)
    assert v.classified and v.hu.dtype == np.float32
    np.testing.assert_array_equal(v.hu, sigma)
    np.testing.assert_array_equal(v.albedo, albedo)
    np.testing.assert_array_equal(v.world_from_voxel, m)
    assert v.metadata["kind"] == "classified"


def test_npz_downsampling_keeps_the_scattering(tmp_path):
    sigma, albedo = _grids((4, 4, 4))
    path = tmp_path / "c.npz"
    np.savez(path, sigma_t=sigma, albedo=albedo)
    v = load(path, downsample=2)
    assert v.hu.shape == (2, 2, 2) and v.albedo.shape == (2, 2, 2, 3)
    assert float(v.hu[0, 0, 0]) == pytest.approx(float(sigma[:2, :2, :2].mean()), rel=1e-5)
    block = (albedo[:2, :2, :2] * sigma[:2, :2, :2, None]).sum(axis=(0, 1, 2)) / sigma[:2, :2, :2].sum()
    np.testing.assert_allclose(v.albedo[0, 0, 0], block, rtol=1e-5)
    assert v.world_from_voxel[0, 0] == 2.0


def test_npz_colour_volume(tmp_path):
    rgb = np.zeros((2, 2, 2, 3), np.uint8)
    rgb[0, 0, 0] = (255, 0, 0)
    rgb[1, 1, 1] = (255, 255, 255)
    path = tmp_path / "colour.npz"
    np.savez(path, rgb=rgb, spacing=[1, 1, 1])
    v = load(path)
    assert not v.classified
    assert v.albedo[0, 0, 0].tolist() == [1.0, 0.0, 0.0]
    assert float(v.hu[0, 0, 0]) == pytest.approx(LUMINANCE_WEIGHTS[0], rel=1e-6)
    assert float(v.hu[1, 1, 1]) == pytest.approx(1.0, rel=1e-6)
    rgb16 = (rgb.astype(np.uint16) * 257)
    np.savez(path, rgb=rgb16)
    np.testing.assert_allclose(load(path).albedo, v.albedo)


@pytest.mark.parametrize("arrays, message", [
    (lambda s, a: {"sigma_t": s}, r"no 'albedo' array"),
    (lambda s, a: {"albedo": a}, r"no 'sigma_t' \(or 'density'\)"),
    (lambda s, a: {"sigma_t": s, "albedo": a * 2.0}, r"'albedo' has values outside \[0, 1\]"),
    (lambda s, a: {"sigma_t": s - 1.0, "albedo": a}, r"'sigma_t' has negative values"),
    (lambda s, a: {"sigma_t": s, "albedo": a[:, :, :4]}, r"'albedo' has shape \(3, 4, 4, 3\), which does not match"),
    (lambda s, a: {"sigma_t": s, "albedo": a[..., :2]}, r"'albedo' has shape \(3, 4, 5, 2\)"),
    (lambda s, a: {"sigma_t": s, "density": s, "albedo": a}, r"both 'sigma_t' and 'density'"),
    (lambda s, a: {"rgb": a * 3.0}, r"array 'rgb': values must be within \[0, 1\]"),
    (lambda s, a: {"rgb": a, "albedo": a}, r"'rgb' \(a colour volume\) and 'albedo'"),
])
def test_npz_bad_inputs_name_the_file_and_the_problem(tmp_path, arrays, message):
    sigma, albedo = _grids()
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays(sigma, albedo))
    with pytest.raises(LoadError, match=message) as e:
        load(path)
    assert str(path) in str(e.value)


def test_the_hu_reader_points_to_the_classified_one(tmp_path):
    from lvox.io.formats import load_volume_file

    sigma, albedo = _grids()
    path = tmp_path / "c.npz"
    np.savez(path, sigma_t=sigma, albedo=albedo)
    with pytest.raises(LoadError, match=r"pre-classified or colour volume.*lvox.io.load"):
        load_volume_file(path)


pv = pytest.importorskip("pyvista")


def _vti(tmp_path, arrays, *, association="point", name="c.vti", spacing=(0.5, 1.0, 2.0), origin=(1.0, 2.0, 3.0)):
    shape = next(iter(arrays.values())).shape[:3]
    nz, ny, nx = shape
    dims = (nx, ny, nz) if association == "point" else (nx + 1, ny + 1, nz + 1)
    g = pv.ImageData(dimensions=dims, spacing=spacing, origin=origin)
    data = g.point_data if association == "point" else g.cell_data
    for key, a in arrays.items():
        data[key] = a.reshape(nz * ny * nx, -1) if a.ndim == 4 else a.reshape(-1)
    path = tmp_path / name
    g.save(path)
    return path


@pytest.mark.parametrize("association", ["point", "cell"])
def test_vti_named_arrays_round_trip(tmp_path, association):
    sigma, albedo = _grids()
    path = _vti(tmp_path, {"sigma_t": sigma, "albedo": albedo}, association=association)
    v = load(path)
    assert v.classified and v.metadata["association"] == association
    np.testing.assert_array_equal(v.hu, sigma)
    np.testing.assert_array_equal(v.albedo, albedo)
    assert v.spacing.tolist() == [0.5, 1.0, 2.0]


def test_vti_density_and_colour(tmp_path):
    sigma, albedo = _grids()
    v = load(_vti(tmp_path, {"density": sigma, "albedo": albedo}))
    np.testing.assert_array_equal(v.hu, sigma)
    rgb = (albedo * 255).astype(np.uint8)
    c = load(_vti(tmp_path, {"colors": rgb}, name="colour.vti"))
    assert not c.classified
    np.testing.assert_allclose(c.albedo, rgb / 255.0, rtol=1e-6)
    np.testing.assert_allclose(c.hu, (rgb / 255.0) @ np.asarray(LUMINANCE_WEIGHTS), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("arrays, message", [
    (lambda s, a: {"albedo": a}, r"no 'sigma_t' \(or 'density'\)"),
    (lambda s, a: {"sigma_t": s, "albedo": a * 2.0}, r"'albedo' has values outside \[0, 1\]"),
    (lambda s, a: {"sigma_t": s - 1.0, "albedo": a}, r"'sigma_t' has negative values"),
    (lambda s, a: {"sigma_t": s, "albedo": a[..., :2]}, r"'albedo' has 2 components per voxel, expected 3"),
    (lambda s, a: {"vel": a.astype(np.float32)}, r"has 3 components per voxel"),  # a vector field, not a colour
])
def test_vti_bad_inputs_name_the_file_and_the_problem(tmp_path, arrays, message):
    sigma, albedo = _grids()
    path = _vti(tmp_path, arrays(sigma, albedo))
    with pytest.raises(LoadError, match=message) as e:
        load(path)
    assert str(path) in str(e.value)


def test_files_that_are_not_pre_classified_read_as_they_always_did(tmp_path):
    # An archive with 'hu' is HU whatever else it holds; a VTK image whose one array is named
    # 'density' is a scalar volume (VTK's usual name), not half of a pre-classified pair.
    sigma, albedo = _grids()
    hu = (sigma * 1000).astype(np.int16)
    np.savez(tmp_path / "hu.npz", hu=hu, albedo=albedo, density=sigma)
    v = load(tmp_path / "hu.npz")
    assert not v.classified and v.albedo is None
    np.testing.assert_array_equal(v.hu, hu)
    d = load(_vti(tmp_path, {"density": sigma}, name="density.vti"))
    assert not d.classified and d.albedo is None
    np.testing.assert_allclose(d.hu, sigma)
