"""Mesh readers: a box in every format, triangulation of polygons, strips and volumetric cells,
removal of degenerate and non-finite triangles, winding by the file's normals, bad files."""

from __future__ import annotations

import hashlib
import re
import struct
import subprocess
import sys

import numpy as np
import pytest

from lvox.errors import LoadError, LvoxWarning
from lvox.io.mesh import load_mesh, save_obj
from lvox.mesh import Mesh

LO, HI = np.array([-1.0, 2.0, 0.5]), np.array([3.0, 2.5, 6.5])  # an anisotropic box, off the origin
VOLUME = float(np.prod(HI - LO))

# The box as 8 corners and 6 quads wound counter-clockwise seen from outside.
CORNERS = np.array([[x, y, z] for z in (LO[2], HI[2]) for y in (LO[1], HI[1]) for x in (LO[0], HI[0])])
QUADS = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]


def _triangles_of_quads():
    return np.array([t for a, b, c, d in QUADS for t in ((a, b, c), (a, c, d))])


def _signed_volume(mesh: Mesh) -> float:
    v = mesh.vertices.astype(np.float64)[mesh.faces]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def _check_box(mesh: Mesh):
    assert mesh.triangle_count == 12
    np.testing.assert_allclose(mesh.vertices.min(axis=0), LO, atol=1e-6)
    np.testing.assert_allclose(mesh.vertices.max(axis=0), HI, atol=1e-6)
    assert _signed_volume(mesh) == pytest.approx(VOLUME)  # closed and wound outward
    assert mesh.metadata["removed_nonfinite"] == mesh.metadata["removed_degenerate"] == 0


def _obj_text(corners=CORNERS, quads=QUADS) -> str:
    lines = [f"v {x} {y} {z}" for x, y, z in corners] + ["f " + " ".join(str(i + 1) for i in q) for q in quads]
    return "\n".join(lines) + "\n"


def test_obj_box_with_quads(tmp_path):
    p = tmp_path / "box.obj"
    p.write_text(_obj_text())
    mesh = load_mesh(p)
    _check_box(mesh)
    assert mesh.name == "box" and mesh.metadata["normals_from_file"] is False


pv = pytest.importorskip("pyvista")


def _pv_box():
    faces = np.hstack([[4, *q] for q in QUADS])
    return pv.PolyData(CORNERS.astype(np.float64), faces)


@pytest.mark.parametrize("ext", [".ply", ".stl", ".vtk", ".vtp"])
def test_box_in_every_pyvista_format(tmp_path, ext):
    p = tmp_path / f"box{ext}"
    box = _pv_box()
    (box.triangulate() if ext == ".stl" else box).save(p)
    before = hashlib.sha256(p.read_bytes()).digest()
    mesh = load_mesh(p)
    _check_box(mesh)
    assert mesh.metadata["reader"] == "vtk"
    assert hashlib.sha256(p.read_bytes()).digest() == before


def test_ascii_stl_box(tmp_path):
    p = tmp_path / "box.stl"
    _pv_box().triangulate().save(p, binary=False)
    assert p.read_bytes().startswith(b"solid")
    _check_box(load_mesh(p))


def test_ply_quads_are_triangulated(tmp_path):
    p = tmp_path / "quads.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
                 "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
                 "0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n2 1 0\n4 0 1 2 3\n4 1 4 5 2\n")
    mesh = load_mesh(p)
    assert mesh.triangle_count == 4
    np.testing.assert_allclose(mesh.vertices.max(axis=0), [2, 1, 0])
    normals = np.cross(*(mesh.vertices[mesh.faces[:, k]] - mesh.vertices[mesh.faces[:, 0]] for k in (1, 2)))
    assert (normals[:, 2] > 0).all()  # the file's winding (+z) is kept: it has no normals


def test_triangle_strips_are_triangulated(tmp_path):
    p = tmp_path / "strip.vtk"
    points = np.array([[0, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0], [2, 0, 0]], float)
    pv.PolyData(points, strips=[5, 0, 1, 2, 3, 4]).save(p)
    mesh = load_mesh(p)
    assert mesh.triangle_count == 3
    normals = np.cross(*(mesh.vertices[mesh.faces[:, k]] - mesh.vertices[mesh.faces[:, 0]] for k in (1, 2)))
    assert (normals[:, 2] < 0).all()  # a strip alternates its triangles so they all face one way


