"""lvox.io's one door to VTK: the VTK image reader and PyVista's mesh readers (imported only when a
VTK format is read; the 3D views are :mod:`lvox.viz`'s).

VTK reports bad input through its output window and logger rather than by raising, so every call
here runs under a quiet error catcher and turns what VTK said into one :class:`~lvox.errors.LoadError`
that names the file.

Examples
--------
>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     p = pathlib.Path(d, "t.obj")
...     _ = p.write_text("v 0 0 0\\nv 2 0 0\\nv 0 1 0\\nf 1 2 3\\n")
...     points, triangles = read_mesh(p)
>>> points.shape, triangles.tolist()
((3, 3), [[0, 1, 2]])
"""

from __future__ import annotations

import base64
import binascii
import mmap
import os
import re
from dataclasses import dataclass

import numpy as np
import pyvista as pv
from vtkmodules.util.numpy_support import get_numpy_array_type, vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkDataSetAttributes
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
from vtkmodules.vtkIOLegacy import vtkStructuredPointsReader
from vtkmodules.vtkIOXML import vtkXMLImageDataReader

from lvox.errors import LoadError


def _call(path, what: str, fn):
    """Runs ``fn`` with VTK's messages caught; any VTK error or reader exception becomes a LoadError."""
    failure = None
    with pv.vtk_verbosity("off"), pv.VtkErrorCatcher(send_to_logging=False) as catcher:
        try:
            result = fn()
        except LoadError:
            raise
        except (ValueError, RuntimeError, TypeError, OSError, AttributeError) as e:
            result, failure = None, e
    alerts = [e.alert.strip() for e in catcher.error_events if e.alert and e.alert.strip()]
    if alerts or failure is not None:
        reason = alerts[0] if alerts else str(failure)
        raise LoadError(f"not a readable {what}: {reason}", path=path)
    return result


@dataclass(frozen=True)
class ImageHeader:
    """What a VTK image header says, read before any voxel: grid shape (nz, ny, nx), value type,
    components per voxel, the array used, and the voxel-centre placement.

    Examples
    --------
    >>> import numpy as np
    >>> h = ImageHeader((1, 2, 3), np.dtype(np.int16), 1, "hu", "point", np.eye(4))
    >>> h.nbytes
    12
    """

    shape: tuple[int, int, int]
    dtype: np.dtype
    components: int
    array: str
    association: str
    world_from_voxel: np.ndarray

    @property
    def nbytes(self) -> int:
        """Bytes the voxel array will take once read.

        Examples
        --------
        >>> import numpy as np
        >>> ImageHeader((2, 2, 2), np.dtype(np.float32), 1, "v", "point", np.eye(4)).nbytes
        32
        """
        return int(np.prod(self.shape)) * self.components * self.dtype.itemsize


def _world_from_voxel(origin, spacing, direction, first_index) -> np.ndarray:
    # VTK places index ijk at origin + D @ (spacing * ijk); D is stored row-major.
    d = np.eye(3) if direction is None else np.asarray(direction, float).reshape(3, 3)
    m = np.eye(4)
    m[:3, :3] = d * np.asarray(spacing, float)  # scales the columns
    m[:3, 3] = np.asarray(origin, float) + m[:3, :3] @ np.asarray(first_index, float)
    return m


