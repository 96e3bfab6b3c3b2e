"""Transfer functions: exact numpy evaluation, the C++ table against it, range maxima as upper
bounds, presets, and every rejected input raising TransferFunctionError with a clear message."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

import lvox
from lvox import TransferFunction, TransferFunctionError

PRESETS = lvox.preset_names()


def _tf(**overrides) -> TransferFunction:
    spec = dict(
        name="test",
        opacity=[(-100.0, 0.0), (0.0, 0.5), (200.0, 1.0)],
        color=[(-100.0, 0.2, 0.4, 0.6), (100.0, 0.6, 0.8, 1.0)],
        density_scale=2.5,
    )
    spec.update(overrides)
    return TransferFunction(**spec)


# ----------------------------------------------------------------------------- numpy evaluate

def test_evaluate_at_control_points():
    sigma, albedo = _tf().evaluate([-100.0, 0.0, 200.0, 100.0])
    np.testing.assert_allclose(sigma, [0.0, 1.25, 2.5, 0.75 * 2.5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(albedo[0], [0.2, 0.4, 0.6], rtol=0, atol=1e-12)
    np.testing.assert_allclose(albedo[3], [0.6, 0.8, 1.0], rtol=0, atol=1e-12)


def test_evaluate_at_midpoints_is_linear():
    sigma, albedo = _tf().evaluate([-50.0, 100.0, 0.0, -75.0])
    np.testing.assert_allclose(sigma, [0.25 * 2.5, 0.75 * 2.5, 0.5 * 2.5, 0.125 * 2.5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(albedo[2], [0.4, 0.6, 0.8], rtol=0, atol=1e-12)  # colour midpoint at 0 HU
    np.testing.assert_allclose(albedo[3], [0.25, 0.45, 0.65], rtol=0, atol=1e-12)


def test_evaluate_is_constant_beyond_the_ends():
    sigma, albedo = _tf().evaluate([-4096.0, -101.0, 201.0, 32767.0])
    np.testing.assert_array_equal(sigma, [0.0, 0.0, 2.5, 2.5])
    np.testing.assert_allclose(albedo[:2], [[0.2, 0.4, 0.6]] * 2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(albedo[2:], [[0.6, 0.8, 1.0]] * 2, rtol=0, atol=1e-12)
    # a single control point is a constant curve
    s, a = _tf(opacity=[(0.0, 0.3)], color=[(5.0, 0.1, 0.2, 0.3)]).evaluate([-3000.0, 0.0, 3000.0])
    np.testing.assert_allclose(s, [0.75] * 3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a, [[0.1, 0.2, 0.3]] * 3, rtol=0, atol=1e-12)


def test_evaluate_shapes():
    sigma, albedo = _tf().evaluate(np.zeros((4, 5)))
    assert sigma.shape == (4, 5) and albedo.shape == (4, 5, 3)


@pytest.mark.parametrize("density_scale", [0.0, 0.5, 1.0, 7.25])
def test_sigma_t_is_opacity_times_density_scale(density_scale):
    tf = _tf(density_scale=density_scale)
    hu = np.linspace(-300, 400, 141)
    opacity = np.interp(hu, [-100, 0, 200], [0, 0.5, 1.0])
    np.testing.assert_allclose(tf.evaluate(hu)[0], opacity * density_scale, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", PRESETS)
def test_preset_sigma_t_at_its_control_points(name):
    tf = lvox.preset(name)
    hu = [p[0] for p in tf.opacity]
    expected = [p[1] * tf.density_scale for p in tf.opacity]
    np.testing.assert_allclose(tf.evaluate(hu)[0], expected, rtol=1e-12, atol=0)
    colours = np.array([p[1:] for p in tf.color])
    np.testing.assert_allclose(tf.evaluate([p[0] for p in tf.color])[1], colours, rtol=1e-12, atol=0)


# ----------------------------------------------------------------------------- the C++ table

# A dense sweep over the whole HU range and a denser one over the clinical range, as float32 (what
# the core takes); the numpy reference is evaluated at exactly the same values.
SWEEP = np.concatenate([np.linspace(-4096, 32767, 100_001), np.linspace(-1200, 3200, 200_001)]).astype(np.float32)


@pytest.mark.parametrize("name", PRESETS)
def test_core_table_matches_numpy(name):
    tf = lvox.preset(name)
    sigma, albedo = tf.to_core().evaluate(SWEEP)
    ref_sigma, ref_albedo = tf.evaluate(SWEEP.astype(np.float64))
    assert sigma.shape == SWEEP.shape and albedo.shape == SWEEP.shape + (3,)
    # 1e-3 relative to the full-scale extinction (opacity 1) and to the full albedo range.
    assert np.abs(sigma - ref_sigma).max() <= 1e-3 * tf.density_scale
    assert np.abs(albedo - ref_albedo).max() <= 1e-3


def test_core_table_comparison_is_sensitive():
    # A coarse table is visibly off at the kinks: the tolerance above would catch a broken table.
    tf = lvox.preset("skin")
    sigma, _ = tf.to_core(lut_size=64).evaluate(SWEEP)
    assert np.abs(sigma - tf.evaluate(SWEEP.astype(np.float64))[0]).max() > 1e-3 * tf.density_scale


@pytest.mark.parametrize("name", PRESETS)
def test_core_exact_matches_numpy(name):
    tf = lvox.preset(name)
    sigma, albedo = tf.to_core().evaluate(SWEEP, exact=True)
    ref_sigma, ref_albedo = tf.evaluate(SWEEP.astype(np.float64))
    np.testing.assert_allclose(sigma, ref_sigma, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(albedo, ref_albedo, rtol=1e-6, atol=1e-6)


def test_core_exact_at_control_points_of_a_custom_function():
    tf = _tf()
    sigma, albedo = tf.to_core().evaluate(np.array([-100, 0, 200, 5000, -5000], np.float32), exact=True)
    np.testing.assert_allclose(sigma, [0.0, 1.25, 2.5, 2.5, 0.0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(albedo[3], [0.6, 0.8, 1.0], rtol=0, atol=1e-6)


# ----------------------------------------------------------------------------- range maxima

def _intervals(seed: int, n: int):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-1300, 3300, n)
    width = np.where(rng.random(n) < 0.5, rng.uniform(0, 8, n), rng.uniform(0, 1500, n))
    return np.stack([lo, lo + width], axis=1).astype(np.float32)


@pytest.mark.parametrize("name", PRESETS)
def test_max_sigma_t_bounds_every_sample(name):
    tf = lvox.preset(name)
    core = tf.to_core()
    worst_table = worst_exact = -math.inf
    for a, b in _intervals(seed=20240611, n=400):
        bound = core.max_sigma_t(float(a), float(b))
        samples = np.clip(np.linspace(a, b, 101, dtype=np.float32), a, b)
        table, _ = core.evaluate(samples)  # what the renderer uses
        exact, _ = tf.evaluate(samples.astype(np.float64))
        worst_table = max(worst_table, float((table - bound).max()))
        worst_exact = max(worst_exact, float((exact - bound).max()))
        assert bound >= 0.0
    # The bound holds for the table exactly (up to float rounding) ...
    assert worst_table <= 1e-6 * max(tf.density_scale, 1.0)
    # ... and for the exact curves up to the table's own accuracy.
    assert worst_exact <= 1e-3 * tf.density_scale


@pytest.mark.parametrize("name, lo, hi", [
    pytest.param("bone", -1000.0, 140.0, id="bone-air-to-soft-tissue"),
    pytest.param("bone", -4096.0, -1000.0, id="bone-below-first-point"),
    pytest.param("lung", -1000.0, -930.0, id="lung-air"),
    pytest.param("lung", -290.0, 3071.0, id="lung-dense-tissue"),
    pytest.param("lung", 3071.0, 32767.0, id="lung-beyond-last-point"),
    pytest.param("skin", -1000.0, -410.0, id="skin-air"),
])
def test_max_sigma_t_is_exactly_zero_where_opacity_is_zero(name, lo, hi):
    tf = lvox.preset(name)
    assert float(np.max(tf.evaluate(np.linspace(lo, hi, 1001))[0])) == 0.0  # the interval really is empty
    assert tf.to_core().max_sigma_t(lo, hi) == 0.0
    assert tf.to_core().max_sigma_t(hi, lo) == 0.0  # reversed ends


def test_max_sigma_t_over_the_whole_range_is_the_curve_maximum():
    tf = _tf(opacity=[(-500.0, 0.0), (0.0, 0.8), (500.0, 0.2)], density_scale=3.0)
    core = tf.to_core()
    assert core.max_sigma_t(-4096.0, 32767.0) == pytest.approx(2.4, abs=1e-3)
    assert core.max_sigma_t(400.0, 32767.0) == pytest.approx(0.32 * 3.0, abs=5e-3)


# ----------------------------------------------------------------------------- presets

def test_preset_names():
    assert {"bone", "soft_tissue", "lung", "skin"} <= set(PRESETS)
    assert PRESETS == sorted(PRESETS)


@pytest.mark.parametrize("name", PRESETS)
def test_preset_loads_saves_and_loads_back_equal(tmp_path, name):
    tf = lvox.preset(name)
    assert isinstance(tf, TransferFunction) and tf.name == name and tf.description
    path = tf.save(tmp_path / f"{name}.json")
    data = json.loads(path.read_text(encoding="utf-8"))
    assert data["lvox_transfer_function"] == 1 and data["name"] == name
    again = TransferFunction.load(path)
    assert again == tf
    assert again != _tf()
    assert sorted(os.listdir(tmp_path)) == [f"{name}.json"]  # no temporary file left behind


def test_unknown_preset_lists_the_presets():
    with pytest.raises(TransferFunctionError) as info:
        lvox.preset("bones")
    message = str(info.value)
    assert "'bones'" in message
    for name in PRESETS:
        assert name in message


# ----------------------------------------------------------------------------- rejected inputs

@pytest.mark.parametrize("overrides, expected", [
    pytest.param({"opacity": [(100.0, 0.0), (0.0, 1.0)]}, ["opacity", "sorted", "100", "HU 0"], id="unsorted-hu"),
    pytest.param({"color": [(0.0, 1, 1, 1), (0.0, 0.5, 0.5, 0.5)]}, ["color", "sorted", "strictly increasing"],
                 id="equal-hu-twice"),
    pytest.param({"opacity": [(0.0, 1.5)]}, ["opacity[0][1]", "less than or equal to 1", "1.5"], id="opacity-1.5"),
    pytest.param({"color": [(0.0, -0.1, 0.5, 0.5)]}, ["color[0][1]", "greater than or equal to 0", "-0.1"],
                 id="albedo-negative"),
    pytest.param({"opacity": [(0.0, 0.0), (40000.0, 1.0)]}, ["opacity[1][0]", "32767", "40000"],
                 id="hu-beyond-32767"),
    pytest.param({"density_scale": -1.0}, ["density_scale", "greater than or equal to 0", "-1"],
                 id="density-scale-negative"),
    pytest.param({"opacity": []}, ["opacity", "at least one control point"], id="empty-opacity"),
    pytest.param({"opacity": [(float("nan"), 0.5)]}, ["opacity[0][0]", "finite", "nan"], id="nan-hu"),
    pytest.param({"color": [(0.0, 1.0, 1.0)]}, ["color[0]", "missing"], id="color-point-with-3-numbers"),
    pytest.param({"colour": [(0.0, 1.0, 1.0, 1.0)]}, ["colour", "unknown field"], id="misspelt-field"),
])
def test_rejected_inputs(overrides, expected):
    with pytest.raises(TransferFunctionError) as info:
        _tf(**overrides)
    assert isinstance(info.value, ValueError)
    message = str(info.value)
    for text in expected:
        assert text in message, f"{text!r} not in {message!r}"


def test_rejected_input_through_assignment_keeps_the_old_value():
    tf = _tf()
    with pytest.raises(ValueError):
        tf.density_scale = -1.0
    assert tf.density_scale == 2.5


def test_rejected_assignment_raises_transfer_function_error():
    tf = _tf()
    with pytest.raises(TransferFunctionError) as info:
        tf.density_scale = -1.0
    assert "density_scale" in str(info.value)


@pytest.mark.parametrize("content, expected", [
    pytest.param('{"opacity": [[0, 0.5]],\n "color": [[0, 1, 1, 1]] "density_scale": 1}',
                 ["line 2, column 26", "invalid JSON"], id="bad-json"),
    pytest.param(json.dumps({"lvox_transfer_function": 2, "opacity": [[0, 0.5]], "color": [[0, 1, 1, 1]],
                             "density_scale": 1}), ["lvox_transfer_function", "version 2", "reads version 1"],
                 id="wrong-version"),
    pytest.param(json.dumps({"opacity": [[0, 0.5]], "color": [[0, 1, 1, 1]], "density_scale": "thick"}),
                 ["density_scale", "'thick'"], id="bad-field"),
    pytest.param(json.dumps({"opacity": [[10, 0.5], [5, 0.1]], "color": [[0, 1, 1, 1]], "density_scale": 1}),
                 ["opacity", "sorted"], id="unsorted-in-file"),
    pytest.param(json.dumps([[0, 0.5]]), ["expected a JSON object", "list"], id="json-list"),
])
def test_load_errors_name_the_file(tmp_path, content, expected):
    path = tmp_path / "tf.json"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(TransferFunctionError) as info:
        TransferFunction.load(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    for text in expected:
        assert text in message, f"{text!r} not in {message!r}"


def test_load_of_a_missing_file_names_it(tmp_path):
    path = tmp_path / "nope.json"
    with pytest.raises(TransferFunctionError) as info:
        TransferFunction.load(path)
    assert str(info.value).startswith(f"{path}: ") and "no such" in str(info.value)


def test_load_without_format_tag_is_accepted(tmp_path):
    path = tmp_path / "tf.json"
    path.write_text(json.dumps({"opacity": [[0, 0.5]], "color": [[0, 1, 1, 1]], "density_scale": 4}))
    tf = TransferFunction.load(path)
    assert tf.density_scale == 4.0 and float(tf.evaluate([123.0])[0][0]) == 2.0


# ----------------------------------------------------------------------------- GI presets: physics and phase_g

GI_PRESETS = {"skin", "soft_tissue", "bone", "vessels_contrast", "lung", "skin_and_bone"}


def test_the_gi_presets_are_there():
    assert GI_PRESETS <= set(PRESETS)


@pytest.mark.parametrize("name", PRESETS)
def test_preset_carries_its_physics(name):
    tf = lvox.preset(name)
    assert tf.description and len(tf.physics) > 80
    # albedo, extinction and anisotropy are each explained
    text = tf.physics.lower()
    assert "albedo" in text and "/mm" in text and "g = " in text
    assert tf.phase_g is not None and -1.0 < tf.phase_g < 1.0
    assert tf.density_scale > 0
    tf.to_core()  # and the core accepts it


@pytest.mark.parametrize("name", ["skin", "soft_tissue", "vessels_contrast"])
def test_blood_and_skin_let_red_travel_furthest(name):
    ext = lvox.preset(name).extinction_color
    assert ext[0] < ext[1] <= ext[2] == 1.0


def test_vessels_preset_shows_iodinated_blood_and_fades_cortical_bone():
    tf = lvox.preset("vessels_contrast")
    sigma_t = tf.evaluate([0.0, 250.0, 450.0, 1200.0])[0]
    assert sigma_t[0] == 0 and sigma_t[1] >= 1.0 and sigma_t[2] >= 1.0 and sigma_t[3] == 0  # 1/mm: opaque at CT voxels
    r, g, b = tf.albedo_at(350.0)
    assert r > 2 * g and r > 2 * b  # reddish


def test_phase_g_round_trips_through_json(tmp_path):
    tf = _tf(phase_g=0.85, physics="forward scattering")
    path = tf.save(tmp_path / "g.json")
    data = json.loads(path.read_text(encoding="utf-8"))
    assert data["phase_g"] == 0.85 and data["physics"] == "forward scattering"
    again = TransferFunction.load(path)
    assert again.phase_g == 0.85 and again.physics == "forward scattering" and again == tf


def test_without_the_new_fields_a_file_is_written_and_read_as_before(tmp_path):
    tf = _tf()
    assert tf.phase_g is None and tf.physics == ""
    data = json.loads(tf.save(tmp_path / "old.json").read_text(encoding="utf-8"))
    assert "phase_g" not in data and "physics" not in data
    old_style = {"lvox_transfer_function": 1, "name": "old", "description": "from before phase_g",
                 "opacity": [[0, 0.5]], "color": [[0, 1, 1, 1]], "density_scale": 2, "extinction_color": [1, 1, 1]}
    (tmp_path / "older.json").write_text(json.dumps(old_style))
    loaded = TransferFunction.load(tmp_path / "older.json")
    assert loaded.phase_g is None and loaded.physics == "" and loaded.density_scale == 2.0


@pytest.mark.parametrize("g, expected", [(1.0, "less than 1"), (-1.0, "greater than -1"), (float("nan"), "phase_g")])
def test_phase_g_out_of_range_is_refused(g, expected):
    with pytest.raises(TransferFunctionError) as info:
        _tf(phase_g=g)
    assert "phase_g" in str(info.value) and expected in str(info.value)


def test_phase_g_out_of_range_in_a_file_names_the_file_and_field(tmp_path):
    path = tmp_path / "bad_g.json"
    path.write_text(json.dumps({"opacity": [[0, 1]], "color": [[0, 1, 1, 1]], "density_scale": 1, "phase_g": 1.5}))
    with pytest.raises(TransferFunctionError) as info:
        TransferFunction.load(path)
    assert str(path) in str(info.value) and "phase_g" in str(info.value)
