"""Colour volumes (an RGB grid: the colour as albedo, its luminance classified) and pre-classified pairs
(NAME.sigma_t + NAME.albedo) in NRRD and NIfTI files, read through lvox.io.load; placement as the scalar
readers'; bad inputs are errors naming the file and the problem; a red colour NRRD renders red."""

from __future__ import annotations

import numpy as np
import pytest

from lvox.errors import LoadError
from lvox.io.load import load
from lvox.volume import LUMINANCE_WEIGHTS

nrrd = pytest.importorskip("nrrd")
nib = pytest.importorskip("nibabel")

NAN = np.nan
RGB_KINDS = ["RGB-color", "domain", "domain", "domain"]
# A sheared, RAS-space placement: the scalar reader flips x and y into LPS.
DIRECTIONS = [[0.5, 0.0, 0.0], [0.1, 0.75, 0.0], [0.0, 0.0, 2.0]]
ORIGIN = [10.0, -5.0, 3.0]


def _rgb(shape=(3, 4, 5), dtype=np.uint8, seed=2):
    """A random colour grid (nz, ny, nx, 3)."""
    rng = np.random.default_rng(seed)
    if np.dtype(dtype).kind == "u":
        return rng.integers(0, np.iinfo(dtype).max, (*shape, 3), endpoint=True).astype(dtype)
    return rng.uniform(0.0, 1.0, (*shape, 3)).astype(dtype)


def _luminance(albedo):
    return albedo @ np.asarray(LUMINANCE_WEIGHTS, np.float32)


def _expected(rgb):
    return rgb.astype(np.float32) / np.iinfo(rgb.dtype).max if rgb.dtype.kind == "u" else rgb.astype(np.float32)


# ---------------------------------------------------------------------------------------------- NRRD

def _write_nrrd(path, rgb, *, kinds=RGB_KINDS, encoding="gzip", placed=True, samples_first=None):
    """``rgb`` (nz, ny, nx, c) as a 4-axis NRRD, samples first (x fastest after them)."""
    data = np.transpose(rgb, (3, 2, 1, 0)) if samples_first is None else samples_first
    header = {"encoding": encoding}
    if kinds is not None:
        header["kinds"] = kinds
    if placed:
        header.update({"space": "right-anterior-superior", "space origin": ORIGIN,
                       "space directions": np.array([[NAN] * 3, *DIRECTIONS])})
    nrrd.write(str(path), data, header)
    return path


def _scalar_nrrd(path, shape):
    nz, ny, nx = shape
    nrrd.write(str(path), np.zeros((nx, ny, nz), np.int16),
               {"space": "right-anterior-superior", "space origin": ORIGIN, "space directions": np.array(DIRECTIONS)})
    return path


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64])
@pytest.mark.parametrize("encoding", ["raw", "gzip", "ascii"])
def test_nrrd_colour_volume(tmp_path, dtype, encoding):
    rgb = _rgb(dtype=dtype)
    v = load(_write_nrrd(tmp_path / "c.nrrd", rgb, encoding=encoding))
    assert not v.classified and v.hu.dtype == np.float32 and v.hu.shape == (3, 4, 5)
    np.testing.assert_allclose(v.albedo, _expected(rgb), rtol=1e-6)
    np.testing.assert_allclose(v.hu, _luminance(v.albedo), rtol=1e-5, atol=1e-6)
    scalar = load(_scalar_nrrd(tmp_path / "s.nrrd", rgb.shape[:3]))
    np.testing.assert_array_equal(v.world_from_voxel, scalar.world_from_voxel)
    assert v.metadata["kind"] == "colour" and v.metadata["format"] == "nrrd" and v.metadata["space"]


@pytest.mark.parametrize("kinds", [["3-color", "domain", "domain", "domain"], ["vector", "space", "space", "space"],
                                   None, ["none", "domain", "domain", "domain"]])