def test_volumetric_cells_give_their_outer_surface(tmp_path):
    p = tmp_path / "grid.vtk"
    pv.ImageData(dimensions=(3, 3, 3), spacing=(1, 2, 3)).cast_to_unstructured_grid().save(p)
    mesh = load_mesh(p)
    assert mesh.triangle_count == 6 * 4 * 2  # 6 sides, 2x2 quads each, 2 triangles per quad
    np.testing.assert_allclose(mesh.vertices.max(axis=0), [2, 4, 6])
    assert _signed_volume(mesh) == pytest.approx(48.0)


def test_vertex_normals_decide_the_winding(tmp_path):
    # Wound +z, but the file's vertex normals say -z: the triangle is re-wound to face -z.
    p = tmp_path / "flip.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                 "property float nx\nproperty float ny\nproperty float nz\nelement face 1\n"
                 "property list uchar int vertex_indices\nend_header\n"
                 "0 0 0 0 0 -1\n1 0 0 0 0 -1\n0 1 0 0 0 -1\n3 0 1 2\n")
    mesh = load_mesh(p)
    a, b, c = mesh.vertices[mesh.faces[0]]
    assert np.cross(b - a, c - a)[2] < 0
    assert mesh.metadata["reoriented"] == 1 and mesh.metadata["normals_from_file"] is True


def test_box_with_outward_vertex_normals_keeps_its_winding_and_inverted_faces_are_fixed(tmp_path):
    box = _pv_box().triangulate()
    box.point_data["Normals"] = (CORNERS - (LO + HI) / 2).astype(np.float32)  # outward; PLY holds float32
    box.point_data.active_normals_name = "Normals"
    faces = box.faces.reshape(-1, 4).copy()
    faces[:3, 1:] = faces[:3, [1, 3, 2]]  # three triangles wound inward
    box.faces = faces.ravel()
    p = tmp_path / "box.ply"
    box.save(p, recompute_normals=False)  # keep these normals and this winding as they are
    mesh = load_mesh(p)
    _check_box(mesh)
    assert mesh.metadata["reoriented"] == 3


def test_obj_corner_normals_decide_the_winding(tmp_path):
    p = tmp_path / "n.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 -1\nf 1//1 2//1 3//1\n")
    mesh = load_mesh(p)
    assert mesh.faces.tolist() == [[0, 2, 1]] and mesh.metadata["reoriented"] == 1


def test_degenerate_and_nonfinite_triangles_are_removed_and_counted(tmp_path):
    p = tmp_path / "bad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv nan 0 0\nv 0 inf 1\n"
                 "f 1 2 3\n"      # good
                 "f 1 1 2\n"      # repeated index
                 "f 1 2 4\n"      # collinear: zero area
                 "f 1 2 5\n"      # NaN vertex
                 "f 2 3 6\n")     # infinite vertex
    with pytest.warns(LvoxWarning, match=r"bad\.obj: removed 2 degenerate \(zero-area or repeated-vertex\) and 2 "
                                         r"non-finite triangles of 5"):
        mesh = load_mesh(p)
    assert mesh.triangle_count == 1
    assert np.isfinite(mesh.vertices).all()  # unreferenced NaN vertices are dropped too
    assert mesh.metadata["removed_degenerate"] == 2 and mesh.metadata["removed_nonfinite"] == 2
    assert mesh.metadata["file_triangles"] == 5


def test_a_mesh_with_only_degenerate_triangles_is_an_error(tmp_path):
    p = tmp_path / "flat.obj"
    p.write_text("v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\n")
    with pytest.warns(LvoxWarning), pytest.raises(LoadError, match=r"flat\.obj: none of the 1 triangles is usable"):
        load_mesh(p)


def test_metadata_survives_transformed(tmp_path):
    p = tmp_path / "box.obj"
    p.write_text(_obj_text())
    moved = load_mesh(p).transformed(np.diag([2.0, 2.0, 2.0, 1.0]))
    assert moved.metadata["source"] == str(p)


