"""Mesh files: Wavefront OBJ, PLY, STL, legacy VTK (.vtk) and VTK XML poly data (.vtp).

All formats are read through PyVista (:func:`lvox.io._vtk.read_mesh`: polygons and strips are
triangulated, volumetric cells reduced to their outer surface); without PyVista, OBJ still loads
with a small pure-Python reader. After reading, triangles with a non-finite vertex, a repeated
vertex index or zero area are removed (counted in ``Mesh.metadata`` and reported as an
LvoxWarning). lvox shades with flat geometric normals, so where the file has normals each triangle
is wound to agree with them (one-sided emission then faces the way the file meant); otherwise the
file's winding is kept.

Examples
--------
>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     p = pathlib.Path(d, "t.obj")
...     _ = p.write_text("v 0 0 0\\nv 1 0 0\\nv 1 1 0\\nv 0 1 0\\nf 1 2 3 4\\n")
...     load_mesh(p).triangle_count
2
"""

from __future__ import annotations

import mmap
import os
import re
import warnings
from pathlib import Path

import numpy as np

from lvox.errors import LoadError, LvoxWarning
from lvox.atomic import write_text
from lvox.io.files import regular_file
from lvox.io.memory import format_size, require_memory
from lvox.mesh import Mesh

MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".vtk", ".vtp")

# Twice a triangle's area below this fraction of its longest edge squared counts as zero area.
_ZERO_AREA = 1e-12


def _read_obj(path: Path):
    """Pure-Python OBJ: (vertices, triangles, per-triangle reference normal or None)."""
    vertices: list[list[float]] = []
    normals: list[list[float]] = []
    faces: list[tuple[int, int, int]] = []
    reference: list[list[float]] = []
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise LoadError(f"cannot read: {e.strerror}", path=path) from None
    for lineno, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            if parts[0] in ("v", "vn"):
                xyz = [float(x) for x in parts[1:4]]
                if len(xyz) != 3:
                    raise ValueError(f"'{parts[0]}' needs three coordinates")
                (vertices if parts[0] == "v" else normals).append(xyz)
            elif parts[0] == "f":
                idx, nidx = [], []
                for token in parts[1:]:
                    fields = token.split("/")
                    i = int(fields[0])
                    # OBJ indices are 1-based; negative ones count back from the last element.
                    idx.append(i - 1 if i > 0 else len(vertices) + i)
                    n = int(fields[2]) if len(fields) > 2 and fields[2] else 0
                    nidx.append(n - 1 if n > 0 else len(normals) + n if n < 0 else None)
                if len(idx) < 3:
                    raise ValueError("a face needs at least three vertices")
                for k in range(1, len(idx) - 1):
                    corners = (0, k, k + 1)
                    faces.append(tuple(idx[c] for c in corners))
                    ns = [nidx[c] for c in corners]
                    if all(n is not None and 0 <= n < len(normals) for n in ns):
                        reference.append(list(np.sum([normals[n] for n in ns], axis=0)))
                    else:
                        reference.append([0.0, 0.0, 0.0])
        except ValueError as e:
            raise LoadError(f"line {lineno}: {e} in {line.strip()!r}", path=path) from None
    v = np.array(vertices, np.float32).reshape(-1, 3)
    f = np.array(faces, np.int64).reshape(-1, 3)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise LoadError(f"face indices must refer to the {len(v)} vertices, got {f.min() + 1}..{f.max() + 1} "
                        "(1-based)", path=path)
    ref = np.array(reference, np.float64).reshape(-1, 3) if normals else None
    return v, f, ref