def _header_of(reader, path) -> ImageHeader:
    info = reader.GetOutputInformation(0)
    extent = info.Get(vtkStreamingDemandDrivenPipeline.WHOLE_EXTENT())
    if extent is None:
        raise LoadError("not a readable VTK image: the header has no WholeExtent", path=path)
    if isinstance(reader, vtkStructuredPointsReader):  # legacy: point scalars, named only once read
        association, field_assoc, names = "point", vtkDataObject.FIELD_ASSOCIATION_POINTS, []
    elif reader.GetNumberOfPointArrays():
        association, field_assoc, names = "point", vtkDataObject.FIELD_ASSOCIATION_POINTS, [
            reader.GetPointArrayName(i) for i in range(reader.GetNumberOfPointArrays())]
    elif reader.GetNumberOfCellArrays():
        association, field_assoc, names = "cell", vtkDataObject.FIELD_ASSOCIATION_CELLS, [
            reader.GetCellArrayName(i) for i in range(reader.GetNumberOfCellArrays())]
    else:
        raise LoadError("VTK image has no point or cell data arrays (no voxel values)", path=path)
    field = vtkDataObject.GetActiveFieldInformation(info, field_assoc, vtkDataSetAttributes.SCALARS)
    if field is None and names:  # no array is marked as the scalars: take the first one
        field = vtkDataObject.GetNamedFieldInformation(info, field_assoc, names[0])
    if field is None:
        raise LoadError("VTK image has no scalar voxel values (SCALARS point data)", path=path)
    name = field.Get(vtkDataObject.FIELD_NAME()) or ""
    vtk_type = field.Get(vtkDataObject.FIELD_ARRAY_TYPE())
    components = field.Get(vtkDataObject.FIELD_NUMBER_OF_COMPONENTS())
    try:
        dtype = np.dtype(get_numpy_array_type(vtk_type))
    except KeyError:
        raise LoadError(f"array {name!r} has VTK type {vtk_type}, which is not a number type", path=path) from None
    # Cell data sits at cell centres: one fewer sample per axis, half a step in.
    lo = np.array(extent[0::2], float)
    points = np.array(extent[1::2]) - np.array(extent[0::2]) + 1
    counts = points
    if association == "cell":
        counts = np.maximum(points - 1, 1)
        lo = lo + np.where(points > 1, 0.5, 0.0)
    if min(counts) < 1:
        raise LoadError(f"VTK image has an empty extent {tuple(extent)}", path=path)
    m = _world_from_voxel(info.Get(vtkDataObject.ORIGIN()) or (0, 0, 0), info.Get(vtkDataObject.SPACING()) or (1, 1, 1),
                          info.Get(vtkDataObject.DIRECTION()), lo)
    nx, ny, nz = (int(c) for c in counts)
    return ImageHeader((nz, ny, nx), dtype, int(components or 1), str(name), association, m)


_XML_TYPE_SIZES = {"Int8": 1, "UInt8": 1, "Int16": 2, "UInt16": 2, "Int32": 4, "UInt32": 4, "Int64": 8, "UInt64": 8,
                   "Float32": 4, "Float64": 8}
_MAX_BLOCK = 1 << 26  # VTK writes 32 KiB compression blocks; a far larger one is a damaged header


def _attributes(text: bytes) -> dict[str, str]:
    return {k.decode(): v.decode("latin-1") for k, v in re.findall(rb'(\w+)\s*=\s*"([^"]*)"', text)}