def test_pure_python_obj_reader_without_pyvista(tmp_path, monkeypatch):
    import lvox.io

    monkeypatch.setitem(sys.modules, "lvox.io._vtk", None)  # importing it now raises ImportError
    monkeypatch.delattr(lvox.io, "_vtk", raising=False)
    p = tmp_path / "box.obj"
    p.write_text(_obj_text())
    mesh = load_mesh(p)
    _check_box(mesh)
    assert mesh.metadata["reader"] == "python"
    q = tmp_path / "neg.obj"
    q.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nvn 0 0 -1\nf -3//1 -2//1 -1//1\n")
    assert load_mesh(q).faces.tolist() == [[0, 2, 1]]
    _pv_box().save(tmp_path / "box.ply")
    with pytest.raises(LoadError, match=r"box\.ply: reading \.ply meshes needs PyVista"):
        load_mesh(tmp_path / "box.ply")


def test_save_obj_round_trip(tmp_path):
    p = tmp_path / "box.obj"
    p.write_text(_obj_text())
    mesh = load_mesh(p)
    again = load_mesh(save_obj(tmp_path / "again.obj", mesh))
    np.testing.assert_allclose(again.vertices[again.faces], mesh.vertices[mesh.faces])


def _binary_stl(triangles: int, body: int) -> bytes:
    return b"\0" * 80 + struct.pack("<I", triangles) + b"\0" * body


@pytest.mark.parametrize("name, content, message", [
    ("e.ply", b"", r"e\.ply: file is empty \(0 bytes\)"),
    ("j.ply", b"hello\n", r"j\.ply: not a \.ply mesh: content is not PLY"),
    ("h.ply", b"ply\nformat ascii 1.0\nelement vertex 3\n",
     r"h\.ply: not a \.ply mesh: the header has no end_header line"),
    ("c.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nend_header\n\0\0",
     r"c\.ply: not a \.ply mesh: the data end inside element 'vertex' \(truncated file\?\)"),
    ("s.stl", b"\0" * 40, r"s\.stl: not a \.stl mesh: has 40 bytes, too few for a binary STL"),
    ("t.stl", _binary_stl(2, 60), r"t\.stl: not a \.stl mesh: binary STL header says 2 triangles \(184 bytes\) but "
                                  r"the file has 144 bytes \(truncated file\?\)"),
    ("p.stl", b"ply\nformat ascii 1.0\n", r"p\.stl: not a \.stl mesh: content is PLY, not STL"),
    ("i.vtp", b'<?xml version="1.0"?>\n<VTKFile type="ImageData" version="0.1">', r"i\.vtp: not a \.vtp mesh: "
                                                                                  r"content is VTK XML ImageData"),
    ("l.vtk", b"# vtk DataFile Version 3.0\ntruncated", r"l\.vtk: not a readable mesh"),
    ("x.vtk", b"solid x\n", r"x\.vtk: not a \.vtk mesh: content is not legacy VTK"),
    ("b.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 7\n",
     r"b\.obj: (face indices must refer to the 2 vertices, got 1\.\.7|"
     r"not a \.obj mesh: a face refers to vertex 7, but the file has 2|mesh cells refer to point 6 but there are 2 points)"),
    ("n.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", r"n\.obj: OBJ file has no faces \(\d+ vertices read, no triangles\)"),
    ("z.obj", b"\x00\x01\x02binary", r"z\.obj: not a \.obj mesh: content is binary, not OBJ text"),
])
def test_bad_files_are_clear_errors(tmp_path, name, content, message):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(LoadError, match=message):
        load_mesh(p)


def test_missing_and_unsupported(tmp_path):
    with pytest.raises(LoadError, match="no such mesh file"):
        load_mesh(tmp_path / "nope.ply")
    with pytest.raises(LoadError, match=r"unsupported mesh format '\.fbx'"):
        load_mesh(tmp_path / "m.fbx")


