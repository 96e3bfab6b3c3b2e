"""Tests of the synthetic CT phantoms (datasets_synthetic.phantoms)."""

import math

import numpy as np
import pytest

from datasets_synthetic import homogeneous_box, shepp_logan_head, sphere_shell, step_wedge


def hu_at(volume, point):
    """HU of the voxel whose centre is nearest the world ``point`` (x, y, z)."""
    index = [
        int(round((p - o) / s)) for p, o, s in zip(point, volume["origin"], volume["spacing"])
    ]
    i, j, k = index
    return int(volume["hu"][k, j, i])


def centre_line_x(volume):
    """Voxel values and x positions along the row through the volume centre."""
    nz, ny, _ = volume["hu"].shape
    row = volume["hu"][nz // 2, ny // 2].astype(np.float64)
    xs = volume["origin"][0] + np.arange(row.size) * volume["spacing"][0]
    return xs, row


def extent(mask_line, spacing):
    return np.count_nonzero(mask_line) * spacing


@pytest.fixture(scope="module")
def head():
    return shepp_logan_head()


# ---------------------------------------------------------------- head


def test_head_default_grid(head):
    assert set(head) == {"hu", "spacing", "origin"}
    assert head["hu"].shape == (96, 96, 96)
    assert head["hu"].dtype == np.int16
    assert head["spacing"] == (2.0, 2.0, 2.0)
    assert head["origin"] == (-95.0, -95.0, -95.0)
    assert all(isinstance(v, float) for v in head["spacing"] + head["origin"])


def test_head_size_is_x_y_z():
    small = shepp_logan_head(size=(20, 24, 28), spacing=(8.0, 8.0, 8.0), supersample=1)
    assert small["hu"].shape == (28, 24, 20)
    assert small["origin"] == (-76.0, -92.0, -108.0)


def test_head_air_everywhere_on_the_box_faces(head):
    hu = head["hu"]
    faces = [hu[0], hu[-1], hu[:, 0], hu[:, -1], hu[:, :, 0], hu[:, :, -1]]
    for face in faces:
        assert np.all(face == -1000)


@pytest.mark.parametrize(
    "point, low, high, what",
    [
        ((-90.0, -90.0, -90.0), -1000, -1000, "air in a corner"),
        ((0.0, 0.0, 90.0), -1000, -1000, "air above the head"),
        ((65.0, 1.0, 1.0), 1000, 1200, "bone, left skull"),
        ((-65.0, 1.0, 1.0), 1000, 1200, "bone, right skull"),
        ((1.0, 81.0, 1.0), 1000, 1200, "bone, forehead"),
        ((1.0, 1.0, 73.0), 1000, 1200, "bone, crown"),
        ((-13.0, 3.0, 7.0), 0, 10, "CSF, right ventricle"),
        ((13.0, 3.0, 7.0), 0, 10, "CSF, left ventricle"),
        ((1.0, 41.0, 31.0), 30, 36, "white matter"),
        ((-55.0, 1.0, 1.0), 35, 41, "grey matter"),
        ((27.0, 31.0, 5.0), 60, 80, "lesion"),
        ((1.0, -23.0, 5.0), 280, 320, "calcification"),
        ((71.0, 1.0, 1.0), 20, 60, "scalp"),
    ],
)
def test_head_values_at_known_points(head, point, low, high, what):
    value = hu_at(head, point)
    assert low <= value <= high, f"{what} at {point}: {value} HU"


def test_head_ventricles_converge_towards_the_front(head):
    # Axial slice through the lateral ventricles: their CSF is nearer the midline in
    # front (+y) than behind, on both sides.
    origin, s = head["origin"], head["spacing"]
    k = int(round((7.0 - origin[2]) / s[2]))
    ys, xs = np.nonzero(head["hu"][k] <= 10)
    x = origin[0] + xs * s[0]
    y = origin[1] + ys * s[1]
    deep = (np.abs(x) < 40.0) & (np.abs(y) < 45.0)  # drop the scalp's air edge
    x, y = x[deep], y[deep]
    assert x.size > 50
    for side in (x < 0, x > 0):
        front = np.abs(x[side & (y > 12)]).mean()
        back = np.abs(x[side & (y < -8)]).mean()
        assert front + 4.0 < back


def test_head_proportions(head):
    # Left-right, front-back and bottom-top extents of the head (HU > -500).
    hu, s = head["hu"], 2.0
    lr = extent(hu[48, 48, :] > -500, s)
    ap = extent(hu[48, :, 48] > -500, s)
    si = extent(hu[:, 48, 48] > -500, s)
    assert 138 <= lr <= 150
    assert 170 <= ap <= 182
    assert 154 <= si <= 166
    assert lr < si < ap


def test_head_skull_thickness(head):
    # Bone fraction summed along the +x half-line: partial volume gives sub-voxel thickness.
    xs, row = centre_line_x(head)
    bone = np.clip((row - 40.0) / (1100.0 - 40.0), 0.0, 1.0)
    thickness = bone[xs > 40.0].sum() * head["spacing"][0]
    assert 5.0 <= thickness <= 8.0
    assert thickness == pytest.approx(6.5, abs=0.6)


def test_head_grey_brighter_than_white(head):
    grey = hu_at(head, (-55.0, 1.0, 1.0))
    white = hu_at(head, (1.0, 41.0, 31.0))
    assert 2 <= grey - white <= 10


def test_head_edges_are_anti_aliased(head):
    sharp = shepp_logan_head(supersample=1)["hu"]
    pure = {-1000, 40, 1100, 38, 33, 5, 70, 300, 45}
    assert set(np.unique(sharp).tolist()) <= pure
    # Supersampling adds mixed (partial-volume) values and changes only edge voxels.
    mixed = set(np.unique(head["hu"]).tolist()) - pure
    assert len(mixed) > 20
    changed = np.count_nonzero(head["hu"] != sharp)
    assert 0 < changed < 0.2 * sharp.size


def test_head_scales_with_box():
    half = shepp_logan_head(size=(48, 48, 48), spacing=(2.0, 2.0, 2.0), supersample=1)
    ap = extent(half["hu"][24, :, 24] > -500, 2.0)
    assert 82 <= ap <= 94  # half of the 176 mm of the default box


def test_head_is_deterministic():
    a = shepp_logan_head(size=(32, 32, 32), spacing=(6.0, 6.0, 6.0))
    b = shepp_logan_head(size=(32, 32, 32), spacing=(6.0, 6.0, 6.0))
    assert np.array_equal(a["hu"], b["hu"])
    assert a["origin"] == b["origin"] and a["spacing"] == b["spacing"]


# ---------------------------------------------------------------- sphere shell


def measured_shell_thickness(volume, radius, thickness, inside, shell, outside):
    """Shell thickness along +x from the centre, from partial-volume fractions."""
    xs, row = centre_line_x(volume)
    x = np.abs(xs)
    inner = x < radius - thickness / 2.0
    # Edge voxels mix the wall with the cavity (inner edge) or the surroundings (outer).
    mix_in = (row - inside) / (shell - inside)
    mix_out = (row - outside) / (shell - outside)
    fraction = np.clip(np.where(inner, mix_in, mix_out), 0.0, 1.0)
    return fraction[xs > 0].sum() * volume["spacing"][0]


def test_sphere_shell_default():
    ball = sphere_shell()
    assert ball["hu"].shape == (64, 64, 64)
    assert ball["hu"].dtype == np.int16
    assert ball["spacing"] == (1.0, 1.0, 1.0)
    assert ball["origin"] == (-31.5, -31.5, -31.5)
    assert hu_at(ball, (0.5, 0.5, 0.5)) == 0
    assert hu_at(ball, (31.5, 31.5, 31.5)) == -1000
    assert hu_at(ball, (26.5, 0.5, 0.5)) == 1000
    assert hu_at(ball, (0.5, -26.5, 0.5)) == 1000
    assert hu_at(ball, (0.5, 0.5, 26.5)) == 1000


@pytest.mark.parametrize("thickness", [3.0, 1.5, 6.0])
def test_sphere_shell_thickness_matches_parameter(thickness):
    ball = sphere_shell(size=(48, 48, 48), outer_radius=20.0, thickness=thickness)
    measured = measured_shell_thickness(ball, 20.0, thickness, 0, 1000, -1000)
    assert measured == pytest.approx(thickness, abs=0.35)


def test_sphere_shell_custom_values_and_spacing():
    ball = sphere_shell(
        size=(20, 20, 20),
        spacing=(2.0, 2.0, 2.0),
        outer_radius=15.0,
        thickness=4.0,
        hu_shell=500,
        hu_inside=-100,
        hu_outside=20,
    )
    assert hu_at(ball, (1.0, 1.0, 1.0)) == -100
    assert hu_at(ball, (19.0, 19.0, 19.0)) == 20
    assert hu_at(ball, (13.0, 1.0, 1.0)) == 500
    assert int(ball["hu"].min()) == -100 and int(ball["hu"].max()) == 500


def test_sphere_shell_is_symmetric_and_deterministic():
    a = sphere_shell(size=(24, 24, 24), outer_radius=10.0, thickness=2.0)
    b = sphere_shell(size=(24, 24, 24), outer_radius=10.0, thickness=2.0)
    assert np.array_equal(a["hu"], b["hu"])
    hu = a["hu"]
    assert np.array_equal(hu, hu[::-1]) and np.array_equal(hu, hu[:, ::-1])
    assert np.array_equal(hu, hu.transpose(2, 1, 0))


# ---------------------------------------------------------------- step wedge


def test_step_wedge_default_exact_values():
    wedge = step_wedge()
    steps = [-500, 0, 200, 500, 1000, 2000]
    assert wedge["hu"].shape == (32, 32, 48)
    assert wedge["hu"].dtype == np.int16
    assert wedge["steps"] == [(v, 8 * i, 8 * i + 8) for i, v in enumerate(steps)]
    for value, begin, end in wedge["steps"]:
        block = wedge["hu"][:, :, begin:end]
        assert np.all(block == value)
    assert wedge["origin"] == (-23.5, -15.5, -15.5)
    assert wedge["spacing"] == (1.0, 1.0, 1.0)


def test_step_wedge_custom():
    wedge = step_wedge(steps=[100, -1000, 3000], step_size=[3, 2, 5], spacing=[0.5, 1.0, 2.0])
    assert wedge["hu"].shape == (5, 2, 9)
    assert wedge["hu"][0, 0].tolist() == [100] * 3 + [-1000] * 3 + [3000] * 3
    assert wedge["origin"] == (-2.0, -0.5, -4.0)
    assert wedge["steps"][2] == (3000, 6, 9)


# ---------------------------------------------------------------- homogeneous box


def test_homogeneous_box():
    box = homogeneous_box(size=(5, 6, 7), spacing=(0.5, 1.0, 2.0), hu=-300)
    assert box["hu"].shape == (7, 6, 5)
    assert box["hu"].dtype == np.int16
    assert np.all(box["hu"] == -300)
    # The voxel grid's outer faces are symmetric about the origin.
    for n, s, o in zip((5, 6, 7), box["spacing"], box["origin"]):
        assert o - s / 2.0 == pytest.approx(-n * s / 2.0)
    default = homogeneous_box()
    assert default["hu"].shape == (16, 16, 16) and np.all(default["hu"] == 0)


# ---------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(
    "function, kwargs, name",
    [
        (shepp_logan_head, {"size": (0, 8, 8)}, "size"),
        (shepp_logan_head, {"size": (8, 8)}, "size"),
        (shepp_logan_head, {"size": (8.5, 8, 8)}, "size"),
        (shepp_logan_head, {"size": (True, 8, 8)}, "size"),
        (shepp_logan_head, {"size": 8}, "size"),
        (shepp_logan_head, {"spacing": (1.0, -1.0, 1.0)}, "spacing"),
        (shepp_logan_head, {"spacing": (1.0, math.nan, 1.0)}, "spacing"),
        (shepp_logan_head, {"supersample": 0}, "supersample"),
        (shepp_logan_head, {"supersample": 2.0}, "supersample"),
        (sphere_shell, {"outer_radius": -3.0}, "outer_radius"),
        (sphere_shell, {"thickness": 0.0}, "thickness"),
        (sphere_shell, {"outer_radius": 5.0, "thickness": 5.0}, "thickness"),
        (sphere_shell, {"hu_shell": 40000}, "hu_shell"),
        (sphere_shell, {"hu_inside": "water"}, "hu_inside"),
        (sphere_shell, {"hu_outside": -40000}, "hu_outside"),
        (step_wedge, {"steps": []}, "steps"),
        (step_wedge, {"steps": [0, 99999]}, r"steps\[1\]"),
        (step_wedge, {"step_size": (8, 0, 8)}, "step_size"),
        (step_wedge, {"spacing": (1.0, 1.0, 0.0)}, "spacing"),
        (homogeneous_box, {"hu": 32768}, "hu"),
        (homogeneous_box, {"size": (4, -4, 4)}, "size"),
    ],
)
def test_bad_arguments_raise_value_error(function, kwargs, name):
    with pytest.raises(ValueError, match=name):
        function(**kwargs)


def test_error_message_shows_value_and_expectation():
    with pytest.raises(ValueError) as info:
        sphere_shell(size=(64, -2, 64))
    message = str(info.value)
    assert "size" in message and "-2" in message and "positive int" in message


@pytest.mark.parametrize("function", [shepp_logan_head, sphere_shell, step_wedge, homogeneous_box])
def test_arguments_are_keyword_only(function):
    with pytest.raises(TypeError):
        function((8, 8, 8))
