"""Mesh files. For now Wavefront OBJ (positions and faces; polygons fan-triangulated); PLY, STL and
VTK formats are added beside it.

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

import os
from pathlib import Path

import numpy as np

from lvox.errors import LoadError
from lvox.io.atomic import write_text
from lvox.mesh import Mesh

MESH_EXTENSIONS = (".obj",)


def _read_obj(path: Path) -> Mesh:
    vertices: list[list[float]] = []
    faces: list[tuple[int, int, int]] = []
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise LoadError(f"cannot read: {e.strerror}", path=path) from None
    for lineno, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            if parts[0] == "v":
                vertices.append([float(x) for x in parts[1:4]])
                if len(vertices[-1]) != 3:
                    raise ValueError("a vertex needs three coordinates")
            elif parts[0] == "f":
                idx = []
                for token in parts[1:]:
                    i = int(token.split("/")[0])
                    # OBJ indices are 1-based; negative ones count back from the last vertex.
                    idx.append(i - 1 if i > 0 else len(vertices) + i)
                if len(idx) < 3:
                    raise ValueError("a face needs at least three vertices")
                faces.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
        except ValueError as e:
            raise LoadError(f"line {lineno}: {e} in {line.strip()!r}", path=path) from None
    if not faces:
        raise LoadError("OBJ file has no faces", path=path)
    try:
        return Mesh(np.array(vertices, np.float32).reshape(-1, 3), np.array(faces, np.int64), name=path.stem)
    except LoadError as e:
        raise LoadError(e.message, path=path) from None


def load_mesh(path: str | os.PathLike) -> Mesh:
    """Reads a mesh file, picking the reader by extension.

    Examples
    --------
    >>> load_mesh("m.fbx")
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: m.fbx: unsupported mesh format '.fbx'; supported: .obj
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in MESH_EXTENSIONS:
        raise LoadError(f"unsupported mesh format {ext!r}; supported: {', '.join(MESH_EXTENSIONS)}", path=path)
    if not path.is_file():
        raise LoadError("no such mesh file", path=path)
    return _read_obj(path)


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