def _in_subprocess(path) -> str:
    """Loads ``path`` in a child process: a reader that crashes must fail this test, not kill the run."""
    code = ("import sys\nfrom lvox.errors import LoadError\nfrom lvox.io.mesh import load_mesh\n"
            "try:\n    m = load_mesh(sys.argv[1])\n    print('OK', m.triangle_count)\n"
            "except LoadError as e:\n    print('LoadError', e)\n")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, f"loading {path.name} crashed the process (rc {out.returncode}): {out.stderr[-500:]}"
    return out.stdout.strip()


def _binary_ply(faces, vertices=4) -> bytes:
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {vertices}\nproperty float x\nproperty float y\n"
              f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    body = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]] + [[2, 0, 0]] * (vertices - 4), "<f4").tobytes()
    for f in faces:
        body += struct.pack("<B", len(f)) + np.array(f, "<i4").tobytes()
    return header.encode() + body


def test_damage_that_crashes_vtk_readers_is_caught_first(tmp_path):
    cases = {
        "cut.ply": (_binary_ply([(0, 1, 2), (0, 2, 3)])[:-5], r"the data end inside element 'face' \(truncated"),
        "index.ply": (_binary_ply([(0, 1, 2), (0, 2, 99)]),
                      r"element 'face' refers to vertex 99, outside the 4 vertices"),
        "index_ascii.ply": (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                            b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                            b"0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", r"element 'face' refers to a vertex outside the 3"),
        "cells.vtk": (b"# vtk DataFile Version 3.0\nbox\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\n"
                      b"POLYGONS 1 4\n3 0 1 99\n", r"mesh cells refer to point 99 but there are 3 points"),
        "version.vtk": (b"# vtk DataFile Version 4.2\nbox\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 0 1 0\n"
                        b"POLYGONS 2 3\nOFFSETS vtktypeint64\n0 3\nCONNECTIVITY vtktypeint64\n0 1 2\n",
                        r"the header says version 4 but the cells are in the version 5 layout"),
    }
    for name, (content, message) in cases.items():
        p = tmp_path / name
        p.write_bytes(content)
        out = _in_subprocess(p)
        assert out.startswith("LoadError") and name in out, out
        assert re.search(message, out), out


def test_ply_with_triangles_and_quads_mixed(tmp_path):
    p = tmp_path / "mixed.ply"
    p.write_bytes(_binary_ply([(0, 1, 2), (0, 1, 2, 3), (1, 4, 2)], vertices=5))
    assert load_mesh(p).triangle_count == 4


def test_damaged_meshes_give_load_errors_only(tmp_path):
    """Every cut and byte flip of each sample file loads or raises LoadError (in one child process)."""
    sources = []
    for ext in (".ply", ".stl", ".vtk", ".vtp"):
        p = tmp_path / f"box{ext}"
        (_pv_box().triangulate() if ext == ".stl" else _pv_box()).save(p)
        sources.append(p)
    p = tmp_path / "box.obj"
    p.write_text(_obj_text())
    sources.append(p)
    damaged = []
    for source in sources:
        data = source.read_bytes()
        variants = [data[:n] for n in range(1, len(data), max(1, len(data) // 25))]
        variants += [data[:at] + bytes(b ^ 0x5A for b in data[at:at + 8]) + data[at + 8:]
                     for at in range(8, len(data), max(8, len(data) // 15))]
        for n, variant in enumerate(variants):
            target = tmp_path / f"d{n}_{source.name}"
            target.write_bytes(variant)
            damaged.append(str(target))
    code = ("import sys, warnings\nwarnings.simplefilter('ignore')\nfrom lvox.errors import LoadError\n"
            "from lvox.io.mesh import load_mesh\nfor p in sys.argv[1:]:\n    print(p, flush=True)\n"
            "    try:\n        load_mesh(p)\n    except LoadError as e:\n        assert p.split('/')[-1] in str(e)\n")
    out = subprocess.run([sys.executable, "-c", code, *damaged], capture_output=True, text=True, timeout=300)
    last = out.stdout.strip().splitlines()[-1:] or ["(none)"]
    assert out.returncode == 0, f"crashed or raised on {last[0]}: {out.stderr[-800:]}"