_PLY_INDEX_LISTS = ("vertex_indices", "vertex_index")
_PLY_NUMBER = re.compile(rb"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|[-+]?(nan|inf|NaN|Inf|NAN|INF)")
_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def _ply_header(buf) -> tuple[str, list, int]:
    """(format, [(element, count, [(list-length dtype or None, value dtype, name)])], first data byte)."""
    end = buf.find(b"end_header", 0, 1 << 16)
    if end < 0:
        raise ValueError("the header has no end_header line (truncated file?)")
    start = buf.find(b"\n", end)
    if start < 0:
        raise ValueError("the file ends right after end_header (truncated file?)")
    if bytes(buf[end:start]).strip() != b"end_header" or (end > 0 and buf[end - 1: end] not in (b"\n", b"\r")):
        # A reader that splits words differently would start the data elsewhere: damage either way.
        raise ValueError(f"the end_header line reads {bytes(buf[end:start]).strip()[:40]!r} (damaged header?)")
    fmt, elements = None, []
    # Lines end at "\n" only, as for VTK's reader: splitlines() would also break at \x0b or \x1c, and a
    # "comment ...\x0belement vertex 32" would then declare an element VTK never sees (and crashes on).
    for number, raw in enumerate(bytes(buf[:end]).decode("latin-1").split("\n")[1:], start=2):
        words = raw.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) == 3 and words[1] in ("ascii", "binary_little_endian",
                                                                      "binary_big_endian"):
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements and len(words) == 3 and words[1] in _PLY_TYPES:
            elements[-1][2].append((None, np.dtype(_PLY_TYPES[words[1]]), words[2]))
        elif (words[0] == "property" and elements and len(words) == 5 and words[1] == "list"
              and words[2] in _PLY_TYPES and words[3] in _PLY_TYPES and _PLY_TYPES[words[2]][0] in "iu"):
            elements[-1][2].append((np.dtype(_PLY_TYPES[words[2]]), np.dtype(_PLY_TYPES[words[3]]), words[4]))
        else:
            raise ValueError(f"header line {number} {raw.strip()[:60]!r} is not valid PLY")
    if fmt is None:
        raise ValueError("the header has no valid 'format' line")
    return fmt, elements, start + 1


class _PlyDamage(ValueError):
    pass


def _ply_binary_end(buf, pos: int, count: int, props, order: str, vertices: int | None) -> int:
    """Byte just past ``count`` binary records. Raises _PlyDamage when they do not fit in ``buf``,
    a list length is negative or (``vertices`` given) a vertex index list points outside [0, vertices)."""
    if all(c is None for c, _v, _n in props):
        end = pos + count * sum(v.itemsize for _c, v, _n in props)
        if end > len(buf):
            raise _PlyDamage("the data end inside element {} (truncated file?)")
        return end
    if count == 0:
        return pos

    def length(at, c):
        if at + c.itemsize > len(buf):
            raise _PlyDamage("the data end inside element {} (truncated file?)")
        n = int(np.frombuffer(buf, c.newbyteorder(order), 1, at)[0])
        if n < 0:
            raise _PlyDamage("element {} has a negative list length (damaged file?)")
        return n

    def check(values, name):
        if vertices is None or name not in _PLY_INDEX_LISTS or not values.size:
            return
        if values.min() < 0 or values.max() >= vertices:
            bad = int(values.max() if values.max() >= vertices else values.min())
            raise _PlyDamage(f"element {{}} refers to vertex {bad}, outside the {vertices} vertices (damaged file?)")

    # Fast path: every record has the first record's list lengths (all triangles, say).
    lists, size = [], 0
    for c, v, name in props:
        if c is None:
            size += v.itemsize
            continue
        n = length(pos + size, c)
        lists.append((size, c, n, v, name))
        size += c.itemsize + n * v.itemsize
    if pos + count * size <= len(buf) and all(
            (np.ndarray((count,), c.newbyteorder(order), buf, pos + off, (size,)) == n).all()
            for off, c, n, _v, _name in lists):
        for off, c, n, v, name in lists:
            for item in range(n):
                check(np.ndarray((count,), v.newbyteorder(order), buf, pos + off + c.itemsize + item * v.itemsize,
                                 (size,)), name)
        return pos + count * size
    for _ in range(count):  # mixed polygons: walk record by record
        for c, v, name in props:
            if c is None:
                pos += v.itemsize
                continue
            n = length(pos, c)
            pos += c.itemsize
            if pos + n * v.itemsize > len(buf):
                raise _PlyDamage("the data end inside element {} (truncated file?)")
            check(np.frombuffer(buf, v.newbyteorder(order), n, pos), name)
            pos += n * v.itemsize
    if pos > len(buf):
        raise _PlyDamage("the data end inside element {} (truncated file?)")
    return pos


