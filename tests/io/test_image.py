"""Tests of lvox.io.image: sRGB curve, display transform, EXR/PNG/TIFF I/O, atomicity."""

from __future__ import annotations

import os
import pathlib

import numpy as np
import OpenImageIO as oiio
import pytest

from lvox.errors import ImageWriteError, LoadError
from lvox.io import image as lvimage
from lvox.io.image import read_image, srgb_decode, srgb_encode, to_display, write_image

H, W = 5, 7


def _hdr(seed: int, shape: tuple[int, ...]) -> np.ndarray:
    """float32 test data spanning tiny (even subnormal), > 1 and negative values."""
    rng = np.random.default_rng(seed)
    mag = 10.0 ** rng.uniform(-42.0, 6.0, size=shape)
    sign = np.where(rng.random(shape) < 0.2, -1.0, 1.0)
    a = (sign * mag).astype(np.float32)
    a.flat[0] = 1e-45  # smallest subnormal
    a.flat[1] = 3.0e38
    a.flat[2] = 0.0
    return a


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype == np.float32 and a.shape == b.shape and np.array_equal(
        a.view(np.uint32), b.view(np.uint32)
    )


def _leftovers(directory: pathlib.Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if ".tmp-" in p.name)


def _rgb(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.random((H, W, 3)) * 1.5).astype(np.float32)


# ------------------------------------------------------------------------- sRGB curve


def test_srgb_known_points():
    assert srgb_encode(np.array(0.0)) == 0.0
    assert srgb_encode(np.array(1.0)) == pytest.approx(1.0, abs=1e-12)
    assert srgb_encode(np.array(0.5)) == pytest.approx(0.735356983, abs=1e-6)
    assert srgb_encode(np.array(0.18)) == pytest.approx(0.461356129, abs=1e-6)
    assert srgb_encode(np.array(0.001)) == pytest.approx(0.01292, abs=1e-12)  # linear part
    assert srgb_decode(np.array(0.735356983)) == pytest.approx(0.5, abs=1e-6)
    assert srgb_decode(np.array(0.0)) == 0.0
    assert srgb_decode(np.array(1.0)) == pytest.approx(1.0, abs=1e-12)


def test_srgb_continuous_at_breakpoint():
    b = 0.0031308
    below = srgb_encode(np.array([b, np.nextafter(b, 0.0)]))
    above = srgb_encode(np.array([np.nextafter(b, 1.0), b + 1e-12]))
    assert np.all(np.abs(above[:, None] - below[None, :]) < 1e-6)
    assert 12.92 * b == pytest.approx(1.055 * b ** (1 / 2.4) - 0.055, abs=1e-6)
    # decode side
    for e in (12.92 * b, 0.04045):
        d = srgb_decode(np.array([np.nextafter(e, 0.0), e, np.nextafter(e, 1.0)]))
        assert np.ptp(d) < 1e-7


def test_srgb_monotonic_and_roundtrip():
    x = np.linspace(0.0, 1.0, 100_001)
    y = srgb_encode(x)
    assert np.all(np.diff(y) > 0)
    np.testing.assert_allclose(srgb_decode(y), x, atol=1e-12, rtol=0)
    np.testing.assert_allclose(srgb_encode(srgb_decode(x)), x, atol=1e-12, rtol=0)


def test_srgb_clips_and_keeps_float_dtype():
    y = srgb_encode(np.array([-1.0, 2.0, 1e9], dtype=np.float32))
    assert y.dtype == np.float32
    np.testing.assert_array_equal(y, [0.0, 1.0, 1.0])
    assert srgb_encode(np.array([0, 1])).dtype == np.float64
    np.testing.assert_array_equal(srgb_decode(np.array([-3.0, 7.0])), [0.0, 1.0])


# ------------------------------------------------------------------------- to_display