def test_nrrd_colour_kinds(tmp_path, kinds):
    rgb = _rgb()
    v = load(_write_nrrd(tmp_path / "c.nrrd", rgb, kinds=kinds))  # without kinds: 'space directions' none first
    np.testing.assert_allclose(v.albedo, rgb / 255.0, rtol=1e-6)


def test_nrrd_detached_header_and_downsampling(tmp_path):
    rgb = _rgb((4, 4, 4))
    path = tmp_path / "c.nhdr"
    nrrd.write(str(path), np.transpose(rgb, (3, 2, 1, 0)), {"kinds": RGB_KINDS, "spacings": [NAN, 1.0, 1.0, 1.0]},
               detached_header=True)
    v = load(path, downsample=2)
    assert v.hu.shape == (2, 2, 2) and v.albedo.shape == (2, 2, 2, 3) and v.world_from_voxel[0, 0] == 2.0
    np.testing.assert_allclose(v.albedo[0, 0, 0], (rgb[:2, :2, :2] / 255.0).mean(axis=(0, 1, 2)), rtol=1e-5)


def test_the_nrrd_hu_reader_points_to_lvox_io_load(tmp_path):
    from lvox.io.formats import load_volume_file

    path = _write_nrrd(tmp_path / "c.nrrd", _rgb())
    with pytest.raises(LoadError, match=r"non-spatial axes \[0\].*colour volume.*lvox.io.load"):
        load_volume_file(path)


@pytest.mark.parametrize("make, message", [
    (lambda: dict(rgb=np.zeros((2, 2, 2, 4), np.uint8), kinds=["RGBA-color", "domain", "domain", "domain"]),
     r"4 samples per voxel.*4-component \(RGBA\) colour volumes are not supported"),
    (lambda: dict(rgb=np.zeros((2, 2, 2, 4), np.uint8), kinds=None),
     r"4-component \(RGBA\) colour volumes are not supported"),
    (lambda: dict(rgb=np.zeros((2, 2, 2, 2), np.uint8), kinds=RGB_KINDS), r"2 samples per voxel.*needs 3 \(RGB\)"),
    (lambda: dict(rgb=np.full((2, 2, 2, 3), 1.5, np.float32), kinds=RGB_KINDS),
     r"values must be within \[0, 1\] \(found 1.5 to 1.5\)"),
    (lambda: dict(rgb=np.full((2, 2, 2, 3), NAN, np.float32), kinds=RGB_KINDS), r"NaN or infinite"),
    (lambda: dict(rgb=np.zeros((2, 2, 2, 3), np.int16), kinds=RGB_KINDS), r"signed integer colours"),
    (lambda: dict(rgb=np.zeros((2, 2, 2, 3), np.uint8), kinds=["HSV-color", "domain", "domain", "domain"]),
     r"'HSV-color': lvox reads RGB colours only"),
])
def test_nrrd_bad_colour_volumes_name_the_file_and_the_problem(tmp_path, make, message):
    path = _write_nrrd(tmp_path / "bad.nrrd", **make())
    with pytest.raises(LoadError, match=message) as e:
        load(path)
    assert str(path) in str(e.value)


def test_nrrd_pre_classified_pair(tmp_path):
    rng = np.random.default_rng(4)
    sigma = rng.uniform(0.0, 0.2, (3, 4, 5)).astype(np.float32)
    albedo = rng.uniform(0.0, 1.0, (3, 4, 5, 3)).astype(np.float32)
    header = {"space": "right-anterior-superior", "space origin": ORIGIN, "space directions": np.array(DIRECTIONS)}
    nrrd.write(str(tmp_path / "head.sigma_t.nrrd"), sigma.T, header)
    _write_nrrd(tmp_path / "head.albedo.nrrd", albedo)
    v = load(tmp_path / "head.sigma_t.nrrd")
    assert v.classified and v.metadata["kind"] == "classified"
    np.testing.assert_array_equal(v.hu, sigma)
    np.testing.assert_array_equal(v.albedo, albedo)
    scalar = load(_scalar_nrrd(tmp_path / "s.nrrd", sigma.shape))
    np.testing.assert_array_equal(v.world_from_voxel, scalar.world_from_voxel)
    d = load(tmp_path / "head.sigma_t.nrrd", downsample=2)
    assert d.hu.shape == (2, 2, 3) and d.classified