def _ply_problem(path: Path) -> str | None:
    """Why a PLY file's structure is broken, or None. VTK's PLY reader crashes the process on
    truncated or damaged data instead of reporting it, so the structure is walked here first."""
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
        try:
            fmt, elements, pos = _ply_header(buf)
        except ValueError as e:
            return str(e)
        vertices = next((count for name, count, _ in elements if name == "vertex"), 0)
        for name, count, props in elements:
            # VTK's reader frees memory it never allocated when a face element lacks its index list.
            if name == "face" and count and not any(
                    c is not None and n in _PLY_INDEX_LISTS for c, _v, n in props):
                return "element 'face' has no 'vertex_indices' list property"
        if fmt == "ascii":
            tokens = bytes(buf[pos:]).split()
            # Each property takes at least one token: a declared count the data cannot hold is damage,
            # found before walking (a count of 10^12 would otherwise be walked record by record).
            need = sum(count * len(props) for _name, count, props in elements)
            if need > len(tokens):
                big = max(elements, key=lambda e: e[1] * len(e[2]))
                return (f"the header declares {big[1]} {big[0]!r} records but the data hold only {len(tokens)} "
                        "values (truncated file, or a damaged element count?)")
            at = 0
            for name, count, props in elements:
                if not props:
                    continue
                if all(c is None for c, _v, _p in props):  # plain values only: checked in one C-level pass
                    values = tokens[at: at + count * len(props)]
                    if len(values) < count * len(props):
                        return f"element {name!r} ends early (truncated file?)"
                    if not all(map(_PLY_NUMBER.fullmatch, values)):
                        bad = next(t for t in values if not _PLY_NUMBER.fullmatch(t))
                        return f"element {name!r} has the value {bad[:20]!r}, not a number"
                    at += len(values)
                    continue
                if len(props) == 1 and at < len(tokens) and tokens[at].isdigit():
                    # One list per record, all of the first record's length (faces of triangles): sliced.
                    first, width = tokens[at], int(tokens[at]) + 1
                    block = tokens[at: at + count * width]
                    if len(block) == count * width and block[::width].count(first) == count:
                        del block[::width]
                        if not all(map(bytes.isdigit, block)):
                            return f"element {name!r} ends early or has a bad list length (truncated file?)"
                        if name == "face" and props[0][2] in _PLY_INDEX_LISTS and block and (
                                max(map(len, block)) > 18 or int(np.array(block).astype(np.int64).max()) >= vertices):
                            return f"element 'face' refers to a vertex outside the {vertices} vertices (damaged file?)"
                        at += count * width
                        continue
                for _ in range(count):
                    for c, _v, prop in props:
                        if c is None:
                            # VTK's ascii reader is undefined on a value that is not a number (a fuzzed
                            # "2-1e30875" made it allocate without bound and crash).
                            if at >= len(tokens):
                                return f"element {name!r} ends early (truncated file?)"
                            if not _PLY_NUMBER.fullmatch(tokens[at]):
                                return f"element {name!r} has the value {tokens[at][:20]!r}, not a number"
                            at += 1
                            continue
                        if at >= len(tokens) or not tokens[at].isdigit():
                            return f"element {name!r} ends early or has a bad list length (truncated file?)"
                        n = int(tokens[at])
                        if name == "face" and prop in _PLY_INDEX_LISTS:
                            items = tokens[at + 1: at + 1 + n]
                            if not all(t.isdigit() and int(t) < vertices for t in items):
                                return f"element 'face' refers to a vertex outside the {vertices} vertices " \
                                       "(damaged file?)"
                        at += 1 + n
                if at > len(tokens):
                    return f"the data end inside element {name!r} (truncated file?)"
            return None
        order = "<" if fmt == "binary_little_endian" else ">"
        for name, count, props in elements:
            try:
                pos = _ply_binary_end(buf, pos, count, props, order, vertices if name == "face" else None)
            except _PlyDamage as e:
                return str(e).format(repr(name))
    return None


_OBJ_REFERENCE = re.compile(rb"(?:^|\s)([-+]?\d+)(?:/([-+]?\d*))?(?:/([-+]?\d*))?")


def _obj_problem(path: Path) -> str | None:
    """A face that refers to a vertex, texture coordinate or normal the file does not have, or None.
    VTK's OBJ reader follows such an index out of its arrays and crashes the process, so every face
    is checked here first (regular expressions and numpy: a fraction of a second per 100k faces)."""
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
        counts = [len(re.findall(rb"(?m)^" + key + rb"[ \t]", buf)) for key in (b"v", b"vt", b"vn")]
        faces = b"\n".join(re.findall(rb"(?m)^f[ \t]([^\r\n]*)", buf))
    references = _OBJ_REFERENCE.findall(faces)
    for column, (name, count) in enumerate(zip(("vertex", "texture coordinate", "normal"), counts)):
        found = [g[column] for g in references if g[column]]
        if not found:
            continue
        try:
            index = np.array(found).astype(np.int64)
        except (ValueError, OverflowError):
            return f"a face has a {name} index that is not a number"
        if (index == 0).any() or (index > count).any() or (index < -count).any():
            bad = int(index[(index == 0) | (index > count) | (index < -count)][0])
            return f"a face refers to {name} {bad}, but the file has {count} (1-based; negative counts back)"
    return None