def test_to_display_is_clipped_srgb_float32():
    x = np.array([[-1.0, 0.0, 0.18], [0.5, 1.0, 4.0]])
    d = to_display(x)
    assert d.dtype == np.float32 and d.shape == x.shape
    np.testing.assert_allclose(d, srgb_encode(np.clip(x, 0, 1)), atol=1e-7)
    assert d.min() >= 0.0 and d.max() <= 1.0


def test_exposure_plus_one_doubles_before_encoding():
    x = np.linspace(0.0, 0.5, 101).astype(np.float32)
    np.testing.assert_array_equal(to_display(x, exposure=1.0), to_display(2.0 * x))
    np.testing.assert_array_equal(to_display(x, exposure=-2.0), to_display(x / 4.0))
    assert to_display(np.array([0.25]), exposure=1)[0] == pytest.approx(0.735356983, abs=1e-6)


def test_to_display_nan_inf():
    x = np.array([np.nan, np.inf, -np.inf, 0.5, -np.nan], dtype=np.float32)
    for exposure in (0.0, 3.0, -3.0):
        d = to_display(x, exposure=exposure)
        assert np.all(np.isfinite(d))
        assert d[0] == 0.0 and d[1] == 1.0 and d[2] == 0.0 and d[4] == 0.0
    # a huge finite value that overflows after exposure is still white
    assert to_display(np.array([3e38], dtype=np.float32), exposure=10.0)[0] == 1.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "1", None, True])
def test_to_display_bad_exposure(bad):
    with pytest.raises(ValueError, match="exposure"):
        to_display(np.zeros(3), exposure=bad)


# ------------------------------------------------------------------------- EXR


def test_exr_roundtrip_bit_identical_with_every_aov_kind(tmp_path):
    image = _hdr(1, (H, W, 3))
    image[0, 1] = [np.inf, -np.inf, -0.0]
    aovs = {
        "alpha": _hdr(2, (H, W)),
        "depth": _hdr(3, (H, W)),
        "normal": _hdr(4, (H, W, 3)),
        "albedo": _hdr(5, (H, W, 3)),
        "variance": _hdr(6, (H, W)),
        "mask": _hdr(7, (H, W, 1)),
        "pair": _hdr(8, (H, W, 2)),
        "feat": _hdr(9, (H, W, 5)),
        "a.b": _hdr(10, (H, W, 3)),
    }
    out = write_image(tmp_path / "beauty.exr", image, aovs=aovs)
    assert out == tmp_path / "beauty.exr"
    back, back_aovs = read_image(out)
    assert _same_bits(back, image)
    assert sorted(back_aovs) == sorted(aovs)
    for name, value in aovs.items():
        expected = value[:, :, 0] if value.ndim == 3 and value.shape[2] == 1 else value
        assert _same_bits(back_aovs[name], expected), name
    assert _leftovers(tmp_path) == []


def test_exr_channel_names_format_and_compression(tmp_path):
    image = _rgb()
    aovs = {
        "alpha": np.ones((H, W), np.float32),
        "depth": np.ones((H, W), np.float32),
        "normal": np.ones((H, W, 3), np.float32),
        "albedo": np.ones((H, W, 3), np.float32),
        "var": np.ones((H, W), np.float32),
        "feat": np.ones((H, W, 2), np.float32),
    }
    path = write_image(tmp_path / "x.exr", image, aovs=aovs)
    inp = oiio.ImageInput.open(str(path))
    try:
        spec = inp.spec()
        assert inp.format_name() == "openexr"
        assert sorted(spec.channelnames) == sorted(
            ["R", "G", "B", "A", "Z", "normal.X", "normal.Y", "normal.Z",
             "albedo.R", "albedo.G", "albedo.B", "var.Y", "feat.0", "feat.1"]
        )
        assert all(str(f) == "float" for f in (spec.channelformats or (spec.format,)))
        assert str(spec.format) == "float"
        assert spec.get_string_attribute("compression") == "zip"
    finally:
        inp.close()