@pytest.mark.parametrize("albedo, sigma_values, message", [
    (None, 0.1, r"head.albedo.nrrd \(the albedo, 3 samples a voxel\) is missing"),
    (np.full((3, 4, 4, 3), 0.5, np.float32), 0.1, r"\(nz, ny, nx\) = \(3, 4, 4\) but sigma_t has \(3, 4, 5\)"),
    (np.full((3, 4, 5, 3), 0.5, np.float32), -0.1, r"'sigma_t' has negative values"),
    (np.full((3, 4, 5, 3), 1.5, np.float32), 0.1, r"head.albedo.nrrd: .*values must be within \[0, 1\]"),
    (np.full((3, 4, 5, 4), 0.5, np.float32), 0.1, r"head.albedo.nrrd: .*4-component \(RGBA\)"),
])
def test_nrrd_bad_pairs_name_the_file_and_the_problem(tmp_path, albedo, sigma_values, message):
    nrrd.write(str(tmp_path / "head.sigma_t.nrrd"), np.full((5, 4, 3), sigma_values, np.float32))
    if albedo is not None:
        kinds = None if albedo.shape[3] == 4 else RGB_KINDS
        _write_nrrd(tmp_path / "head.albedo.nrrd", albedo, placed=False, kinds=kinds)
    with pytest.raises(LoadError, match=message) as e:
        load(tmp_path / "head.sigma_t.nrrd")
    assert "head." in str(e.value)


def test_nrrd_pair_placed_differently_is_refused(tmp_path):
    nrrd.write(str(tmp_path / "x.sigma_t.nrrd"), np.zeros((5, 4, 3), np.float32), {"spacings": [1.0, 1.0, 1.0]})
    _write_nrrd(tmp_path / "x.albedo.nrrd", np.zeros((3, 4, 5, 3), np.float32))
    with pytest.raises(LoadError, match=r"x.sigma_t.nrrd: the albedo x.albedo.nrrd is placed differently"):
        load(tmp_path / "x.sigma_t.nrrd")


# --------------------------------------------------------------------------------------------- NIfTI

AFFINE = np.array([[-0.5, 0.1, 0.0, 10.0], [0.0, 0.75, 0.0, -5.0], [0.0, 0.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0]])


def _rgb24(rgb):
    """(nz, ny, nx, 3) uint8 as nibabel's RGB24 structured array in (x, y, z) order."""
    xyz = np.transpose(rgb, (2, 1, 0, 3))
    out = np.zeros(xyz.shape[:3], dtype=[("R", "u1"), ("G", "u1"), ("B", "u1")])
    for c, name in enumerate("RGB"):
        out[name] = xyz[..., c]
    return out


def _vector(rgb):
    """(nz, ny, nx, c) as a 5-D (x, y, z, 1, c) image array."""
    return np.transpose(rgb, (2, 1, 0, 3))[:, :, :, None, :]


def _scalar_nifti(path, shape):
    nz, ny, nx = shape
    nib.save(nib.Nifti1Image(np.zeros((nx, ny, nz), np.int16), AFFINE), path)
    return path


@pytest.mark.parametrize("name", ["c.nii", "c.nii.gz"])
def test_nifti_rgb24(tmp_path, name):
    rgb = _rgb()
    nib.save(nib.Nifti1Image(_rgb24(rgb), AFFINE), tmp_path / name)
    v = load(tmp_path / name)
    assert not v.classified and v.metadata["kind"] == "colour" and v.metadata["stored_dtype"] == "RGB24"
    np.testing.assert_allclose(v.albedo, rgb / 255.0, rtol=1e-6)
    np.testing.assert_allclose(v.hu, _luminance(v.albedo), rtol=1e-5, atol=1e-6)
    scalar = load(_scalar_nifti(tmp_path / f"s{name[1:]}", rgb.shape[:3]))
    np.testing.assert_array_equal(v.world_from_voxel, scalar.world_from_voxel)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64])