def _content_problem(path: Path, ext: str) -> str | None:
    """Why the first bytes do not look like ``ext``, or None."""
    with open(path, "rb") as fh:
        head = fh.read(1024)
    size = path.stat().st_size
    kinds = {b"ply": "PLY", b"# vtk DataFile": "legacy VTK", b"<?xml": "XML", b"<VTKFile": "VTK XML"}
    found = next((name for magic, name in kinds.items() if head.lstrip().startswith(magic)), None)
    if ext == ".ply":
        if not head.startswith(b"ply"):
            return f"content is {found or 'not PLY'} (a PLY file starts with 'ply')"
        return _ply_problem(path)
    if ext == ".vtk":
        if not head.startswith(b"# vtk DataFile"):
            return f"content is {found or 'not legacy VTK'} (a legacy VTK file starts with '# vtk DataFile')"
        # Version 5 files list cells as OFFSETS and CONNECTIVITY; an older version number makes VTK
        # parse those as old-style cells, and it crashes doing so.
        version = re.match(rb"# vtk DataFile Version (\d+)", head)
        if version and int(version.group(1)) < 5:
            with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
                if buf.find(b"\nOFFSETS ") >= 0:
                    return (f"the header says version {version.group(1).decode()} but the cells are in the "
                            "version 5 layout (OFFSETS/CONNECTIVITY): damaged file?")
    if ext == ".vtp":
        match = re.search(rb'<VTKFile[^>]*?\btype\s*=\s*"(\w+)"', head)
        if not match:
            return f"content is {found or 'not VTK XML'} (expected <VTKFile type=\"PolyData\">)"
        if match.group(1) != b"PolyData":
            return f"content is VTK XML {match.group(1).decode()}, not PolyData"
    if ext == ".obj" and (b"\0" in head or found in ("PLY", "legacy VTK", "VTK XML")):
        return f"content is {found or 'binary'}, not OBJ text"
    if ext == ".obj":
        return _obj_problem(path)
    if ext == ".stl":
        is_ascii = head.lstrip().startswith(b"solid") and (b"facet" in head or b"endsolid" in head)
        if not is_ascii:
            if found:
                return f"content is {found}, not STL"
            if size < 84:
                return f"has {size} bytes, too few for a binary STL (84-byte header)"
            count = int.from_bytes(head[80:84], "little")
            if size != 84 + 50 * count:
                return (f"binary STL header says {count} triangles ({84 + 50 * count} bytes) but the file has "
                        f"{size} bytes (truncated file?)")
    return None


def _clean(vertices: np.ndarray, faces: np.ndarray, reference, path: Path):
    """Drops non-finite and degenerate triangles and winds the rest by the reference normals."""
    v = vertices.astype(np.float64)
    corners = v[faces]
    finite = np.isfinite(corners).all(axis=(1, 2))
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    with np.errstate(invalid="ignore", over="ignore"):
        cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        longest = np.max([np.sum((corners[:, a] - corners[:, b]) ** 2, axis=1) for a, b in ((0, 1), (1, 2), (2, 0))],
                         axis=0)
        flat = np.linalg.norm(cross, axis=1) <= _ZERO_AREA * longest
    nonfinite = ~finite
    degenerate = finite & (repeated | flat)
    keep = finite & ~degenerate
    faces, cross = faces[keep], cross[keep]
    reoriented = 0
    if reference is not None:
        ref = np.asarray(reference, np.float64)[keep]
        with np.errstate(invalid="ignore"):
            flip = np.einsum("ij,ij->i", cross, ref) < 0  # NaN or zero references keep the winding
        faces = faces.copy()
        faces[flip] = faces[flip][:, [0, 2, 1]]
        reoriented = int(flip.sum())
    if not np.isfinite(v).all():
        # Unreferenced vertices go too, so no NaN remains in the vertex list (bounds stay finite).
        used, faces = np.unique(faces.ravel(), return_inverse=True)
        vertices = vertices[used]
        faces = faces.reshape(-1, 3)
    counts = {"removed_nonfinite": int(nonfinite.sum()), "removed_degenerate": int(degenerate.sum()),
              "reoriented": reoriented}
    removed = counts["removed_nonfinite"] + counts["removed_degenerate"]
    if removed:
        warnings.warn(f"{path}: removed {counts['removed_degenerate']} degenerate (zero-area or repeated-vertex) and "
                      f"{counts['removed_nonfinite']} non-finite triangles of {len(keep)}", LvoxWarning, stacklevel=3)
    return vertices, faces, counts