def test_exr_exposure_does_not_scale_and_aovs_are_cast_to_float32(tmp_path):
    image = _rgb()
    depth = np.linspace(0, 1, H * W).reshape(H, W)  # float64
    path = write_image(tmp_path / "x.EXR", image, aovs={"depth": depth}, exposure=3.0, bits=32)
    back, aovs = read_image(path)
    assert _same_bits(back, image)
    assert _same_bits(aovs["depth"], depth.astype(np.float32))


def test_exr_without_aovs(tmp_path):
    back, aovs = read_image(write_image(tmp_path / "x.exr", _rgb(), aovs={}))
    assert aovs == {}
    assert _same_bits(back, _rgb())


# ------------------------------------------------------------------------- PNG / TIFF


@pytest.mark.parametrize(
    "name, bits, maxval, native",
    [
        ("x.png", None, 255, "uint8"),
        ("x.png", 16, 65535, "uint16"),
        ("x.tif", None, 65535, "uint16"),
        ("x.TIFF", 8, 255, "uint8"),
        ("x.PNG", 8, 255, "uint8"),
    ],
)
def test_integer_roundtrip_matches_rounded_display(tmp_path, name, bits, maxval, native):
    rng = np.random.default_rng(42)
    image = (rng.random((H, W, 3)) * 2.0).astype(np.float32)
    image[0, 0] = [np.nan, np.inf, -np.inf]
    image[0, 1] = [1e-6, 0.0031308, 1.0]
    exposure = 0.5
    path = write_image(tmp_path / name, image, exposure=exposure, bits=bits)
    back, aovs = read_image(path)
    assert aovs == {}
    assert back.dtype == np.float32 and back.shape == (H, W, 3)
    assert back.min() >= 0.0 and back.max() <= 1.0
    expected = np.rint(to_display(image, exposure).astype(np.float64) * maxval)
    np.testing.assert_array_equal(np.rint(back.astype(np.float64) * maxval), expected)
    inp = oiio.ImageInput.open(str(path))
    try:
        assert str(inp.spec().format) == native
        assert inp.spec().nchannels == 3
    finally:
        inp.close()


def test_png_of_a_ramp_is_sensible(tmp_path):
    ramp = np.tile(np.linspace(0.0, 1.0, 256, dtype=np.float32)[None, :, None], (4, 1, 3))
    back, _ = read_image(write_image(tmp_path / "ramp.png", ramp))
    row = np.rint(back[0, :, 0] * 255)
    assert row[0] == 0 and row[-1] == 255
    assert np.all(np.diff(row) >= 0)
    assert row[128] == np.rint(255 * srgb_encode(128 / 255))  # mid-grey is ~0.74, not 0.5


# ------------------------------------------------------------------------- atomicity


def test_success_leaves_no_temp_files_and_overwrites(tmp_path):
    dest = tmp_path / "out.png"
    write_image(dest, np.zeros((H, W, 3), np.float32))
    first = dest.read_bytes()
    write_image(dest, np.ones((H, W, 3), np.float32))
    assert dest.read_bytes() != first
    write_image(tmp_path / "out.exr", _rgb(), aovs={"alpha": np.ones((H, W), np.float32)})
    assert _leftovers(tmp_path) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.exr", "out.png"]


class _FailingOutput:
    """Stands in for oiio.ImageOutput: really writes one scanline, then reports failure."""

    real_class = oiio.ImageOutput  # captured before any monkeypatching
    seen: list[str] = []

    def __init__(self, real):
        self._real = real

    @classmethod
    def create(cls, filename, *args):
        cls.seen.append(filename)
        real = cls.real_class.create(filename, *args)
        return None if real is None else cls(real)

    def open(self, filename, spec, *args):
        return self._real.open(filename, spec, *args)

    def write_image(self, pixels):
        assert self._real.write_scanline(0, 0, np.ascontiguousarray(pixels[0]))
        return False

    def geterror(self, clear=True):
        return "simulated disk failure"

    def close(self):
        return self._real.close()


