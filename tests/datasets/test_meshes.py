"""Tests of the procedural mesh scenes (datasets_synthetic.meshes)."""

import numpy as np
import pytest

from datasets_synthetic import atrium, cornell_room, ground_plane


def triangle_normals(part):
    """Unnormalised geometric normals (v1 - v0) x (v2 - v0), in float64."""
    v = part["vertices"].astype(np.float64)
    f = part["faces"]
    return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])


def unit_normals(part):
    n = triangle_normals(part)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def signed_volume(part, reference):
    """Divergence-theorem volume of ``part``.

    Exact for a solid whose only opening lies in a plane through ``reference``.
    """
    v = part["vertices"].astype(np.float64) - np.asarray(reference, dtype=np.float64)
    f = part["faces"]
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def all_vertices(scene):
    return np.concatenate([part["vertices"] for part in scene.values()])


def total_triangles(scene):
    return sum(len(part["faces"]) for part in scene.values())


def check_part(part, min_area):
    """Common contract of a mesh part: dtypes, shapes, indices, colours, clean triangles."""
    assert set(part) == {"vertices", "faces", "albedo", "emission"}
    vertices, faces = part["vertices"], part["faces"]
    assert vertices.dtype == np.float32 and vertices.ndim == 2 and vertices.shape[1] == 3
    assert faces.dtype == np.int32 and faces.ndim == 2 and faces.shape[1] == 3
    assert len(faces) > 0
    assert faces.min() >= 0 and faces.max() < len(vertices)
    assert np.all(np.isfinite(vertices))
    assert len(part["albedo"]) == 3 and all(0.0 <= c <= 1.0 for c in part["albedo"])
    assert len(part["emission"]) == 3 and all(c >= 0.0 for c in part["emission"])
    # No degenerate triangles: distinct indices and a real area.
    assert np.all(faces[:, 0] != faces[:, 1])
    assert np.all(faces[:, 1] != faces[:, 2]) and np.all(faces[:, 0] != faces[:, 2])
    areas = 0.5 * np.linalg.norm(triangle_normals(part), axis=1)
    assert areas.min() > min_area
    # No duplicate faces, whatever their winding; also none repeated through copied vertices.
    assert len(np.unique(np.sort(faces, axis=1), axis=0)) == len(faces)
    corners = np.sort(vertices[faces].reshape(len(faces), 9).view("V12"), axis=1)
    assert len(np.unique(corners, axis=0)) == len(faces)


