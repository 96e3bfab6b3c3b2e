"""One entry point for every data file lvox reads: :func:`load` looks at the content first and the
name second, and hands the file to the reader for its kind.

=================  ============================================================  ===============================
kind               recognised by                                                 reader
=================  ============================================================  ===============================
DICOM              ``DICM`` at byte 128, or ``.dcm``; a folder of such files     ``lvox.io.dicom.load_dicom``
volume file        NumPy / NRRD / NIfTI / MetaImage / VTK-XML image magic,       ``lvox.io.formats.load_volume_file``
                   or .npy .npz .nrrd .nhdr .nii .nii.gz .hdr .mha .mhd .vti;
                   legacy .vtk with ``DATASET STRUCTURED_POINTS``
classified or      .npz with ``sigma_t``/``density`` + ``albedo``, or ``rgb``;   ``...numpy_files.load_npz_classified``
colour volume      .vti with such named arrays, or one 3-component array         ``...vtk_image.load_vti_classified``
                   .nrrd with a first axis of 3 RGB samples, .nii RGB24 or       ``...nrrd.load_nrrd_classified``
                   5-D (x, y, z, 1, 3); a pair NAME.sigma_t.nrrd (.nii) with     ``...nifti.load_nifti_classified``
                   NAME.albedo.nrrd (.nii) beside it
mesh               .obj .ply .stl .vtp, ``ply`` magic; legacy .vtk POLYDATA      ``lvox.io.mesh.load_mesh``
raw volume         .raw .img .bin, or any other binary file with a sidecar or    ``lvox.io.raw.load_raw``
                   raw options; a folder of other files: raw slices              ``lvox.io.raw.load_raw_folder``
=================  ============================================================  ===============================

When the content says one format and the name another, the content wins (a DICOM file named
``scan.nrrd`` is read as DICOM); readers that pick their decoder by the name then need the right
extension, and the error says so.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     p = pathlib.Path(d, "v.raw")
...     _ = p.write_bytes(np.zeros(8, np.int16).tobytes())
...     detect(p).reader, load(p, dims=(2, 2, 2)).dims
('raw', (2, 2, 2))
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import stat
import zlib
from pathlib import Path
from typing import NamedTuple

from lvox.errors import LoadError

#: Extensions read by ``lvox.io.formats.load_volume_file``, and the format each names.
VOLUME_FORMATS = {".npy": "npy", ".npz": "npz", ".nrrd": "nrrd", ".nhdr": "nrrd", ".nii": "nifti",
                  ".nii.gz": "nifti", ".hdr": "nifti", ".mha": "metaimage", ".mhd": "metaimage", ".vti": "vti"}
#: Extensions read by ``lvox.io.mesh.load_mesh`` (``.vtk`` is decided by its content).
MESH_FORMATS = {".obj": "obj", ".ply": "ply", ".stl": "stl", ".vtp": "vtp", ".vtk": "vtk"}
DICOM_EXTENSIONS = (".dcm", ".dicom")
#: Options that make an unrecognised file a raw volume.
RAW_OPTIONS = ("dims", "dtype", "endian", "offset", "spacing", "origin", "slope", "intercept", "order",
               "outside_value")
SUPPORTED = ("DICOM (a .dcm file or a folder of DICOM files), volume files (.npy .npz .nrrd .nhdr .nii .nii.gz "
             ".hdr .mha .mhd .vti, legacy .vtk image data), meshes (.obj .ply .stl .vtp, legacy .vtk polydata), raw "
             "volumes (.raw .img .bin or any file or slice folder with a sidecar <name>.json or dims=)")

# (module, function) of each reader, imported only when used.
_READERS = {
    "dicom": ("lvox.io.dicom", "load_dicom"),
    "volume": ("lvox.io.formats", "load_volume_file"),
    "mesh": ("lvox.io.mesh", "load_mesh"),
    "raw": ("lvox.io.raw", "load_raw"),
    "raw_folder": ("lvox.io.raw", "load_raw_folder"),
}
_SNIFF_BYTES = 1024
# How many files of a folder are opened to look for DICOM.
_FOLDER_PROBES = 8


class Detected(NamedTuple):
    """What a path holds: ``reader`` (dicom, volume, mesh, raw, raw_folder), ``format`` (a short
    name such as nrrd, ply, dicom, raw) and ``by`` (content or extension).

    Examples
    --------
    >>> Detected("mesh", "obj", "extension").reader
    'mesh'
    """

    reader: str
    format: str
    by: str


def extension(path: str | os.PathLike) -> str:
    """The lower-case extension, keeping the double one of ``.nii.gz``.

    Examples
    --------
    >>> extension("Head.NII.GZ"), extension("bunny.raw"), extension("1")
    ('.nii.gz', '.raw', '')
    """
    name = Path(path).name.lower()
    if name.endswith(".nii.gz"):
        return ".nii.gz"
    return Path(name).suffix


def _head(path: Path) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read(_SNIFF_BYTES)
    except OSError as e:
        raise LoadError(f"cannot read: {e.strerror}", path=path) from None


def is_dicom_file(path: str | os.PathLike) -> bool:
    """Whether a file has the DICOM magic ``DICM`` at byte 128.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "x"); _ = p.write_bytes(bytes(128) + b"DICM")
    ...     is_dicom_file(p)
    True
    """
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # opening a FIFO would block: it is no DICOM file
            return False
        with open(path, "rb") as f:
            f.seek(128)
            return f.read(4) == b"DICM"
    except (OSError, ValueError):  # ValueError: a NUL byte in the name
        return False


def _nifti(head: bytes) -> bool:
    if len(head) >= 348 and head[344:348] in (b"n+1\0", b"ni1\0") and head[:4] in (
            (348).to_bytes(4, "little"), (348).to_bytes(4, "big")):
        return True
    return len(head) >= 12 and head[4:12] == b"n+2\0\r\n\x1a\n"


def _legacy_vtk(head: bytes, path: Path) -> Detected:
    m = re.search(rb"^\s*DATASET\s+(\w+)", head, re.MULTILINE | re.IGNORECASE)
    kind = m.group(1).upper().decode() if m else None
    if kind == "STRUCTURED_POINTS":
        return Detected("volume", "vtk", "content")
    if kind in ("POLYDATA", "UNSTRUCTURED_GRID"):
        return Detected("mesh", "vtk", "content")
    what = f"DATASET {kind}" if kind else "no DATASET line in its header"
    raise LoadError(f"legacy VTK file with {what}: lvox reads STRUCTURED_POINTS (a volume) or POLYDATA (a mesh)",
                    path=path)


def _sniff(path: Path, head: bytes) -> Detected | None:
    """The format the first bytes give away, or None."""
    if head[128:132] == b"DICM":
        return Detected("dicom", "dicom", "content")
    if head.startswith(b"\x93NUMPY"):
        return Detected("volume", "npy", "content")
    if head.startswith(b"PK\x03\x04"):
        return Detected("volume", "npz", "content")
    if head.startswith(b"NRRD"):
        return Detected("volume", "nrrd", "content")
    if _nifti(head):
        return Detected("volume", "nifti", "content")
    if head.startswith(b"\x1f\x8b"):
        try:  # a decompressor object gives what there is of a damaged stream, and never more than asked
            with open(path, "rb") as f:
                inner = zlib.decompressobj(16 + zlib.MAX_WBITS).decompress(f.read(1 << 16), 352)
        except (OSError, zlib.error):
            inner = b""
        return Detected("volume", "nifti", "content") if _nifti(inner) else None
    if head.startswith(b"# vtk DataFile"):
        return _legacy_vtk(head, path)
    if head.lstrip().startswith((b"<?xml", b"<VTKFile")) and b"<VTKFile" in head:
        m = re.search(rb'<VTKFile[^>]*\btype\s*=\s*"(\w+)"', head)
        vtk_type = m.group(1) if m else b""
        if vtk_type == b"ImageData":
            return Detected("volume", "vti", "content")
        if vtk_type == b"PolyData":
            return Detected("mesh", "vtp", "content")
        return None
    if re.match(rb"ply\r?\n", head):
        return Detected("mesh", "ply", "content")
    if re.match(rb"\s*(ObjectType|NDims)\s*=", head):
        return Detected("volume", "metaimage", "content")
    return None


def _looks_binary(head: bytes) -> bool:
    if not head:
        return False
    if b"\0" in head:
        return True
    text = sum(32 <= c < 127 or c in (9, 10, 13) for c in head)
    return text < 0.9 * len(head)


def _visible_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if not p.name.startswith(".") and p.is_file())


def _nested_files(folder: Path, limit: int) -> list[Path]:
    """Up to ``limit`` files from the subfolders (DICOM exports often nest series in folders)."""
    found: list[Path] = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        if Path(root) == folder:
            continue
        found += [Path(root, f) for f in sorted(files) if not f.startswith(".")][: limit - len(found)]
        if len(found) >= limit:
            break
    return found


def _folder(path: Path) -> Detected:
    try:
        files = _visible_files(path)
        probes = sorted(files, key=lambda p: extension(p) not in DICOM_EXTENSIONS)[:_FOLDER_PROBES]
        if not files:
            probes = _nested_files(path, _FOLDER_PROBES)
    except OSError as e:
        raise LoadError(f"cannot list the folder: {e.strerror}", path=path) from None
    # A few files are enough: a series folder does not mix DICOM with other data.
    if any(p.name.upper() == "DICOMDIR" for p in files) or any(is_dicom_file(p) for p in probes):
        return Detected("dicom", "dicom folder", "content")
    if not files:
        where = "no files" if not probes else "no files of its own and no DICOM files in its subfolders"
        raise LoadError(f"the folder holds {where}; lvox reads {SUPPORTED}", path=path)
    from lvox.io.raw import sidecar_path

    known = [p.name for p in files if extension(p) in VOLUME_FORMATS or extension(p) in MESH_FORMATS]
    if known and not sidecar_path(path).is_file():
        shown = ", ".join(known[:3]) + (", ..." if len(known) > 3 else "")
        raise LoadError(f"the folder holds no DICOM files; give the path of the file to read ({shown})", path=path)
    return Detected("raw_folder", "raw slices", "content")


def detect(path: str | os.PathLike, *, raw_options: bool = False) -> Detected:
    """Which reader a file or folder needs (see the table in :mod:`lvox.io.load`).

    ``raw_options``: raw options were given, so an unrecognised binary file is a raw volume.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "scan.nrrd"); _ = p.write_bytes(bytes(128) + b"DICM" + bytes(60))
    ...     detect(p)
    Detected(reader='dicom', format='dicom', by='content')
    """
    path = Path(path)
    if path.is_dir():
        return _folder(path)
    if not path.exists():
        raise LoadError("no such file or folder", path=path)
    if not path.is_file():
        raise LoadError("not a regular file or folder", path=path)
    head = _head(path)
    found = _sniff(path, head)
    if found is not None:
        return found
    ext = extension(path)
    if ext in DICOM_EXTENSIONS:
        return Detected("dicom", "dicom", "extension")
    if ext in VOLUME_FORMATS:
        return Detected("volume", VOLUME_FORMATS[ext], "extension")
    if ext == ".vtk":
        return _legacy_vtk(head, path)  # raises: a legacy VTK file without its magic line
    if ext in MESH_FORMATS:
        return Detected("mesh", MESH_FORMATS[ext], "extension")
    from lvox.io.raw import RAW_EXTENSIONS, sidecar_path

    has_spec = sidecar_path(path).is_file() or raw_options
    if ext in RAW_EXTENSIONS:
        # The data half of a header + data pair is better read through its header.
        headers = [path.with_suffix(e) for e in (".hdr", ".mhd", ".nhdr") if path.with_suffix(e).is_file()]
        if headers and not has_spec:
            raise LoadError(f"this looks like the data file of {headers[0].name}; load that header instead (or "
                            f"give dims= to read it as a headerless raw volume)", path=path)
        return Detected("raw", "raw", "extension")
    if has_spec:
        return Detected("raw", "raw", "sidecar" if sidecar_path(path).is_file() else "options")
    nature = "a binary file" if _looks_binary(head) else "a text file" if head else "an empty file"
    hint = ""
    if _looks_binary(head):
        from lvox.io.raw import _candidates_text

        hint = (f"; if it is a raw volume, give dims= (and dtype, endian, ...) or write a sidecar with "
                f"lvox.io.raw.save_sidecar{_candidates_text(path.stat().st_size, None)}")
    raise LoadError(f"not a data file lvox recognises ({nature}, extension {ext or '(none)'!r}); lvox reads "
                    f"{SUPPORTED}{hint}", path=path)


def _reader(name: str, fmt: str, path: Path):
    module, function = _READERS[name]
    try:
        return getattr(importlib.import_module(module), function)
    except (ImportError, AttributeError) as e:
        raise LoadError(f"reading {fmt} needs {module}.{function}, which is not available here: {e}",
                        path=path) from None


# Volume formats that may hold a pre-classified (sigma_t + albedo) or colour (RGB) volume: (module,
# the probe that says which by the file's header, the reader of such files).
_CLASSIFIED_READERS = {
    "npz": ("lvox.io.formats.numpy_files", "npz_volume_kind", "load_npz_classified"),
    "vti": ("lvox.io.formats.vtk_image", "vti_volume_kind", "load_vti_classified"),
    "nrrd": ("lvox.io.formats.nrrd", "nrrd_volume_kind", "load_nrrd_classified"),
    "nifti": ("lvox.io.formats.nifti", "nifti_volume_kind", "load_nifti_classified"),
}


def _classified_reader(found: Detected, path: Path):
    """The reader of a pre-classified or colour volume file, or None for a HU volume (or not a volume)."""
    entry = _CLASSIFIED_READERS.get(found.format) if found.reader == "volume" else None
    if entry is None or not path.is_file():
        return None
    module = importlib.import_module(entry[0])
    return None if getattr(module, entry[1])(path) == "hu" else getattr(module, entry[2])


def _keywords(fn) -> tuple[list[str], bool]:
    """The option names a reader takes after its path, and whether it takes any (``**kwargs``)."""
    params = list(inspect.signature(fn).parameters.values())[1:]
    names = [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    return names, any(p.kind == p.VAR_KEYWORD for p in params)


def _extension_mismatch(found: Detected, path: Path) -> None:
    """Readers that pick their decoder by the file name cannot read content under another name."""
    ext = extension(path)
    # Legacy .vtk: the content chose the reader, and the name is one both readers know.
    if found.reader not in ("volume", "mesh") or found.by != "content" or ext == ".vtk":
        return
    table = VOLUME_FORMATS if found.reader == "volume" else MESH_FORMATS
    if table.get(ext) == found.format:
        return
    wanted = [e for e, f in table.items() if f == found.format]
    raise LoadError(f"the content is {found.format} but the name ends in {ext or '(no extension)'!r}; the "
                    f"{found.format} reader goes by the name: rename it (or link it) to end in "
                    f"{' or '.join(wanted)}", path=path)


def load(path: str | os.PathLike, **options):
    """Reads any data file or folder lvox knows: returns a :class:`~lvox.volume.Volume` or a
    :class:`~lvox.mesh.Mesh`.

    The reader is chosen by :func:`detect`; ``options`` go to it (for example ``series=`` for
    DICOM, ``downsample=`` and ``storage=`` for volumes, ``dims=`` and the rest of a raw spec for
    raw files). Options the chosen reader does not take are an error naming them.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> d = tempfile.TemporaryDirectory()
    >>> p = pathlib.Path(d.name, "v.raw")
    >>> _ = p.write_bytes(np.arange(8, dtype=np.uint8).tobytes())
    >>> print(load(p, dims=(2, 2, 2), dtype="uint8").hu.max())
    7
    >>> load(p, dims=(2, 2, 2), series="1.2.3")
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: .../v.raw: option 'series' does not apply to raw files; their reader load_raw takes dims, ...
    >>> d.cleanup()
    """
    path = Path(path)
    found = detect(path, raw_options=any(k in options for k in RAW_OPTIONS))
    fn = _classified_reader(found, path) or _reader(found.reader, found.format, path)
    names, anything = _keywords(fn)
    unknown = [k for k in options if k not in names]
    if unknown and not anything:
        label = "meshes" if found.reader == "mesh" else f"{found.format} files"
        plural = "s" if len(unknown) > 1 else ""
        verb = "do" if len(unknown) > 1 else "does"
        takes = ", ".join(names) if names else "no options"
        raise LoadError(f"option{plural} {', '.join(map(repr, unknown))} {verb} not apply to {label}; their reader "
                        f"{fn.__name__} takes {takes}", path=path)
    _extension_mismatch(found, path)
    return fn(path, **options)