@pytest.mark.parametrize("name", ["old.exr", "old.png", "old.tif"])
def test_failed_write_keeps_old_file_and_removes_temp(tmp_path, monkeypatch, name):
    dest = tmp_path / name
    write_image(dest, _rgb(1))
    before = dest.read_bytes()
    monkeypatch.setattr(_FailingOutput, "seen", [])
    monkeypatch.setattr(oiio, "ImageOutput", _FailingOutput)  # what lvox.io.image looks up
    aovs = {"depth": np.ones((H, W), np.float32)} if name.endswith(".exr") else None
    with pytest.raises(ImageWriteError) as info:
        write_image(dest, _rgb(2), aovs=aovs)
    assert str(dest) in str(info.value)
    assert "simulated disk failure" in str(info.value)
    assert len(_FailingOutput.seen) == 1
    tmp_name = pathlib.Path(_FailingOutput.seen[0])
    assert tmp_name.parent == tmp_path
    assert tmp_name.name.startswith(f".{dest.stem}.tmp-") and tmp_name.suffix == dest.suffix
    assert not tmp_name.exists()
    assert dest.read_bytes() == before
    assert _leftovers(tmp_path) == []


def test_failed_replace_keeps_old_file_and_removes_temp(tmp_path, monkeypatch):
    dest = tmp_path / "old.exr"
    write_image(dest, _rgb(1))
    before = dest.read_bytes()

    def broken_replace(src, dst):
        assert pathlib.Path(src).exists()  # the temp file was fully written
        raise OSError("simulated rename failure")

    monkeypatch.setattr(lvimage.os, "replace", broken_replace)
    with pytest.raises(ImageWriteError, match="simulated rename failure") as info:
        write_image(dest, _rgb(2))
    assert str(dest) in str(info.value)
    assert dest.read_bytes() == before
    assert _leftovers(tmp_path) == []