@pytest.mark.parametrize("name", ["c.nii", "c.nii.gz"])
@pytest.mark.parametrize("intent", ["vector", "none"])
def test_nifti_5d_vector(tmp_path, dtype, name, intent):
    rgb = _rgb(dtype=dtype)
    img = nib.Nifti1Image(_vector(rgb), AFFINE)
    img.header.set_intent(intent)
    nib.save(img, tmp_path / name)
    v = load(tmp_path / name)
    np.testing.assert_allclose(v.albedo, _expected(rgb), rtol=1e-6)
    np.testing.assert_allclose(v.hu, _luminance(v.albedo), rtol=1e-5, atol=1e-6)
    scalar = load(_scalar_nifti(tmp_path / f"s{name[1:]}", rgb.shape[:3]))
    np.testing.assert_array_equal(v.world_from_voxel, scalar.world_from_voxel)


def test_nifti_downsampling(tmp_path):
    rgb = _rgb((4, 4, 4))
    nib.save(nib.Nifti1Image(_rgb24(rgb), np.eye(4)), tmp_path / "c.nii")
    v = load(tmp_path / "c.nii", downsample=2)
    assert v.hu.shape == (2, 2, 2) and v.world_from_voxel[2, 2] == 2.0
    np.testing.assert_allclose(v.albedo[1, 0, 1], (rgb[2:, :2, 2:] / 255.0).mean(axis=(0, 1, 2)), rtol=1e-5)


def test_the_nifti_hu_reader_points_to_lvox_io_load(tmp_path):
    from lvox.io.formats import load_volume_file

    nib.save(nib.Nifti1Image(_rgb24(_rgb()), np.eye(4)), tmp_path / "c.nii")
    with pytest.raises(LoadError, match=r"RGB24\) is not a type lvox reads.*read by lvox.io.load"):
        load_volume_file(tmp_path / "c.nii")
    nib.save(nib.Nifti1Image(_vector(_rgb(dtype=np.float32)), np.eye(4)), tmp_path / "v.nii")
    with pytest.raises(LoadError, match=r"5 dimensions.*colour volume, which lvox.io.load reads"):
        load_volume_file(tmp_path / "v.nii")


@pytest.mark.parametrize("make, message", [
    (lambda: nib.Nifti1Image(_vector(np.zeros((2, 2, 2, 4), np.float32)), np.eye(4)),
     r"4 components per voxel: 4-component \(RGBA\) colour volumes are not supported"),
    (lambda: nib.Nifti1Image(np.zeros((2, 2, 2), dtype=[(c, "u1") for c in "RGBA"]), np.eye(4)),
     r"4-component \(RGBA\) colour volumes are not supported"),
    (lambda: nib.Nifti1Image(_vector(np.full((2, 2, 2, 3), 1.5, np.float32)), np.eye(4)),
     r"values must be within \[0, 1\] \(found 1.5 to 1.5\)"),
    (lambda: nib.Nifti1Image(_vector(np.zeros((2, 2, 2, 3), np.int16)), np.eye(4)), r"signed integer colours"),
    (lambda: nib.Nifti1Image(np.zeros((2, 2, 2, 2, 3), np.float32), np.eye(4)),
     r"one time point \(dim\[4\] = 1\), not 2"),
])
def test_nifti_bad_colour_volumes_name_the_file_and_the_problem(tmp_path, make, message):
    path = tmp_path / "bad.nii"
    nib.save(make(), path)
    with pytest.raises(LoadError, match=message) as e:
        load(path)
    assert str(path) in str(e.value)