def point_in_triangles_xz(part, x, z):
    """Whether any triangle of ``part`` covers (x, z) in projection onto the xz plane."""
    v = part["vertices"].astype(np.float64)[part["faces"]][:, :, [0, 2]]
    p = np.array([x, z])

    def side(a, b):
        return (b[:, 0] - a[:, 0]) * (p[1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[0] - a[:, 0])

    s0, s1, s2 = side(v[:, 0], v[:, 1]), side(v[:, 1], v[:, 2]), side(v[:, 2], v[:, 0])
    inside = ((s0 >= 0) & (s1 >= 0) & (s2 >= 0)) | ((s0 <= 0) & (s1 <= 0) & (s2 <= 0))
    return bool(inside.any())


# ---------------------------------------------------------------- Cornell room


@pytest.fixture(scope="module")
def room():
    return cornell_room()


def test_cornell_parts_and_contract(room):
    assert set(room) == {"floor", "ceiling", "back_wall", "left_wall", "right_wall"}
    for part in room.values():
        check_part(part, min_area=1.0)
        assert part["emission"] == (0.0, 0.0, 0.0)


def test_cornell_bounding_box(room):
    v = all_vertices(room)
    assert np.allclose(v.min(axis=0), [-275.0, 0.0, -275.0])
    assert np.allclose(v.max(axis=0), [275.0, 550.0, 275.0])


def test_cornell_part_planes(room):
    planes = {
        "floor": (1, 0.0),
        "ceiling": (1, 550.0),
        "back_wall": (2, -275.0),
        "left_wall": (0, -275.0),
        "right_wall": (0, 275.0),
    }
    for name, (axis, value) in planes.items():
        assert np.allclose(room[name]["vertices"][:, axis], value), name


@pytest.mark.parametrize("subdivisions", [1, 3])
def test_cornell_normals_point_into_the_room(subdivisions):
    scene = cornell_room(subdivisions=subdivisions)
    inward = {
        "floor": (0, 1, 0),
        "ceiling": (0, -1, 0),
        "back_wall": (0, 0, 1),
        "left_wall": (1, 0, 0),
        "right_wall": (-1, 0, 0),
    }
    for name, direction in inward.items():
        normals = unit_normals(scene[name])
        assert np.allclose(normals.mean(axis=0), direction, atol=1e-6), name
        assert np.all(normals @ np.asarray(direction) > 0.999), name


def test_cornell_ceiling_has_the_light_opening(room):
    ceiling = room["ceiling"]
    assert not point_in_triangles_xz(ceiling, 0.0, 0.0)
    assert not point_in_triangles_xz(ceiling, 60.0, 50.0)  # just inside the 130 x 105 hole
    assert point_in_triangles_xz(ceiling, 70.0, 0.0)  # just outside it along x
    assert point_in_triangles_xz(ceiling, 0.0, 57.0)  # just outside it along z
    area = 0.5 * np.linalg.norm(triangle_normals(ceiling), axis=1).sum()
    assert area == pytest.approx(550.0 * 550.0 - 130.0 * 105.0, rel=1e-5)


def test_cornell_colours(room):
    red, green = room["left_wall"]["albedo"], room["right_wall"]["albedo"]
    assert red == pytest.approx((0.63, 0.065, 0.05))
    assert green == pytest.approx((0.14, 0.45, 0.091))
    for name in ("floor", "ceiling", "back_wall"):
        assert room[name]["albedo"] == pytest.approx((0.725, 0.71, 0.68))


@pytest.mark.parametrize("n", [1, 2, 5])
def test_cornell_triangle_count_scales_with_subdivisions(n):
    scene = cornell_room(subdivisions=n)
    assert total_triangles(scene) == 16 * n * n
    assert len(scene["floor"]["faces"]) == 2 * n * n
    assert len(scene["ceiling"]["faces"]) == 8 * n * n


def test_cornell_custom_size():
    scene = cornell_room(width=300.0, height=200.0, depth=400.0, light_opening=[50.0, 20.0])
    v = all_vertices(scene)
    assert np.allclose(v.min(axis=0), [-150.0, 0.0, -200.0])
    assert np.allclose(v.max(axis=0), [150.0, 200.0, 200.0])
    assert not point_in_triangles_xz(scene["ceiling"], 24.0, 9.0)
    assert point_in_triangles_xz(scene["ceiling"], 26.0, 0.0)


def test_cornell_is_deterministic():
    a, b = cornell_room(subdivisions=2), cornell_room(subdivisions=2)
    for name in a:
        assert np.array_equal(a[name]["vertices"], b[name]["vertices"])
        assert np.array_equal(a[name]["faces"], b[name]["faces"])


# ---------------------------------------------------------------- atrium


@pytest.fixture(scope="module")
def sponza():
    return atrium()


def test_atrium_parts_and_contract(sponza):
    assert {"floor", "walls", "columns", "arches"} <= set(sponza)
    assert "banners" in sponza
    for part in sponza.values():
        check_part(part, min_area=0.5)
    red = sponza["banners"]["albedo"]
    assert red[0] > 3 * red[1] and red[0] > 3 * red[2]


@pytest.mark.parametrize("target", [60000, 10000, 25000, 150000])
def test_atrium_triangle_count_near_target(target):
    count = total_triangles(atrium(target_triangles=target))
    assert abs(count - target) <= 0.15 * target, count


def test_atrium_default_count(sponza):
    assert 51000 <= total_triangles(sponza) <= 69000


def test_atrium_bounds(sponza):
    v = all_vertices(sponza)
    assert np.allclose(v.min(axis=0), [-600.0, 0.0, -300.0])
    assert v.max(axis=0)[0] == pytest.approx(600.0) and v.max(axis=0)[2] == pytest.approx(300.0)
    assert v.max(axis=0)[1] <= 500.0 + 1e-3
    assert np.allclose(sponza["floor"]["vertices"][:, 1], 0.0)


@pytest.mark.parametrize("size", [{}, {"length": 800.0, "width": 700.0, "height": 400.0}])
def test_atrium_centre_is_free(size):
    scene = atrium(target_triangles=10000, **size)
    free = min(size.get("length", 1200.0), size.get("width", 600.0)) / 4.0
    assert free >= 150.0
    for name, part in scene.items():
        if name == "floor":
            continue
        tri = part["vertices"][part["faces"]]
        lo, hi = tri.min(axis=1), tri.max(axis=1)
        overlaps = (lo[:, 0] < free) & (hi[:, 0] > -free) & (lo[:, 2] < free) & (hi[:, 2] > -free)
        assert not overlaps.any(), name
    assert point_in_triangles_xz(scene["floor"], 0.0, 0.0)


def test_atrium_surfaces_face_the_nave(sponza):
    assert np.all(unit_normals(sponza["floor"]) @ [0, 1, 0] > 0.999)
    # Side walls face the nave.
    walls = sponza["walls"]
    z = walls["vertices"][walls["faces"]][:, 0, 2]
    nz = unit_normals(walls)[:, 2]
    assert np.all(np.sign(nz) == -np.sign(z)) and np.all(np.abs(nz) > 0.999)
    # Banners face the nave too.
    banners = sponza["banners"]
    z = banners["vertices"][banners["faces"]][:, 0, 2]
    assert np.all(np.sign(unit_normals(banners)[:, 2]) == -np.sign(z))


def test_atrium_solids_face_outwards(sponza):
    # Columns stand open only on the floor plane: a positive volume means outward normals,
    # and it must exceed the volume of the shafts alone (14 columns, radius ~17 mm, 210 mm).
    volume = signed_volume(sponza["columns"], (0.0, 0.0, 0.0))
    assert volume > 14 * np.pi * 16.0**2 * 180.0
    # Arcades are closed except at their top plane.
    arches = sponza["arches"]
    top = float(arches["vertices"][:, 1].max())
    assert signed_volume(arches, (0.0, top, 0.0)) > 0.0
    # The curved intrados (and the flat undersides and ends) never face up: the arch
    # centre lies below them, on the springing line.
    normals = unit_normals(arches)
    not_front_or_back = np.abs(normals[:, 2]) < 0.5
    assert np.all(normals[not_front_or_back, 1] < 1e-6)
    assert (normals[not_front_or_back, 1] < -0.5).sum() > 100


def test_atrium_column_sides_face_outwards(sponza):
    # The axes are the centres of the columns' top faces (their highest vertices).
    columns = sponza["columns"]
    v = columns["vertices"].astype(np.float64)
    tops = v[v[:, 1] == v[:, 1].max()]
    axes = []
    for row in (tops[tops[:, 2] < 0], tops[tops[:, 2] > 0]):
        row = row[np.argsort(row[:, 0])]
        # A column's top is < 60 mm across; neighbouring columns are > 100 mm apart.
        breaks = np.flatnonzero(np.diff(row[:, 0]) > 60.0) + 1
        axes += [group[:, [0, 2]].mean(axis=0) for group in np.split(row, breaks)]
    axes = np.array(axes)
    assert len(axes) == 14
    centroids = v[columns["faces"]].mean(axis=1)[:, [0, 2]]
    nearest = axes[np.argmin(((centroids[:, None, :] - axes[None]) ** 2).sum(-1), axis=1)]
    normals = unit_normals(columns)
    sides = np.abs(normals[:, 1]) < 0.5
    radial = centroids - nearest
    outward = (normals[:, [0, 2]] * radial).sum(axis=1)
    assert sides.sum() > len(normals) // 2
    assert np.all(outward[sides] > 0.0)
    # Flat rings (base tops, capital tops) face up.
    flat = np.abs(normals[:, 1]) > 0.999
    assert flat.any() and np.all(normals[flat, 1] > 0.0)


def test_atrium_is_deterministic():
    a, b = atrium(target_triangles=10000), atrium(target_triangles=10000)
    for name in a:
        assert np.array_equal(a[name]["vertices"], b[name]["vertices"])
        assert np.array_equal(a[name]["faces"], b[name]["faces"])


# ---------------------------------------------------------------- ground plane


def test_ground_plane():
    scene = ground_plane()
    assert set(scene) == {"ground"}
    ground = scene["ground"]
    check_part(ground, min_area=1.0)
    assert len(ground["faces"]) == 2
    assert np.allclose(ground["vertices"][:, 1], 0.0)
    assert np.allclose(ground["vertices"].min(axis=0), [-500.0, 0.0, -500.0])
    assert np.allclose(ground["vertices"].max(axis=0), [500.0, 0.0, 500.0])
    assert np.all(unit_normals(ground) @ [0, 1, 0] > 0.999)
    assert ground["albedo"] == (0.8, 0.8, 0.8)
    assert ground_plane(size=2.0, albedo=[0.1, 0.2, 0.3])["ground"]["albedo"] == (0.1, 0.2, 0.3)


# ---------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(
    "function, kwargs, name",
    [
        (cornell_room, {"width": 0.0}, "width"),
        (cornell_room, {"height": -1.0}, "height"),
        (cornell_room, {"depth": "deep"}, "depth"),
        (cornell_room, {"light_opening": (600.0, 100.0)}, "light_opening"),
        (cornell_room, {"light_opening": (100.0,)}, "light_opening"),
        (cornell_room, {"light_opening": (100.0, 0.0)}, "light_opening"),
        (cornell_room, {"subdivisions": 0}, "subdivisions"),
        (cornell_room, {"subdivisions": 1.5}, "subdivisions"),
        (atrium, {"target_triangles": 0}, "target_triangles"),
        (atrium, {"target_triangles": 100}, "target_triangles"),
        (atrium, {"target_triangles": 60000.0}, "target_triangles"),
        (atrium, {"length": -5.0}, "length"),
        (atrium, {"width": 0.0}, "width"),
        (atrium, {"height": float("inf")}, "height"),
        (ground_plane, {"size": -1.0}, "size"),
        (ground_plane, {"albedo": (1.2, 0.5, 0.5)}, "albedo"),
        (ground_plane, {"albedo": (0.5, 0.5)}, "albedo"),
    ],
)
def test_bad_arguments_raise_value_error(function, kwargs, name):
    with pytest.raises(ValueError, match=name):
        function(**kwargs)


@pytest.mark.parametrize("function", [cornell_room, atrium, ground_plane])
def test_arguments_are_keyword_only(function):
    with pytest.raises(TypeError):
        function(100.0)