def test_failed_write_to_new_path_leaves_nothing(tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise MemoryError("simulated")

    monkeypatch.setattr(lvimage, "_oiio_write", lambda tmp, spec, px: (tmp.write_bytes(b"x"), boom()))
    with pytest.raises(ImageWriteError):
        write_image(tmp_path / "new.png", _rgb())
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------- rejections


def _bad_cases(tmp_path):
    img = _rgb()
    ok = tmp_path / "ok.exr"
    return [
        (tmp_path / "x.bmp", img, {}, "unsupported extension"),
        (tmp_path / "x.jpg", img, {}, ".exr, .png, .tif, .tiff"),
        (tmp_path / "noext", img, {}, "unsupported extension"),
        (tmp_path / "x.png", img, {"bits": 32}, "bits"),
        (tmp_path / "x.png", img, {"bits": 12}, "[8, 16]"),
        (tmp_path / "x.tif", img, {"bits": 8.0}, "bits"),
        (tmp_path / "x.tif", img, {"bits": True}, "bits"),
        (tmp_path / "x.exr", img, {"bits": 16}, "[32]"),
        (tmp_path / "x.png", img, {"exposure": float("nan")}, "exposure"),
        (tmp_path / "x.png", img.astype(np.float64), {}, "float32"),
        (tmp_path / "x.png", img.astype(np.float16), {}, "float32"),
        (tmp_path / "x.png", img.tolist(), {}, "numpy.ndarray"),
        (tmp_path / "x.png", img[..., :2].copy(), {}, "(H, W, 3)"),
        (tmp_path / "x.png", img[..., 0].copy(), {}, "(H, W, 3)"),
        (tmp_path / "x.png", np.zeros((0, 4, 3), np.float32), {}, "H, W >= 1"),
        (tmp_path / "x.exr", np.zeros((H, W, 4), np.float32), {}, "shape"),
        (ok, img, {"aovs": {"depth": np.ones((H, W + 1), np.float32)}}, "H x W"),
        (ok, img, {"aovs": {"albedo": np.ones((H + 1, W, 3), np.float32)}}, "H x W"),
        (ok, img, {"aovs": {"depth": np.ones((H, W, 2), np.float32)}}, "expected 1"),
        (ok, img, {"aovs": {"alpha": np.ones((H, W, 3), np.float32)}}, "expected 1"),
        (ok, img, {"aovs": {"normal": np.ones((H, W), np.float32)}}, "expected 3"),
        (ok, img, {"aovs": {"x": np.ones((H,), np.float32)}}, "shape"),
        (ok, img, {"aovs": {"x": np.ones((H, W, 3, 1), np.float32)}}, "shape"),
        (ok, img, {"aovs": {"x": np.ones((H, W, 0), np.float32)}}, "shape"),
        (ok, img, {"aovs": {"x": np.ones((H, W), np.int32)}}, "dtype"),
        (ok, img, {"aovs": {"": np.ones((H, W), np.float32)}}, "name"),
        (ok, img, {"aovs": {3: np.ones((H, W), np.float32)}}, "name"),
        (ok, img, {"aovs": [np.ones((H, W), np.float32)]}, "dict"),
        (tmp_path / "x.png", img, {"aovs": {"depth": np.ones((H, W), np.float32)}}, "RGB only"),
        (tmp_path / "missing_dir" / "x.png", img, {}, "missing_dir"),
        (tmp_path / "missing_dir" / "x.png", img, {}, "does not exist"),
    ]


def test_every_rejected_input_raises_naming_the_path(tmp_path):
    cases = _bad_cases(tmp_path)
    for path, image, kwargs, fragment in cases:
        with pytest.raises(ImageWriteError) as info:
            write_image(path, image, **kwargs)
        message = str(info.value)
        assert str(path) in message, (path, kwargs, message)
        assert fragment in message, (path, kwargs, message)
        assert info.value.path == str(path)
    assert list(tmp_path.iterdir()) == []  # nothing was created by any rejected call


def test_destination_is_a_directory(tmp_path):
    (tmp_path / "d.png").mkdir()
    with pytest.raises(ImageWriteError, match="directory") as info:
        write_image(tmp_path / "d.png", _rgb())
    assert str(tmp_path / "d.png") in str(info.value)
    assert _leftovers(tmp_path) == []


def test_image_write_error_is_oserror():
    assert issubclass(ImageWriteError, OSError)


# ------------------------------------------------------------------------- read errors


def test_read_missing_file(tmp_path):
    with pytest.raises(LoadError) as info:
        read_image(tmp_path / "nope.exr")
    assert str(tmp_path / "nope.exr") in str(info.value)


def test_read_directory(tmp_path):
    with pytest.raises(LoadError) as info:
        read_image(tmp_path)
    assert str(tmp_path) in str(info.value)


@pytest.mark.parametrize("name", ["bad.exr", "bad.png", "bad.tif"])
def test_read_garbage(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(b"this is not an image" * 10)
    with pytest.raises(LoadError) as info:
        read_image(path)
    assert str(path) in str(info.value)


def test_read_truncated_exr(tmp_path):
    path = write_image(tmp_path / "t.exr", _hdr(3, (64, 64, 3)))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(LoadError) as info:
        read_image(path)
    assert str(path) in str(info.value)


def test_read_exr_without_rgb(tmp_path):
    path = tmp_path / "y.exr"
    spec = oiio.ImageSpec(W, H, 1, oiio.FLOAT)
    spec.channelnames = ("Y",)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    assert out.write_image(np.zeros((H, W, 1), np.float32))
    assert out.close()
    with pytest.raises(LoadError, match="R, G and B") as info:
        read_image(path)
    assert str(path) in str(info.value)


def test_read_grey_png_is_replicated(tmp_path):
    path = tmp_path / "g.png"
    spec = oiio.ImageSpec(W, H, 1, oiio.UINT8)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    grey = np.arange(H * W, dtype=np.uint8).reshape(H, W, 1)
    assert out.write_image(grey)
    assert out.close()
    back, aovs = read_image(os.fspath(path))
    assert aovs == {} and back.shape == (H, W, 3)
    np.testing.assert_array_equal(np.rint(back * 255), np.repeat(grey, 3, axis=2))
