"""DICOM CT series: a folder, a file or a list of files becomes one :class:`~lvox.volume.Volume` in HU.

World coordinates are DICOM patient coordinates (LPS, mm). Slices are ordered by their position
along the slice normal ``row_cos x col_cos``, never by file name or InstanceNumber (those order
only files that have no position at all); the spacing between slices comes from those positions,
not from SliceThickness. Classic one-file-per-slice
series and multi-frame (enhanced) objects are both read; compressed transfer syntaxes go through
pydicom's pixel decoders and the pylibjpeg / pyjpegls plugins.

Headers are read once, with pixel values deferred (never loaded); pixels are then read slice by
slice into a preallocated array. Nothing about the patient is kept in ``Volume.metadata``.

Examples
--------
>>> from pydicom.data import get_testdata_file
>>> v = load_dicom(get_testdata_file("CT_small.dcm"))
>>> v.dims, v.metadata["modality"], v.hu.dtype.name
((128, 128, 1), 'CT', 'int16')
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import os
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lvox.errors import LoadError, LvoxError, LvoxWarning
from lvox.io.files import special_kind
from lvox.io.memory import check_memory, downsample_blocks, to_storage
from lvox.volume import AIR_HU, MAX_VOXEL_MM, MAX_WORLD_MM, Volume

#: CT values below this are not tissue or air but "no data" (outside the field of view).
LOWEST_CT_HU = -1024

# How many skipped files a note names.
_NAMED_SKIPS = 10
# Values longer than this are skipped when reading headers, so that no pixel data is ever read
# while listing or sorting, and a corrupt length cannot make pydicom allocate gigabytes.
_DEFER_BYTES = 1024
_PIXEL_DATA = 0x7FE00010
_PIXEL_TAGS = (0x7FE00010, 0x7FE00008, 0x7FE00009)  # PixelData, FloatPixelData, DoubleFloatPixelData
_MEDIA_DIRECTORY = "1.2.840.10008.1.3.10"  # DICOMDIR
_DICOMDIR_REASON = "a DICOMDIR (an index of the files, not an image)"
# Objects with pixel data that are not images of the patient.
_NOT_IMAGE_MODALITIES = {"SEG"}

# Which packages decode which compressed transfer syntaxes (pydicom's own list of missing
# dependencies is added to the message where it has one).
_DECODER_PACKAGES = {
    "1.2.840.10008.1.2.4.50": "pylibjpeg with pylibjpeg-libjpeg (or Pillow, or python-gdcm)",
    "1.2.840.10008.1.2.4.51": "pylibjpeg with pylibjpeg-libjpeg (or Pillow, or python-gdcm)",
    "1.2.840.10008.1.2.4.57": "pylibjpeg with pylibjpeg-libjpeg (or python-gdcm)",
    "1.2.840.10008.1.2.4.70": "pylibjpeg with pylibjpeg-libjpeg (or python-gdcm)",
    "1.2.840.10008.1.2.4.80": "pyjpegls (or pylibjpeg with pylibjpeg-libjpeg, or python-gdcm)",
    "1.2.840.10008.1.2.4.81": "pyjpegls (or pylibjpeg with pylibjpeg-libjpeg, or python-gdcm)",
    "1.2.840.10008.1.2.4.90": "pylibjpeg with pylibjpeg-openjpeg (or Pillow, or python-gdcm)",
    "1.2.840.10008.1.2.4.91": "pylibjpeg with pylibjpeg-openjpeg (or Pillow, or python-gdcm)",
    "1.2.840.10008.1.2.4.201": "pylibjpeg with pylibjpeg-openjpeg",
    "1.2.840.10008.1.2.4.202": "pylibjpeg with pylibjpeg-openjpeg",
    "1.2.840.10008.1.2.4.203": "pylibjpeg with pylibjpeg-openjpeg",
    "1.2.840.10008.1.2.5": "pylibjpeg with pylibjpeg-rle (pydicom's own RLE decoder needs numpy)",
}
_NO_DECODER_HINT = ("pydicom has no decoder for it; convert the files to an uncompressed transfer syntax first "
                    "(for example with dcmtk's dcmdjpeg / dcmconv or gdcmconv --raw)")


@dataclass(frozen=True)
class SeriesInfo:
    """One series found by :func:`list_series` (from headers only).

    ``slices`` counts frames: one per file for classic series, NumberOfFrames for multi-frame
    objects. ``is_image`` is False for objects without pixel data (SR, RTSTRUCT, PR, KO, ...) and
    for segmentations; :func:`load_dicom` skips those.

    Examples
    --------
    >>> s = SeriesInfo("1.2.3", "head", "CT", 512, 512, 234, (), True)
    >>> s.modality, s.slices, s.is_image
    ('CT', 234, True)
    """

    uid: str
    description: str
    modality: str
    rows: int
    columns: int
    slices: int
    files: tuple[Path, ...]
    is_image: bool


@dataclass(eq=False)
class _Header:
    path: Path
    label: str  # the path relative to the folder being read, for messages
    ds: object  # pydicom FileDataset with pixel values deferred
    series_uid: str
    modality: str
    description: str
    has_pixels: bool
    rows: int
    columns: int
    frames: int
    transfer_syntax: str


@dataclass(eq=False)
class _Frame:
    header: _Header
    index: int  # frame number inside its file
    position: np.ndarray | None
    row_cos: np.ndarray | None
    col_cos: np.ndarray | None
    pixel_spacing: np.ndarray | None  # DICOM order: (row spacing, column spacing)
    slope: float
    intercept: float
    window: tuple[float, float] | None
    thickness: float | None
    localizer: bool

    @property
    def label(self) -> str:
        return self.header.label if self.header.frames == 1 else f"{self.header.label} (frame {self.index + 1})"


@dataclass
class _Log:
    """Warnings (emitted as LvoxWarning and kept) and notes (kept only) of one load."""

    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    def warn(self, message: str) -> None:
        self.warnings.append(message)
        # Point the warning at the caller's code, however deep in this module it was raised.
        frame, level = sys._getframe(1), 2
        while frame is not None and frame.f_globals.get("__name__") == __name__:
            frame, level = frame.f_back, level + 1
        warnings.warn(message, LvoxWarning, stacklevel=level)


# ---------------------------------------------------------------------------------------------
# Finding and reading headers


#: Largest |RescaleSlope| and |RescaleIntercept| accepted.
_MAX_RESCALE = 1e9


def _input_paths(path_or_files):
    """(paths, root, explicit): explicit files must be DICOM; files found in folders may be skipped."""
    if isinstance(path_or_files, (str, os.PathLike)):
        items, single = [Path(path_or_files)], True
    else:
        try:
            items, single = [Path(p) for p in path_or_files], False
        except TypeError:
            kind = type(path_or_files).__name__
            raise LoadError(f"expected a folder, a file or a list of files, got {kind}") from None
        if not items:
            raise LoadError("the list of DICOM files is empty")
    paths, explicit = [], []
    for item in items:
        if item.is_dir():
            found = sorted(Path(d, name) for d, _, names in os.walk(item) for name in names)
            paths += found
            explicit += [False] * len(found)
        elif item.exists():  # a file, or something special that _scan refuses by name
            paths.append(item)
            explicit.append(True)
        else:
            raise LoadError("no such file or folder", path=item)
    if single:
        root = items[0] if items[0].is_dir() else items[0].parent
    else:
        try:
            root = Path(os.path.commonpath([str(p.parent.resolve()) for p in paths])) if paths else Path(".")
        except ValueError:  # paths on different drives
            root = Path(".")
    return paths, root, explicit


def _special(path: Path) -> str | None:
    """What ``path`` is when it is not a regular file ("a FIFO (named pipe)", ...), else None."""
    try:
        return special_kind(os.stat(path).st_mode)
    except OSError:
        return None  # gone or unreadable: reading it reports that


def _label(path: Path, root: Path) -> str:
    try:
        rel = os.path.relpath(path, root)
    except ValueError:  # another drive
        return str(path)
    return str(path) if rel.startswith("..") else Path(rel).as_posix()


def _int(ds, keyword: str, default: int = 0) -> int:
    try:
        value = ds.get(keyword)
        return default if value is None or value == "" else int(value)
    except Exception:  # a malformed number is "unknown" here; the checks that need it say so
        return default


@functools.cache
def _vr(keyword: str) -> str:
    from pydicom.datadict import dictionary_VR

    return dictionary_VR(_tag(keyword))


def _raw(item, keyword: str):
    """(VR, undecoded bytes) of an element pydicom has not converted yet, else None."""
    elem = item.get_item(_tag(keyword), keep_deferred=True) if _tag(keyword) in item else None
    if not getattr(elem, "is_raw", False) or elem.value is None:
        return None
    return elem.VR or _vr(keyword), elem.value  # implicit VR files carry no VR: the dictionary's


def _text(ds, keyword: str) -> str:
    raw = _raw(ds, keyword)
    if raw is not None and raw[0] in ("UI", "CS"):  # plain ASCII: skip pydicom's slower conversion
        return raw[1].decode("ascii", "replace").strip(" \x00")
    try:
        value = ds.get(keyword)
    except Exception:  # an undecodable string is just unknown here
        return ""
    return "" if value is None else str(value).strip()


class _BoundedReader(io.BufferedReader):
    """A file whose ``read(n)`` never asks for more than what is left of it. pydicom reads a damaged
    element's declared length (up to 4 GiB) in one call, and Python allocates that much before it
    finds the file shorter; clamped, a damaged length costs only the file's own bytes."""

    def __init__(self, path, mode: str = "rb"):
        super().__init__(io.FileIO(os.fspath(path), "r"))
        self._size = os.fstat(self.fileno()).st_size

    def read(self, size: int | None = -1) -> bytes:
        if size is not None and size > 65536:  # small reads (tags, lengths) cannot hurt
            size = max(0, min(size, self._size - self.tell()))
        return super().read(size)