def _vti_problem(path) -> str | None:
    """Why the binary headers of a VTK XML image disagree with its extent, or None.

    VTK trusts these headers: a damaged block size makes it allocate without bound and abort the
    whole process, so they are checked here before VTK reads the file."""
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
        root = re.search(rb"<VTKFile\b([^>]*)>", buf[: 1 << 16])
        if not root:
            return None
        attrs = _attributes(root.group(1))
        isize = 8 if attrs.get("header_type") == "UInt64" else 4
        order = ">" if attrs.get("byte_order") == "BigEndian" else "<"
        compressed = "compressor" in attrs
        appended = buf.find(b"<AppendedData")
        xml_end = appended if appended >= 0 else len(buf)
        data_start, encoding = None, None
        if appended >= 0:
            tag = re.match(rb"<AppendedData\b([^>]*)>", buf[appended: appended + 4096])
            underscore = buf.find(b"_", appended)
            if not tag or underscore < 0:
                return "its AppendedData section is damaged (truncated file?)"
            encoding, data_start = _attributes(tag.group(1)).get("encoding", "raw"), underscore + 1

        def ints(at: int, count: int, b64: bool) -> list[int] | None:
            if b64:
                chars = 4 * -(-(count * isize) // 3)
                try:
                    raw = base64.b64decode(bytes(buf[at: at + chars]) + b"==")[: count * isize]
                except (binascii.Error, ValueError):
                    return None
            else:
                raw = bytes(buf[at: at + count * isize])
            if len(raw) < count * isize:
                return None
            return np.frombuffer(raw, np.dtype(f"{order}u{isize}"), count).astype(np.int64).tolist()

        tuples = {"PointData": 0, "CellData": 0}
        where = None
        for match in re.finditer(rb"<(Piece|PointData|CellData|DataArray)\b([^>]*)>", buf[:xml_end]):
            kind, a = match.group(1).decode(), _attributes(match.group(2))
            if kind == "Piece":
                e = [int(v) for v in a.get("Extent", "0 0 0 0 0 0").split()]
                points = np.array(e[1::2]) - np.array(e[0::2]) + 1
                tuples = {"PointData": int(np.prod(points)), "CellData": int(np.prod(np.maximum(points - 1, 1)))}
                continue
            if kind != "DataArray":
                where = kind
                continue
            fmt = a.get("format", "ascii")
            if where not in tuples or fmt == "ascii" or a.get("type") not in _XML_TYPE_SIZES:
                continue
            expected = tuples[where] * int(a.get("NumberOfComponents", "1")) * _XML_TYPE_SIZES[a["type"]]
            if fmt == "binary":
                at, b64 = match.end(), True
                while at < len(buf) and buf[at: at + 1].isspace():
                    at += 1
            elif fmt == "appended" and data_start is not None:
                at, b64 = data_start + int(a.get("offset", "0")), encoding == "base64"
            else:
                continue
            name = a.get("Name", "?")
            head = ints(at, 1, b64)
            if head is None:
                return f"array {name!r} ends before its header (truncated file?)"
            if not compressed:
                if head[0] != expected:
                    return f"array {name!r} says it holds {head[0]} bytes, its extent needs {expected} (damaged file?)"
                continue
            blocks = head[0]
            if blocks > expected + 1:
                return f"array {name!r} says it has {blocks} compressed blocks (damaged file?)"
            header = ints(at, 3 + blocks, b64)
            if header is None:
                return f"array {name!r} ends inside its header (truncated file?)"
            _, block, last = header[:3]
            total = 0 if blocks == 0 else (blocks - 1) * block + (last or block)
            if total != expected or block > max(_MAX_BLOCK, expected):
                return (f"array {name!r} says it holds {total} bytes in blocks of {block}, its extent needs {expected} "
                        "(damaged file?)")
            # VTK allocates each compressed block as its header says: a size the file cannot hold, or
            # more than zlib ever makes of a block (its worst case is a few bytes per 16 KiB), is damage.
            sizes = header[3:]
            room = len(buf) - at
            if b64:
                room = room * 3 // 4
            if any(size > block + block // 1000 + 64 for size in sizes) or sum(sizes) > room:
                return f"array {name!r} has compressed block sizes its file cannot hold (damaged file?)"
    return None


def _legacy_problem(path) -> str | None:
    """Why a legacy STRUCTURED_POINTS file cannot hold the voxels its header promises, or None
    (VTK allocates what DIMENSIONS say before it finds out)."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    dataset = re.search(rb"(?mi)^\s*DATASET\s+(\w+)", head)
    if not dataset or dataset.group(1).upper() != b"STRUCTURED_POINTS":
        kind = dataset.group(1).decode("latin-1") if dataset else "no DATASET line"
        return f"legacy VTK file holds {kind}, not image data (STRUCTURED_POINTS); meshes load with load_mesh"
    dims = re.search(rb"(?mi)^\s*DIMENSIONS\s+(\d+)\s+(\d+)\s+(\d+)", head)
    scalars = re.search(rb"(?mi)^\s*SCALARS\s+\S+\s+(\w+)(?:\s+(\d+))?", head)
    if not dims or not scalars:
        return "legacy VTK header has no DIMENSIONS or SCALARS line"
    sizes = {b"bit": 0, b"char": 1, b"unsigned_char": 1, b"short": 2, b"unsigned_short": 2, b"int": 4,
             b"unsigned_int": 4, b"long": 8, b"unsigned_long": 8, b"vtktypeint64": 8, b"vtktypeuint64": 8,
             b"float": 4, b"double": 8}
    itemsize = sizes.get(scalars.group(1).lower())
    if itemsize is None:
        return f"legacy VTK SCALARS type {scalars.group(1).decode('latin-1')!r} is not a number type"
    if re.search(rb"(?mi)^\s*BINARY\s*$", head[:512]):
        needed = int(np.prod([int(d) for d in dims.groups()])) * int(scalars.group(2) or 1) * itemsize
        table = re.search(rb"LOOKUP_TABLE[^\n]*\n", head[scalars.end():])
        have = os.path.getsize(path) - scalars.end() - (table.end() if table else 0)
        if have < needed:
            return f"the binary data hold {max(have, 0)} bytes but DIMENSIONS need {needed} (truncated file?)"
    return None


def _image_reader(path, update: bool):
    """The VTK reader for ``path`` (XML .vti or legacy .vtk), run to its information or its data."""
    with open(path, "rb") as fh:
        legacy = fh.read(14) == b"# vtk DataFile"
    problem = _legacy_problem(path) if legacy else _vti_problem(path)
    if problem:
        raise LoadError(f"not a readable VTK image: {problem}", path=path)

    def run():
        reader = vtkStructuredPointsReader() if legacy else vtkXMLImageDataReader()
        reader.SetFileName(os.fspath(path))
        if update:
            reader.Update()
        else:
            reader.UpdateInformation()
        return reader
    return _call(path, "VTK image", run)


def image_header(path: str | os.PathLike) -> ImageHeader:
    """Reads only the header of a VTK image (XML ``.vti`` or legacy STRUCTURED_POINTS ``.vtk``):
    no voxel data is loaded.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, pyvista as pv
    >>> with tempfile.TemporaryDirectory() as d:
    ...     g = pv.ImageData(dimensions=(4, 3, 2), spacing=(0.5, 1, 2), origin=(10, 0, 0))
    ...     g.point_data["hu"] = np.zeros(24, np.int16)
    ...     g.save(pathlib.Path(d, "v.vti"))
    ...     h = image_header(pathlib.Path(d, "v.vti"))
    >>> h.shape, h.dtype.name, h.world_from_voxel[0].tolist()
    ((2, 3, 4), 'int16', [0.5, 0.0, 0.0, 10.0])
    """
    return _header_of(_image_reader(path, update=False), path)


def read_image(path: str | os.PathLike) -> tuple[np.ndarray, ImageHeader]:
    """Reads a VTK image: (values shaped (nz, ny, nx) or (nz, ny, nx, components), header).

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np, pyvista as pv
    >>> with tempfile.TemporaryDirectory() as d:
    ...     g = pv.ImageData(dimensions=(4, 3, 2))
    ...     g.point_data["hu"] = np.arange(24, dtype=np.int16)
    ...     g.save(pathlib.Path(d, "v.vti"))
    ...     values, header = read_image(pathlib.Path(d, "v.vti"))
    >>> int(values[1, 2, 3]), header.array
    (23, 'hu')
    """
    reader = _image_reader(path, update=True)
    header = _header_of(reader, path)
    image = reader.GetOutput()
    data = image.GetPointData() if header.association == "point" else image.GetCellData()
    array = data.GetArray(header.array) if header.array else data.GetScalars()
    expected = int(np.prod(header.shape))
    if array is None or array.GetNumberOfTuples() != expected:
        got = 0 if array is None else array.GetNumberOfTuples()
        raise LoadError(f"VTK image array {header.array!r} has {got} values, its extent needs {expected} "
                        "(truncated or damaged file?)", path=path)
    # A copy, so that the numbers outlive the VTK reader that owns them.
    values = np.array(vtk_to_numpy(array))
    shape = header.shape if header.components == 1 else (*header.shape, header.components)
    return values.reshape(shape), header


# Points per cell of the fixed-size linear VTK cell types (vertex, line, triangle, pixel, quad, tetra,
# voxel, hexahedron, wedge, pyramid).
_FIXED_CELL_SIZES = {1: 1, 3: 2, 5: 3, 8: 4, 9: 4, 10: 4, 11: 8, 12: 8, 13: 6, 14: 5}
# Variable-size linear types: poly vertex, poly line, triangle strip, polygon, polyhedron.
_VARIABLE_CELL_TYPES = {2, 4, 6, 7, 42}


def _check_cells(data, path) -> None:
    """Refuses cell lists that point outside the point list or are malformed: a damaged file can
    read "successfully" and then crash VTK's filters, so this runs before any filter."""
    n = data.GetNumberOfPoints()
    if isinstance(data, pv.PolyData):
        arrays = [data.GetVerts(), data.GetLines(), data.GetPolys(), data.GetStrips()]
    elif isinstance(data, pv.UnstructuredGrid):
        arrays = [data.GetCells()]
        types = np.asarray(data.celltypes) if data.GetNumberOfCells() else np.zeros(0, np.uint8)
        known = set(_FIXED_CELL_SIZES) | _VARIABLE_CELL_TYPES
        unknown = sorted(set(np.unique(types).tolist()) - known)
        if unknown:
            raise LoadError(f"mesh has cells of VTK types {unknown[:5]}, which lvox does not take (linear cells only)",
                            path=path)
        if len(types):
            sizes = np.diff(vtk_to_numpy(data.GetCells().GetOffsetsArray()))
            expected = np.array([_FIXED_CELL_SIZES.get(int(t), -1) for t in types])
            if ((expected >= 0) & (sizes != expected)).any():
                raise LoadError("mesh has cells whose point count does not match their type (damaged file?)", path=path)
    else:
        return  # structured data: VTK derives its cells from the dimensions
    for cells in arrays:
        if cells is None or cells.GetNumberOfCells() == 0:
            continue
        if not cells.IsValid():
            raise LoadError("mesh cell list is malformed (damaged file?)", path=path)
        ids = vtk_to_numpy(cells.GetConnectivityArray())
        if ids.size and (ids.min() < 0 or ids.max() >= n):
            raise LoadError(f"mesh cells refer to point {int(ids.max() if ids.max() >= n else ids.min())} but there "
                            f"are {n} points (damaged file?)", path=path)


def _triangles_of(data, path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    if isinstance(data, pv.MultiBlock):
        for block in data:
            if block is not None:
                _check_cells(block, path)
        data = data.combine()
    if data is None:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32), None
    _check_cells(data, path)
    if not isinstance(data, pv.PolyData):
        # The outer boundary faces of volumetric cells, wound outward.
        data = data.extract_surface(pass_pointid=False, pass_cellid=False, algorithm="dataset_surface")
    tri = data.triangulate(pass_verts=False, pass_lines=False)  # polygons and strips -> triangles
    points = np.asarray(tri.points, dtype=np.float32).reshape(-1, 3)
    cells = np.asarray(tri.faces, dtype=np.int64)
    if cells.size == 0:
        return points, np.zeros((0, 3), np.int32), None
    cells = cells.reshape(-1, 4)
    if not (cells[:, 0] == 3).all():
        raise ValueError("triangulation left cells that are not triangles")
    triangles = cells[:, 1:].astype(np.int32)
    # A per-triangle reference direction from the file's normals (vertex normals preferred).
    reference = None
    point_normals = tri.GetPointData().GetNormals()
    cell_normals = tri.GetCellData().GetNormals()
    if point_normals is not None and point_normals.GetNumberOfTuples() == len(points):
        reference = vtk_to_numpy(point_normals).astype(np.float64)[triangles].sum(axis=1)
    elif cell_normals is not None and cell_normals.GetNumberOfTuples() == len(triangles):
        reference = vtk_to_numpy(cell_normals).astype(np.float64)
    return points, triangles, reference


def read_mesh(path: str | os.PathLike, *, normals: bool = False):
    """Reads a surface mesh (OBJ, PLY, STL, legacy VTK, VTP, ...) with PyVista's reader for its extension.

    Polygons and strips are triangulated and volumetric data is reduced to its outer surface.
    Returns (points float32 (N, 3), triangles int32 (M, 3)); with ``normals=True`` a third item,
    one reference direction per triangle from the file's vertex (or cell) normals, or None.

    Examples
    --------
    >>> import tempfile, pathlib, pyvista as pv
    >>> with tempfile.TemporaryDirectory() as d:
    ...     pv.Cube().save(pathlib.Path(d, "c.ply"))
    ...     points, triangles, reference = read_mesh(pathlib.Path(d, "c.ply"), normals=True)
    >>> len(triangles), reference is not None
    (12, True)
    """
    def run():
        reader = pv.get_reader(os.fspath(path))
        reader.reader.Update()
        return _triangles_of(pv.wrap(reader.reader.GetOutputDataObject(0)), path)
    points, triangles, reference = _call(path, "mesh", run)
    return (points, triangles, reference) if normals else (points, triangles)