@pytest.mark.parametrize("ext", [".nii", ".nii.gz"])
def test_nifti_pre_classified_pair(tmp_path, ext):
    rng = np.random.default_rng(4)
    sigma = rng.uniform(0.0, 0.2, (3, 4, 5)).astype(np.float32)
    albedo = rng.uniform(0.0, 1.0, (3, 4, 5, 3)).astype(np.float32)
    nib.save(nib.Nifti1Image(sigma.T, AFFINE), tmp_path / f"head.sigma_t{ext}")
    nib.save(nib.Nifti1Image(_vector(albedo), AFFINE), tmp_path / f"head.albedo{ext}")
    v = load(tmp_path / f"head.sigma_t{ext}")
    assert v.classified
    np.testing.assert_array_equal(v.hu, sigma)
    np.testing.assert_array_equal(v.albedo, albedo)
    scalar = load(_scalar_nifti(tmp_path / f"s{ext}", sigma.shape))
    np.testing.assert_array_equal(v.world_from_voxel, scalar.world_from_voxel)


def test_nifti_bad_pair(tmp_path):
    nib.save(nib.Nifti1Image(np.zeros((5, 4, 3), np.float32), AFFINE), tmp_path / "head.sigma_t.nii")
    with pytest.raises(LoadError, match=r"head.sigma_t.nii: .*head.albedo.nii .* is missing"):
        load(tmp_path / "head.sigma_t.nii")
    nib.save(nib.Nifti1Image(_vector(np.zeros((3, 4, 4, 3), np.float32)), AFFINE), tmp_path / "head.albedo.nii")
    with pytest.raises(LoadError, match=r"head.sigma_t.nii: .*\(3, 4, 4\) but sigma_t has \(3, 4, 5\)"):
        load(tmp_path / "head.sigma_t.nii")
    nib.save(nib.Nifti1Image(np.zeros((5, 4, 3), np.int16), AFFINE), tmp_path / "int.sigma_t.nii")
    nib.save(nib.Nifti1Image(_vector(np.zeros((3, 4, 5, 3), np.float32)), AFFINE), tmp_path / "int.albedo.nii")
    with pytest.raises(LoadError, match=r"int.sigma_t.nii: sigma_t has type int16; expected floats"):
        load(tmp_path / "int.sigma_t.nii")


# -------------------------------------------------------------------------------------------- render

def test_a_red_colour_nrrd_renders_red(tmp_path):
    import lvox

    def scene(rgb, name):
        grid = np.zeros((12, 12, 12, 3), np.uint8)
        grid[2:10, 2:10, 2:10] = rgb
        path = tmp_path / f"{name}.nrrd"
        nrrd.write(str(path), np.transpose(grid, (3, 2, 1, 0)),
                   {"kinds": RGB_KINDS, "space": "left-posterior-superior", "space origin": [-27.5] * 3,
                    "space directions": np.array([[NAN] * 3, [5.0, 0, 0], [0, 5.0, 0], [0, 0, 5.0]])})
        return lvox.Scene.from_dict({
            "lvox_scene": 1,
            "film": {"width": 16, "height": 16},
            "camera": {"position": [0, 0, 200], "look_at": [0, 0, 0], "fov_y": 30},
            "background": [0, 0, 0],
            "lights": [{"type": "point", "position": [60, 60, 150], "color": [1, 1, 1], "intensity": 2e4}],
            "volumes": [{"name": name, "source": {"kind": "file", "path": str(path)},
                         "transfer_function": lvox.TransferFunction(
                             opacity=[[0.0, 0.0], [0.05, 1.0]], color=[[0.0, 1, 1, 1]], density_scale=0.2)}],
        })

    red = lvox.render(scene((255, 0, 0), "red"), "direct", spp=8, seed=1).image
    blue = lvox.render(scene((0, 0, 255), "blue"), "direct", spp=8, seed=1).image
    centre = (slice(5, 11), slice(5, 11))
    r, b = red[centre].mean(axis=(0, 1)), blue[centre].mean(axis=(0, 1))
    assert r[0] > 0.01 and r[0] > 50 * max(r[1], r[2], 1e-9), r
    assert b[2] > 0.01 and b[2] > 50 * max(b[0], b[1], 1e-9), b