def _read_header(path: Path, label: str):
    """The parsed header, or a reason string when the file is not DICOM / unreadable.

    Returns (header or None, reason, looks_like_dicom).
    """
    import pydicom
    from pydicom.errors import InvalidDicomError

    try:
        # pydicom opens the file read-only ("rb"); nothing here ever writes to an input file.
        try:
            with _BoundedReader(path) as fp:
                ds = pydicom.dcmread(fp, defer_size=_DEFER_BYTES)
            ds.fileobj_type = _BoundedReader  # deferred values are read through it too
        except InvalidDicomError:
            # Old files without the 128-byte preamble start straight with group 0008 (or 0002).
            with open(path, "rb") as f:
                start = f.read(2)
            if start not in (b"\x08\x00", b"\x02\x00"):
                return None, "not a DICOM file (no 'DICM' marker)", False
            with _BoundedReader(path) as fp:
                ds = pydicom.dcmread(fp, defer_size=_DEFER_BYTES, force=True)
            ds.fileobj_type = _BoundedReader
            if "SOPClassUID" not in ds and "Rows" not in ds:
                return None, "not a DICOM file (no 'DICM' marker)", False
    except Exception as e:  # pydicom raises many types on corrupt files; all mean "unreadable"
        return None, f"unreadable DICOM header ({type(e).__name__}: {e})", True
    try:
        meta = getattr(ds, "file_meta", None)
        sop_class = _text(ds, "SOPClassUID") or (_text(meta, "MediaStorageSOPClassUID") if meta is not None else "")
        if sop_class == _MEDIA_DIRECTORY:
            return None, _DICOMDIR_REASON, True
        has_pixels = any(tag in ds for tag in _PIXEL_TAGS)
        rows, columns = _int(ds, "Rows"), _int(ds, "Columns")
        frames = _int(ds, "NumberOfFrames", 1)
        ts = str(meta.get("TransferSyntaxUID") or "") if meta is not None else ""
    except Exception as e:
        return None, f"unreadable DICOM header ({type(e).__name__}: {e})", True
    if frames > 1:
        problem = _frames_problem(path, ds, frames, rows, columns)
        if problem:
            return None, problem, True
    if not ts:
        ts = "1.2.840.10008.1.2"  # files without meta information are implicit VR little endian
    modality = _text(ds, "Modality").upper()
    header = _Header(path=path, label=label, ds=ds, series_uid=_text(ds, "SeriesInstanceUID"), modality=modality,
                     description=_text(ds, "SeriesDescription"),
                     has_pixels=has_pixels and modality not in _NOT_IMAGE_MODALITIES and rows > 0 and columns > 0,
                     rows=rows, columns=columns, frames=max(frames, 1), transfer_syntax=ts)
    return header, "", True