def _read(path: Path, ext: str):
    try:
        from lvox.io import _vtk
    except ImportError:
        if ext == ".obj":
            return _read_obj(path) + ("python",)
        raise LoadError(f"reading {ext} meshes needs PyVista/VTK (pip install pyvista, or lvox[formats]); "
                        "only .obj loads without it", path=path) from None
    points, triangles, reference = _vtk.read_mesh(path, normals=True)
    # VTK's OBJ reader passes indices beyond the vertex list through unchecked.
    if triangles.size and (triangles.min() < 0 or triangles.max() >= len(points)):
        raise LoadError(f"face indices must refer to the {len(points)} vertices, got "
                        f"{triangles.min() + 1}..{triangles.max() + 1} (1-based)", path=path)
    return points, triangles.astype(np.int64), reference, "vtk"


#: Peak bytes a mesh reader holds per byte of the file (text parsing and VTK's copies).
_READ_BYTES_PER_FILE_BYTE = 8


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Reads a mesh file (.obj, .ply, .stl, .vtk, .vtp) into a triangle Mesh named after the file.

    ``mesh.metadata`` holds the source, the reader, the triangle count in the file and how many
    triangles were removed (``removed_nonfinite``, ``removed_degenerate``) or re-wound to agree
    with the file's normals (``reoriented``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "t.obj")
    ...     _ = p.write_text("v 0 0 0\\nv 1 0 0\\nv 0 1 0\\nvn 0 0 -1\\nf 1//1 2//1 3//1\\n")
    ...     m = load_mesh(p)
    >>> m.faces.tolist(), m.metadata["reoriented"]
    ([[0, 2, 1]], 1)
    >>> load_mesh("m.fbx")
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: m.fbx: unsupported mesh format '.fbx'; supported: .obj, .ply, .stl, .vtk, .vtp
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in MESH_EXTENSIONS:
        raise LoadError(f"unsupported mesh format {ext!r}; supported: {', '.join(MESH_EXTENSIONS)}", path=path)
    if path.is_dir():
        raise LoadError("is a directory, not a mesh file", path=path)
    size = regular_file(path, what="mesh").stat().st_size
    if size == 0:
        raise LoadError("file is empty (0 bytes)", path=path)
    # Readers hold the parsed arrays and VTK's copies: a few times the file's bytes.
    require_memory(size * _READ_BYTES_PER_FILE_BYTE, f"reading this {format_size(size)} mesh", "decimate it first",
                   path=path)
    problem = _content_problem(path, ext)
    if problem:
        raise LoadError(f"not a {ext} mesh: {problem}", path=path)
    vertices, faces, reference, reader = _read(path, ext)
    if len(faces) == 0:
        raise LoadError(f"{ext[1:].upper()} file has no faces ({len(vertices)} vertices read, no triangles)", path=path)
    total = len(faces)
    vertices, faces, counts = _clean(vertices, faces, reference, path)
    if len(faces) == 0:
        raise LoadError(f"none of the {total} triangles is usable (all degenerate or non-finite)", path=path)
    metadata = {"source": str(path), "reader": reader, "file_triangles": total,
                "normals_from_file": reference is not None, **counts}
    try:
        return Mesh(vertices, faces, name=path.stem, metadata=metadata)
    except LoadError as e:
        raise LoadError(e.message, path=path) from None


def save_obj(path: str | os.PathLike, mesh: Mesh) -> Path:
    """Writes a mesh as OBJ (atomically).

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> m = Mesh(np.eye(3), np.array([[0, 1, 2]]))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     load_mesh(save_obj(pathlib.Path(d, "m.obj"), m)).vertices.tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    lines = [f"# {mesh.name}, written by lvox"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    return write_text(path, "\n".join(lines) + "\n")