def _frames_problem(path: Path, ds, frames: int, rows: int, columns: int) -> str:
    """Why NumberOfFrames cannot be true of this file ('' when it can). Checked before any per-frame
    work, so a damaged count (10^9) costs nothing: each frame needs its pixels (uncompressed) or at
    least an 8-byte item header (encapsulated) inside the file."""
    try:
        elem = ds.get_item(_PIXEL_DATA, keep_deferred=True) if _PIXEL_DATA in ds else None
        length = getattr(elem, "length", None)
        bits = _int(ds, "BitsAllocated", 16)
        samples = max(_int(ds, "SamplesPerPixel", 1), 1)
        size = os.stat(path).st_size
    except Exception:  # an unreadable element: the pixel checks later say what is wrong
        return ""
    if length is not None and length != 0xFFFFFFFF and rows > 0 and columns > 0 and bits > 0:
        frame_bytes = max(rows * columns * samples * bits // 8, 1)
        if frames > length // frame_bytes:
            return (f"NumberOfFrames is {frames} but the pixel data ({length} bytes) hold "
                    f"{length // frame_bytes} frame(s) of {rows}x{columns} at {bits} bits")
    elif frames > size // 8:
        return f"NumberOfFrames is {frames}, more frames than the file's {size} bytes can hold"
    return ""


def _scan(path_or_files, log: _Log, exclude=()):
    """Headers of every DICOM file, grouped by SeriesInstanceUID (in first-seen order); files in
    ``exclude`` (paths, relative ones to the folder read) are left out and noted."""
    paths, root, explicit = _input_paths(path_or_files)
    if exclude:
        left_out = {(p if Path(p).is_absolute() else root / p).resolve() for p in map(Path, exclude)}
        kept = [(p, must) for p, must in zip(paths, explicit) if p.resolve() not in left_out]
        if len(kept) < len(paths):
            names = sorted(_label(p, root) for p in paths if p.resolve() in left_out)
            log.notes.append(f"left out {len(names)} file{'s' if len(names) > 1 else ''} as asked: "
                             f"{', '.join(names[:_NAMED_SKIPS])}{' ...' if len(names) > _NAMED_SKIPS else ''}")
        paths, explicit = [p for p, _ in kept], [m for _, m in kept]
    groups: dict[str, list[_Header]] = {}
    skipped: list[str] = []
    for path, must in zip(paths, explicit):
        label = _label(path, root)
        kind = _special(path)
        if kind:  # opening a FIFO would block forever; a device would be read without end
            if must:
                raise LoadError(f"is {kind}, not a regular file; expected a DICOM file", path=path)
            log.warn(f"skipped {label}: {kind}, not a regular file")
            continue
        header, reason, dicom_like = _read_header(path, label)
        if header is None:
            if must:
                raise LoadError(reason, path=path)
            if reason == _DICOMDIR_REASON:  # every exported CD has one: expected, not suspicious
                log.notes.append(f"skipped {label}: {reason}")
            elif dicom_like or path.suffix.lower() in (".dcm", ".dicom"):
                log.warn(f"skipped {label}: {reason}")
            else:
                skipped.append(label)
            continue
        groups.setdefault(header.series_uid, []).append(header)
    if skipped:  # named, so that a user can see nothing of the scan was among them
        shown = ", ".join(skipped[:_NAMED_SKIPS]) + (f" and {len(skipped) - _NAMED_SKIPS} more"
                                                      if len(skipped) > _NAMED_SKIPS else "")
        log.notes.append(f"skipped {len(skipped)} file{'s' if len(skipped) > 1 else ''} that "
                         f"{'are' if len(skipped) > 1 else 'is'} not DICOM: {shown}")
    return groups, root


def _info(uid: str, headers: list[_Header]) -> SeriesInfo:
    first = headers[0]
    return SeriesInfo(uid=uid, description=first.description, modality=first.modality, rows=first.rows,
                      columns=first.columns, slices=sum(h.frames for h in headers if h.has_pixels) or len(headers),
                      files=tuple(h.path for h in headers), is_image=any(h.has_pixels for h in headers))


def list_series(folder) -> list[SeriesInfo]:
    """The series in ``folder`` (searched recursively), from headers only: no pixel data is read.

    Files that are not DICOM are skipped (with an :class:`~lvox.errors.LvoxWarning` when they are
    named ``.dcm``). Image series come first, the largest first; objects without pixel data (SR,
    RTSTRUCT, ...) are listed with ``is_image=False``.

    Parameters
    ----------
    folder : str or os.PathLike or list of paths
        A folder, one file, or a list of files.

    Returns
    -------
    list of SeriesInfo

    Examples
    --------
    >>> import shutil, tempfile
    >>> from pydicom.data import get_testdata_file
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = shutil.copy(get_testdata_file("CT_small.dcm"), d)
    ...     [(s.modality, s.rows, s.slices, s.is_image) for s in list_series(d)]
    [('CT', 128, 1, True)]
    """
    with _unexpected_errors(folder):
        groups, _ = _scan(folder, _Log())
        infos = [_info(uid, headers) for uid, headers in groups.items()]
    return sorted(infos, key=lambda s: (not s.is_image, s.modality != "CT", -s.slices, s.uid))


def _choose(groups: dict, series, root: Path, log: _Log) -> str:
    """The UID of the series to load: ``series``, else the largest CT image series, else the largest image series."""
    infos = {uid: _info(uid, headers) for uid, headers in groups.items()}
    images = [s for s in infos.values() if s.is_image]
    for s in infos.values():
        if not s.is_image:
            kind = s.modality or "unknown modality"
            log.notes.append(f"skipped series {s.uid or '(no UID)'} ({kind}, {len(s.files)} file(s)): "
                             f"no image pixel data")
    if series is not None:
        uid = series.uid if isinstance(series, SeriesInfo) else str(series)
        if uid not in infos:
            listed = "; ".join(f"{s.uid} ({s.modality}, {s.slices} slices, {s.description!r})" for s in images)
            raise LoadError(f"no series with UID {uid!r}; available image series: {listed or 'none'}", path=root)
        if not infos[uid].is_image:
            raise LoadError(f"series {uid!r} ({infos[uid].modality}) has no image pixel data", path=root)
        return uid
    if not images:
        if not groups:
            skipped = [w for w in log.warnings if w.startswith("skipped ")]
            if skipped:  # say why the DICOM-looking files were refused, not only that none were left
                more = f" (and {len(skipped) - 1} more)" if len(skipped) > 1 else ""
                raise LoadError(f"no readable DICOM files: {skipped[0]}{more}", path=root)
            raise LoadError("no DICOM files found", path=root)
        found = ", ".join(sorted({s.modality or "?" for s in infos.values()}))
        cut = [h.label for headers in groups.values() for h in headers if h.rows and h.columns and not h.has_pixels
               and h.modality not in _NOT_IMAGE_MODALITIES]
        hint = (f"; {len(cut)} file(s) describe an image (Rows, Columns) but hold no pixel data, truncated "
                f"perhaps: {', '.join(cut[:3])}") if cut else ""
        raise LoadError(f"no image series found, only objects without pixel data ({found}){hint}", path=root)

    def rank(s):
        mono = _int(groups[s.uid][0].ds, "SamplesPerPixel", 1) == 1
        return (s.modality == "CT", mono, s.slices, s.uid)

    best = max(images, key=rank)
    if len(images) > 1:
        rest = sorted((s for s in images if s is not best), key=rank, reverse=True)
        others = "; ".join(f"{s.uid} ({s.modality}, {s.slices} slices, {s.description!r})" for s in rest[:5])
        if len(rest) > 5:
            others += f"; and {len(rest) - 5} more (see list_series)"
        log.warn(f"{len(images)} image series found; loaded {best.uid} ({best.modality}, {best.slices} slices, "
                 f"{best.description!r}); pass series= to load another: {others}")
    return best.uid


# ---------------------------------------------------------------------------------------------
# Per-frame geometry and value transforms


@functools.cache
def _tag(keyword: str) -> int:
    from pydicom.datadict import tag_for_keyword  # pydicom is imported only when a DICOM file is read

    return tag_for_keyword(keyword)


def _get(item, keyword: str, label: str):
    tag = _tag(keyword)
    if tag not in item:  # a plain lookup: much cheaper than Dataset.get on a missing keyword
        return None
    raw = _raw(item, keyword)
    if raw is not None and raw[0] in ("DS", "IS"):
        # Decimal strings parsed here directly: pydicom's validation of every value is most of the
        # header time of a large series. Anything odd goes the normal way (and is reported there).
        try:
            return [float(v) for v in raw[1].split(b"\\")] if raw[1].strip(b" \x00") else None
        except ValueError:
            pass
    try:
        return item[tag].value
    except Exception as e:
        raise LoadError(f"{keyword}: unreadable value ({type(e).__name__}: {e})", path=label) from None


def _numbers(value, keyword: str, count: int, label: str) -> np.ndarray | None:
    if value is None or value == "":
        return None
    items = [value] if isinstance(value, (str, bytes, int, float)) else list(value)
    try:
        out = np.array([float(x) for x in items], dtype=np.float64)
    except (TypeError, ValueError):
        raise LoadError(f"{keyword}: got {value!r}, expected {count} number(s)", path=label) from None
    if out.size < count or not np.isfinite(out[:count]).all():
        raise LoadError(f"{keyword}: got {value!r}, expected {count} finite number(s)", path=label)
    return out[:count]


def _functional(ds, per_frame, shared, sequence: str, keyword: str, label: str):
    """``keyword`` from the frame's functional group ``sequence``, else the shared group, else the top level."""
    for group in (per_frame, shared):
        if group is None:
            continue
        seq = _get(group, sequence, label)
        if seq:
            value = _get(seq[0], keyword, label)
            if value is not None:
                return value
    return _get(ds, keyword, label)


def _frames_of(h: _Header) -> list[_Frame]:
    ds, label = h.ds, str(h.path)
    per_frames = _get(ds, "PerFrameFunctionalGroupsSequence", label)
    shared_seq = _get(ds, "SharedFunctionalGroupsSequence", label)
    shared = shared_seq[0] if shared_seq else None
    if per_frames is not None and len(per_frames) != h.frames:
        raise LoadError(f"PerFrameFunctionalGroupsSequence has {len(per_frames)} items for {h.frames} frames",
                        path=label)
    image_type = _get(ds, "ImageType", label)
    image_type = [] if image_type is None else [image_type] if isinstance(image_type, str) else list(image_type)
    localizer = "LOCALIZER" in [str(t).upper() for t in image_type]
    offsets = None
    if per_frames is None and h.frames > 1:
        offsets = _numbers(_get(ds, "GridFrameOffsetVector", label), "GridFrameOffsetVector", h.frames, label)
    frames = []
    for index in range(h.frames):
        pf = per_frames[index] if per_frames is not None else None

        def value(sequence, keyword):
            return _functional(ds, pf, shared, sequence, keyword, label)

        position = _numbers(value("PlanePositionSequence", "ImagePositionPatient"), "ImagePositionPatient", 3, label)
        iop = _numbers(value("PlaneOrientationSequence", "ImageOrientationPatient"), "ImageOrientationPatient", 6,
                       label)
        spacing = _numbers(value("PixelMeasuresSequence", "PixelSpacing"), "PixelSpacing", 2, label)
        slope = _numbers(value("PixelValueTransformationSequence", "RescaleSlope"), "RescaleSlope", 1, label)
        intercept = _numbers(value("PixelValueTransformationSequence", "RescaleIntercept"), "RescaleIntercept", 1,
                             label)
        center = _numbers(value("FrameVOILUTSequence", "WindowCenter"), "WindowCenter", 1, label)
        width = _numbers(value("FrameVOILUTSequence", "WindowWidth"), "WindowWidth", 1, label)
        thickness_key = "SpacingBetweenSlices"
        thickness = _numbers(value("PixelMeasuresSequence", thickness_key), thickness_key, 1, label)
        if thickness is None:
            thickness_key = "SliceThickness"
            thickness = _numbers(value("PixelMeasuresSequence", thickness_key), thickness_key, 1, label)
        if spacing is not None and not ((spacing > 0) & (spacing <= MAX_VOXEL_MM)).all():
            raise LoadError(f"PixelSpacing: got {spacing.tolist()}, expected two positive lengths up to "
                            f"{MAX_VOXEL_MM:g} mm", path=label)
        if thickness is not None and thickness[0] > MAX_VOXEL_MM:
            raise LoadError(f"{thickness_key}: got {thickness[0]:g}, expected a length up to {MAX_VOXEL_MM:g} mm",
                            path=label)
        if position is not None and not (np.abs(position) <= MAX_WORLD_MM).all():
            raise LoadError(f"ImagePositionPatient: got {position.tolist()}, expected coordinates within "
                            f"±{MAX_WORLD_MM:g} mm", path=label)
        row_cos = col_cos = None
        if iop is not None:
            row_cos, col_cos = iop[:3], iop[3:]
            nr, nc = np.linalg.norm(row_cos), np.linalg.norm(col_cos)
            if nr < 1e-6 or nc < 1e-6 or abs(np.dot(row_cos, col_cos)) > 1e-2 * nr * nc:
                raise LoadError(f"ImageOrientationPatient: got {iop.tolist()}, expected two orthogonal unit vectors",
                                path=label)
            row_cos, col_cos = row_cos / nr, col_cos / nc
        if offsets is not None and position is not None and row_cos is not None:
            position = position + offsets[index] * np.cross(row_cos, col_cos)
        if slope is not None and slope[0] == 0:
            raise LoadError("RescaleSlope: got 0, expected a non-zero number", path=label)
        for key, number in (("RescaleSlope", slope), ("RescaleIntercept", intercept)):
            # Beyond this no stored value maps to a meaningful HU, and int/float32 conversions overflow.
            if number is not None and abs(number[0]) > _MAX_RESCALE:
                raise LoadError(f"{key}: got {number[0]:g}, expected a number within ±{_MAX_RESCALE:g}", path=label)
        frames.append(_Frame(
            header=h, index=index, position=position, row_cos=row_cos, col_cos=col_cos, pixel_spacing=spacing,
            slope=1.0 if slope is None else float(slope[0]),
            intercept=0.0 if intercept is None else float(intercept[0]),
            window=None if center is None or width is None else (float(center[0]), float(width[0])),
            thickness=None if thickness is None or thickness[0] <= 0 else float(thickness[0]),
            localizer=localizer))
    return frames


def _check_images(headers: list[_Header]) -> None:
    """Same matrix size, grey values, one modality: else the files cannot form one volume."""
    first = headers[0]
    for h in headers:
        if (h.rows, h.columns) != (first.rows, first.columns):
            raise LoadError(f"slices differ in size: {first.label} is {first.rows}x{first.columns} but {h.label} is "
                            f"{h.rows}x{h.columns} (rows x columns)")
        spp = _int(h.ds, "SamplesPerPixel", 1)
        if spp != 1:
            photometric = _text(h.ds, "PhotometricInterpretation")
            raise LoadError(f"SamplesPerPixel is {spp} ({photometric}): a colour image, not a CT/MR scan in grey "
                            f"values", path=h.path)
    modalities = {}
    for h in headers:
        modalities.setdefault(h.modality, h.label)
    if len(modalities) > 1:
        listed = ", ".join(f"{m or '?'} (e.g. {label})" for m, label in modalities.items())
        raise LoadError(f"one series mixes modalities: {listed}")


def _consistent(frames: list[_Frame], log: _Log) -> list[_Frame]:
    """Checks that the frames share orientation and pixel size; localizers that do not are dropped."""
    if any(f.position is not None for f in frames) and all(f.row_cos is None for f in frames):
        log.warn(f"no ImageOrientationPatient in {frames[0].label}: assumed axial slices (rows along +x, columns "
                 f"along +y)")
        for f in frames:
            f.row_cos, f.col_cos = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    with_position = [f for f in frames if f.position is not None and f.row_cos is not None]
    if with_position and len(with_position) != len(frames):
        missing = [f.label for f in frames if f.position is None or f.row_cos is None]
        raise LoadError(f"{len(missing)} slice(s) lack ImagePositionPatient/ImageOrientationPatient while others "
                        f"have them: {', '.join(missing[:5])}")
    if not with_position:
        return frames
    # The orientation most slices share is the series'; a localizer (scout) in the series may differ.
    iop = np.array([np.r_[f.row_cos, f.col_cos] for f in frames])
    keys, counts = np.unique(np.round(iop, 3), axis=0, return_counts=True)
    ref = int(np.argmax(np.abs(np.round(iop, 3) - keys[np.argmax(counts)]).max(axis=1) == 0))
    off = np.abs(iop - iop[ref]).max(axis=1) > 1e-3
    if off.any():
        bad = [f for f, o in zip(frames, off) if o]
        if all(f.localizer for f in bad):
            log.warn(f"dropped {len(bad)} localizer image(s) with another orientation: "
                     f"{', '.join(f.label for f in bad[:5])}")
            frames = [f for f, o in zip(frames, off) if not o]
        else:
            raise LoadError(f"slices differ in orientation: {frames[ref].label} has ImageOrientationPatient "
                            f"{np.round(iop[ref], 6).tolist()} but {bad[0].label} has "
                            f"{np.round(np.r_[bad[0].row_cos, bad[0].col_cos], 6).tolist()}"
                            f"{f' (and {len(bad) - 1} more)' if len(bad) > 1 else ''}")
    missing = [f.label for f in frames if f.pixel_spacing is None]
    if missing and len(missing) != len(frames):
        raise LoadError(f"{len(missing)} slice(s) lack PixelSpacing while others have it: {', '.join(missing[:5])}")
    if not missing:
        ps = np.array([f.pixel_spacing for f in frames])
        differ = np.nonzero(np.abs(ps / ps[0] - 1).max(axis=1) > 1e-3)[0]
        if differ.size:
            f = frames[int(differ[0])]
            raise LoadError(f"slices differ in pixel size: {frames[0].label} has PixelSpacing {ps[0].tolist()} "
                            f"but {f.label} has {f.pixel_spacing.tolist()}")
    return frames


# ---------------------------------------------------------------------------------------------
# Pixels


def _decoder_for(ts: str, label: str):
    """pydicom's decoder for the transfer syntax, or a LoadError that says which package would decode it."""
    from pydicom.pixels.decoders.base import get_decoder
    from pydicom.uid import UID

    name = UID(ts).name
    try:
        decoder = get_decoder(ts)
    except NotImplementedError:
        raise LoadError(f"cannot decode transfer syntax {name} ({ts}): {_NO_DECODER_HINT}", path=label) from None
    if not decoder.is_available:
        missing = "; ".join(decoder.missing_dependencies)
        hint = _DECODER_PACKAGES.get(ts, "a pydicom pixel-data plugin for it")
        raise LoadError(f"cannot decode transfer syntax {name} ({ts}): no decoder plugin is installed; install "
                        f"{hint}{f' (pydicom: {missing})' if missing else ''}", path=label)
    return decoder


class _Pixels:
    """Stored values of one frame at a time; native little-endian data is read straight from the file."""

    _NATIVE_LE = ("1.2.840.10008.1.2", "1.2.840.10008.1.2.1")

    def __init__(self, frames: list[_Frame]):
        self.remaining: dict[int, int] = {}
        for f in frames:
            self.remaining[id(f.header)] = self.remaining.get(id(f.header), 0) + 1
        self.full: dict[int, object] = {}  # fully read datasets of compressed files still in use

    def stored(self, frame: _Frame, *, keep: bool = False) -> np.ndarray:
        h = frame.header
        try:
            arr = self._native(frame)
            if arr is None:
                arr = self._decoded(frame)
        except LoadError:
            raise
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as e:  # decoders raise many types on corrupt data (Rust ones even a BaseException)
            raise LoadError(f"cannot read pixel data ({type(e).__name__}: {e})", path=h.path) from None
        if not keep:
            self.remaining[id(h)] -= 1
            if self.remaining[id(h)] <= 0:
                self.full.pop(id(h), None)
        if arr.shape != (h.rows, h.columns):
            raise LoadError(f"decoded frame has shape {arr.shape}, expected {(h.rows, h.columns)}", path=h.path)
        return arr

    def _layout(self, h: _Header):
        ds = h.ds
        bits = _int(ds, "BitsAllocated")
        stored = _int(ds, "BitsStored", bits)
        signed = _int(ds, "PixelRepresentation") == 1
        return bits, stored, signed

    def _native(self, frame: _Frame):
        h = frame.header
        if h.transfer_syntax not in self._NATIVE_LE or _PIXEL_DATA not in h.ds:
            return None
        bits, stored_bits, signed = self._layout(h)
        if bits not in (8, 16, 32) or not 1 <= stored_bits <= bits:
            return None
        elem = h.ds.get_item(_PIXEL_DATA, keep_deferred=True)
        length = getattr(elem, "length", None)
        if length is None or length == 0xFFFFFFFF:
            return None
        dtype = np.dtype(("<i" if signed else "<u") + str(bits // 8))
        count = h.rows * h.columns
        frame_bytes = count * dtype.itemsize
        if length < frame_bytes * h.frames:
            raise LoadError(f"pixel data has {length} bytes, expected {frame_bytes * h.frames} "
                            f"({h.frames} frame(s) of {h.rows}x{h.columns} at {bits} bits)", path=h.path)
        value = getattr(elem, "value", None)
        if value is None:  # deferred: read this frame alone, straight from the file
            offset = elem.value_tell + frame.index * frame_bytes
            with open(h.path, "rb") as f:
                f.seek(offset)
                buf = f.read(frame_bytes)
            if len(buf) != frame_bytes:
                raise LoadError(f"file is truncated: pixel data of frame {frame.index + 1} needs {frame_bytes} bytes "
                                f"at offset {offset}, found {len(buf)}", path=h.path)
            arr = np.frombuffer(buf, dtype).reshape(h.rows, h.columns)
        else:
            if len(value) < (frame.index + 1) * frame_bytes:
                raise LoadError(f"file is truncated: pixel data has {len(value)} of its {length} bytes", path=h.path)
            arr = np.frombuffer(value, dtype, count, frame.index * frame_bytes).reshape(h.rows, h.columns)
        if stored_bits < bits:  # unused high bits: sign-extend or clear them, as the standard says
            shift = bits - stored_bits
            arr = np.right_shift(np.left_shift(arr, shift), shift)
        return arr

    def _decoded(self, frame: _Frame):
        import pydicom

        h = frame.header
        decoder = _decoder_for(h.transfer_syntax, h.path)
        ds = self.full.get(id(h))
        if ds is None:
            with _BoundedReader(h.path) as fp:
                ds = pydicom.dcmread(fp, force=True)
            self.full[id(h)] = ds
        arr, _ = decoder.as_array(ds, index=frame.index if h.frames > 1 else None)
        return arr.reshape(arr.shape[-2:]) if arr.ndim == 3 and arr.shape[0] == 1 else arr


def _padding(h: _Header):
    """(low, high) stored values that mark padding, or None."""
    ds = h.ds
    pv = _numbers(_get(ds, "PixelPaddingValue", h.path), "PixelPaddingValue", 1, h.path)
    if pv is None:
        return None
    limit = _numbers(_get(ds, "PixelPaddingRangeLimit", h.path), "PixelPaddingRangeLimit", 1, h.path)
    bits = _int(ds, "BitsAllocated", 16)
    signed = _int(ds, "PixelRepresentation") == 1
    # The VR is "US or SS" by PixelRepresentation; a value read with the other sign is wrapped back.
    values = [float(v) for v in (pv[0], pv[0] if limit is None else limit[0])]
    for i, v in enumerate(values):
        if signed and v >= 2 ** (bits - 1):
            values[i] = v - 2 ** bits
        elif not signed and v < 0:
            values[i] = v + 2 ** bits
    return min(values), max(values)


class _Converter:
    """Stored values -> HU per frame: rescale, padding and out-of-field values to air."""

    def __init__(self, ct: bool):
        self.ct = ct
        self.pads: dict[int, tuple | None] = {}
        self.fill = AIR_HU if ct else 0

    def integer(self, f: _Frame) -> bool:
        return f.slope == 1.0 and float(f.intercept).is_integer()

    def hu(self, f: _Frame, stored: np.ndarray) -> np.ndarray:
        h = f.header
        if id(h) not in self.pads:
            self.pads[id(h)] = _padding(h)
        pad = self.pads[id(h)]
        if stored.dtype.kind in "iu" and stored.dtype.itemsize <= 2 and self.integer(f):
            fast = self._int16(f, stored, pad)
            if fast is not None:
                return fast
        if stored.dtype.kind == "f":
            hu = stored.astype(np.float32) * np.float32(f.slope) + np.float32(f.intercept)
        elif self.integer(f):
            hu = stored.astype(np.int32)
            hu += int(f.intercept)
        else:
            hu = stored.astype(np.float32)
            hu *= np.float32(f.slope)
            hu += np.float32(f.intercept)
        if pad is not None:
            hu[(stored >= pad[0]) & (stored <= pad[1])] = self.fill
        if self.ct:
            hu[hu < LOWEST_CT_HU] = AIR_HU
        return hu

    def _int16(self, f: _Frame, stored: np.ndarray, pad) -> np.ndarray | None:
        """HU computed in int16 when every result is known to fit (the common CT case), else None."""
        info = np.iinfo(stored.dtype)
        icpt = int(f.intercept)
        # For CT, stored values whose HU would fall below int16 become air anyway (masked below).
        if not (-32768 <= icpt <= 32767 and info.max + icpt <= 32767 and (self.ct or info.min + icpt >= -32768)):
            return None
        hu = stored.astype(np.int16)
        hu += np.int16(icpt)  # may wrap only where the air mask below overwrites
        if pad is not None:
            hu[(stored >= pad[0]) & (stored <= pad[1])] = self.fill
        if self.ct and LOWEST_CT_HU - icpt > info.min:
            hu[stored < LOWEST_CT_HU - icpt] = AIR_HU
        return hu


# ---------------------------------------------------------------------------------------------
# Geometry


@dataclass
class _Plan:
    frames: list[_Frame]  # sorted along the normal, duplicates dropped
    targets: list[tuple[int, float]]  # output slice k = (1 - w) * frames[j] + w * frames[j + 1]
    affine: np.ndarray


def _same_pixels(a: _Frame, b: _Frame, pixels: _Pixels) -> bool:
    if (a.slope, a.intercept) != (b.slope, b.intercept):
        return False
    return bool(np.array_equal(pixels.stored(a, keep=True), pixels.stored(b, keep=True)))


def _plan(frames: list[_Frame], pixels: _Pixels, log: _Log) -> _Plan:
    first = frames[0]
    if first.pixel_spacing is None:
        ps = np.array([1.0, 1.0])
        log.warn(f"no PixelSpacing in {first.label}: assumed 1 mm pixels")
    else:
        ps = first.pixel_spacing
    if first.position is None or first.row_cos is None:
        # No geometry at all (secondary capture and the like): an axis-aligned stack.
        order = sorted(range(len(frames)), key=lambda i: (_int(frames[i].header.ds, "InstanceNumber"),
                                                          frames[i].header.label, frames[i].index))
        frames = [frames[i] for i in order]
        dz = first.thickness or 1.0
        log.warn(f"no ImagePositionPatient/ImageOrientationPatient in {first.label}: placed as an axis-aligned "
                 f"stack at the origin ({dz:g} mm between slices"
                 f"{', ordered by InstanceNumber' if len(frames) > 1 else ''})")
        affine = np.diag([ps[1], ps[0], dz, 1.0])
        return _Plan(frames, [(k, 0.0) for k in range(len(frames))], affine)

    row, col = first.row_cos, first.col_cos
    normal = np.cross(row, col)
    normal /= np.linalg.norm(normal)
    d = np.array([f.position @ normal for f in frames])
    order = np.argsort(d, kind="stable")
    frames = [frames[i] for i in order]
    d = d[order]

    # Identical positions: the same slice twice (dropped) or two acquisitions mixed (refused).
    if len(frames) > 1:
        tol = max(1e-4, 1e-3 * (d[-1] - d[0]) / (len(frames) - 1))
        keep, dropped = [0], []
        for i in range(1, len(frames)):
            if d[i] - d[keep[-1]] > tol:
                keep.append(i)
                continue
            a, b = frames[keep[-1]], frames[i]
            if not _same_pixels(a, b, pixels):
                raise LoadError(f"{a.label} and {b.label} lie at the same position ({d[i]:.4g} mm along the slice "
                                f"normal) but hold different pixel data: two acquisitions seem mixed in one series; "
                                f"pass the files of one of them")
            dropped.append(f"{b.label} (= {a.label})")
            pixels.remaining[id(b.header)] -= 1
        if dropped:
            log.warn(f"dropped {len(dropped)} duplicated slice(s) identical to another at the same position: "
                     f"{', '.join(dropped[:5])}{' ...' if len(dropped) > 5 else ''}")
            frames = [frames[i] for i in keep]
            d = d[keep]

    n = len(frames)
    if n == 1:
        dz = first.thickness or 1.0
        log.notes.append(f"one slice: {dz:g} mm along the normal from SpacingBetweenSlices/SliceThickness")
        affine = _affine(row * ps[1], col * ps[0], normal * dz, frames[0].position)
        return _Plan(frames, [(0, 0.0)], affine)

    gaps = np.diff(d)
    median = float(np.median(gaps))
    positions = np.array([f.position for f in frames])
    # Steps must follow one line (a tilt or shear is fine, a jumping in-plane offset is not).
    per_mm = (positions[-1] - positions[0]) / (d[-1] - d[0])
    steps = np.diff(positions, axis=0)
    off_line = np.linalg.norm(steps - gaps[:, None] * per_mm[None, :], axis=1)
    line_tol = max(1e-3, 0.1 * float(ps.min()))
    if off_line.max() > line_tol:
        i = int(np.argmax(off_line))
        raise LoadError(f"slice positions do not lie on one line: the in-plane offset between {frames[i].label} and "
                        f"{frames[i + 1].label} differs by {off_line[i]:.3g} mm from the series' average step")

    big = np.nonzero(gaps > 1.5 * median)[0]
    if big.size:
        listed = "; ".join(f"{frames[i].label} -> {frames[i + 1].label}: {gaps[i]:.4g} mm" for i in big[:5])
        raise LoadError(f"slice spacing jumps above 1.5x the median of {median:.4g} mm ({listed}): a slice seems to "
                        f"be missing; refusing to load, because interpolating across the gap would invent anatomy "
                        f"that was never scanned (add the missing file, or load the slices on one side of the gap)")
    uneven = np.nonzero(np.abs(gaps - median) > 0.01 * median)[0]
    if not uneven.size:
        step = (positions[-1] - positions[0]) / (n - 1)
        affine = _affine(row * ps[1], col * ps[0], step, positions[0])
        return _Plan(frames, [(k, 0.0) for k in range(n)], affine)

    count = int(round((d[-1] - d[0]) / median)) + 1
    targets = []
    for k in range(count):
        t = min(d[0] + k * median, d[-1])
        j = min(max(int(np.searchsorted(d, t, side="right")) - 1, 0), n - 2)
        w = float(np.clip((t - d[j]) / (d[j + 1] - d[j]), 0.0, 1.0))
        if w > 1 - 1e-6:
            j, w = j + 1, 0.0
        targets.append((j, 0.0 if w < 1e-6 else w))
    listed = ", ".join(f"{frames[i].label} -> {frames[i + 1].label}: {gaps[i]:.4g} mm" for i in uneven[:5])
    log.warn(f"slice spacing is not uniform (median {median:.4g} mm; {listed}"
             f"{' ...' if uneven.size > 5 else ''}); resampled to {count} slices {median:.4g} mm apart by linear "
             f"interpolation along the slice axis")
    affine = _affine(row * ps[1], col * ps[0], per_mm * median, positions[0])
    return _Plan(frames, targets, affine)


def _affine(x, y, z, origin) -> np.ndarray:
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, origin
    return m


# ---------------------------------------------------------------------------------------------
# Loading


def load_dicom(path_or_files, *, series=None, downsample: int = 1, storage: str | None = None,
               memory_limit: int | None = None, exclude=None) -> Volume:
    """Reads one DICOM series (CT by preference) as a Volume in HU placed in patient LPS millimetres.

    Parameters
    ----------
    path_or_files : str or os.PathLike or list of paths
        A folder (searched recursively), one file, or a list of files.
    series : str or SeriesInfo, optional
        SeriesInstanceUID to load. By default the largest CT image series is loaded (else the
        largest image series), with an :class:`~lvox.errors.LvoxWarning` when there are several.
    downsample : int
        Block-average factor along each axis (1 keeps full resolution).
    storage : {None, "int16", "float32"}
        Voxel type. None gives int16 when every RescaleSlope is 1 and the values fit, else float32.
    memory_limit : int, optional
        Bytes the volume may take (see :func:`lvox.io.memory.check_memory`).
    exclude : list of paths, optional
        Files to leave out, e.g. a broken slice the user chose to do without (relative paths are
        taken in the folder read). They are named in ``metadata["notes"]``; leaving out a slice
        inside the series still stops the load at the gap it makes.

    Returns
    -------
    Volume
        ``hu`` is (nz, ny, nx); ``world_from_voxel`` maps voxel (i, j, k) = (column, row, slice) to
        LPS mm. ``metadata`` holds modality, series_description, series_uid, dims, spacing,
        window_center, window_width, files, transfer_syntax, warnings and notes; nothing about the
        patient.

    Raises
    ------
    LoadError
        No readable image series, a missing slice (a gap above 1.5x the median spacing), slices of
        different orientation or pixel size, an undecodable transfer syntax, corrupt or truncated
        files, or a volume above the memory limit. Messages name the files.

    Examples
    --------
    >>> from pydicom.data import get_testdata_file
    >>> v = load_dicom(get_testdata_file("CT_small.dcm"))
    >>> v.spacing.round(4).tolist(), v.world_from_voxel[:3, 3].round(2).tolist()
    ([0.6615, 0.6615, 5.0], [-158.14, -179.04, -75.7])
    >>> "PatientName" in str(v.metadata)
    False
    """
    if isinstance(downsample, bool) or not isinstance(downsample, (int, np.integer)) or downsample < 1:
        raise LoadError(f"downsample must be a positive integer, got {downsample!r}")
    factor = int(downsample)
    if storage is not None and storage not in ("int16", "float32"):
        raise LoadError(f"storage {storage!r} must be one of int16, float32 (or None)")
    if exclude is not None:
        where = path_or_files if isinstance(path_or_files, (str, os.PathLike)) else None
        if isinstance(exclude, (str, bytes, os.PathLike)):
            raise LoadError(f"exclude must be a list of file paths, got {exclude!r}", path=where)
        exclude = tuple(exclude)  # a generator is read once
        if not all(isinstance(p, (str, os.PathLike)) for p in exclude):
            raise LoadError(f"exclude must be a list of file paths, got {exclude!r}", path=where)
    with _unexpected_errors(path_or_files):
        return _load(path_or_files, series, factor, storage, memory_limit, tuple(exclude or ()))


@contextlib.contextmanager
def _unexpected_errors(path_or_files):
    """The loaders' promise: lvox errors only. A failure nobody foresaw still names the input."""
    try:
        yield
    except (LvoxError, Warning, KeyboardInterrupt, SystemExit):  # Warning: LvoxWarning turned into an error
        raise
    except Exception as e:
        where = path_or_files if isinstance(path_or_files, (str, os.PathLike)) else None
        raise LoadError(f"unexpected failure while reading DICOM ({type(e).__name__}: {e})", path=where) from e


def _load(path_or_files, series, factor: int, storage, memory_limit, exclude=()) -> Volume:
    log = _Log()
    groups, root = _scan(path_or_files, log, exclude)
    try:
        return _load_series(path_or_files, groups, root, log, series, factor, storage, memory_limit)
    except LoadError as e:
        if e.path is None:  # messages that name several files name them relative to this folder
            raise LoadError(e.message, path=root) from None
        raise


def _load_series(path_or_files, groups, root, log, series, factor, storage, memory_limit) -> Volume:
    uid = _choose(groups, series, root, log)
    headers = [h for h in groups[uid] if h.has_pixels]
    _check_images(headers)
    frames = [f for h in headers for f in _frames_of(h)]
    frames = _consistent(frames, log)
    pixels = _Pixels(frames)
    ct = headers[0].modality == "CT"
    plan = _plan(frames, pixels, log)
    for h in {id(f.header): f.header for f in plan.frames}.values():
        if h.transfer_syntax not in _Pixels._NATIVE_LE:
            _decoder_for(h.transfer_syntax, h.path)  # an undecodable syntax fails before any pixel is read

    ny, nx = headers[0].rows, headers[0].columns
    nz = len(plan.targets)
    converter = _Converter(ct)
    if storage is not None:
        dtype = np.dtype(storage)
    elif factor == 1 and all(converter.integer(f) for f in plan.frames):
        dtype = np.dtype(np.int16)
    else:
        dtype = np.dtype(np.float32)
    out_shape = tuple(-(-s // factor) for s in (nz, ny, nx))
    # The volume itself, plus the pixel data of a compressed multi-frame file (decoded from one
    # buffer). The few full-resolution slices in flight are not counted: they are a small share of
    # any volume big enough to matter, and counting them would make check_memory's proposed
    # downsample factor fail again at small limits.
    largest_file = max((h.rows * h.columns * h.frames * max(_int(h.ds, "BitsAllocated", 16) // 8, 1)
                        for h in headers if h.frames > 1 and h.transfer_syntax not in _Pixels._NATIVE_LE), default=0)
    working = math.prod(out_shape) * dtype.itemsize + largest_file
    check_memory(working, shape=(nz, ny, nx), itemsize=dtype.itemsize, path=root, limit=memory_limit,
                 downsample=factor)

    out = _fill(plan, pixels, converter, out_shape, dtype, factor, storage, ny, nx)
    affine = plan.affine.copy()
    if factor > 1:
        # A block's centre is the mean of its voxel centres; axes shorter than the factor hold one block.
        first_block = [(min(factor, s) - 1) / 2 for s in (nx, ny, nz)]
        affine[:3, 3] = (plan.affine @ np.r_[first_block, 1.0])[:3]
        affine[:3, :3] *= factor
    volume_meta = _metadata(headers, plan, out, affine, log)
    if isinstance(path_or_files, (str, os.PathLike)):
        volume_meta["source"] = str(path_or_files)
    return Volume(out, affine, volume_meta)


def _fill(plan: _Plan, pixels: _Pixels, converter: _Converter, out_shape, dtype, factor, storage, ny, nx):
    out = np.empty(out_shape, dtype)
    cache: dict[int, np.ndarray] = {}

    def source(j):
        if j not in cache:
            f = plan.frames[j]
            cache[j] = converter.hu(f, pixels.stored(f))
        return cache[j]

    slab = np.empty((factor, ny, nx), np.float32) if factor > 1 else None
    filled = 0
    for k, (j, w) in enumerate(plan.targets):
        for old in [i for i in cache if i < j]:
            del cache[old]
        hu = source(j) if w == 0.0 else (1.0 - w) * source(j) + w * source(j + 1)
        if factor > 1:
            slab[k % factor] = hu
            if k % factor == factor - 1 or k == len(plan.targets) - 1:
                block, _ = downsample_blocks(slab[: k % factor + 1], factor)
                out[filled] = to_storage(block[0], storage)
                filled += 1
            continue
        if out.dtype == np.int16 and hu.dtype != np.int16:
            if hu.dtype.kind == "f":
                hu = np.rint(hu)
            if storage is None and (hu.min() < -32768 or hu.max() > 32767):
                out = out.astype(np.float32)  # values beyond int16: keep them exact in float32
            elif storage == "int16":
                hu = np.clip(hu, -32768, 32767)
        out[k] = hu
    # Frames never read (skipped duplicates) hold no open state; compressed datasets are released.
    pixels.full.clear()
    return out


def _metadata(headers: list[_Header], plan: _Plan, out: np.ndarray, affine: np.ndarray, log: _Log) -> dict:
    from pydicom.uid import UID

    window = next((f.window for f in plan.frames if f.window is not None), None)
    syntaxes = sorted({h.transfer_syntax for h in headers})
    nz, ny, nx = out.shape
    return {
        "modality": headers[0].modality,
        "series_description": headers[0].description,
        "series_uid": headers[0].series_uid,
        "dims": (nx, ny, nz),
        "spacing": tuple(float(s) for s in np.linalg.norm(affine[:3, :3], axis=0)),
        "window_center": None if window is None else window[0],
        "window_width": None if window is None else window[1],
        "files": len(headers),
        "transfer_syntax": ", ".join(UID(ts).name for ts in syntaxes),
        "warnings": list(log.warnings),
        "notes": list(log.notes),
    }
