"""Synthetic DICOM CT files written with pydicom: one file per slice (CT Image Storage) or one
multi-frame Enhanced CT object, with any placement in patient coordinates (LPS, mm).

``hu`` arrays are (nz, ny, nx) in Hounsfield units; stored values are ``(hu - intercept) / slope``
rounded. UIDs are derived from a hash of the inputs and ``seed``, so a call writes the same files
every time. The patient fields hold obvious placeholders (a loader must not copy them anywhere).
pydicom is imported inside the functions: ``import datasets_synthetic`` works without it.

Examples
--------
>>> import numpy as np, tempfile
>>> with tempfile.TemporaryDirectory() as d:
...     files = write_ct_series(d, np.zeros((3, 4, 5), np.int16), spacing=(0.5, 0.5, 2.0))
...     [f.name for f in files]
['slice_0000.dcm', 'slice_0001.dcm', 'slice_0002.dcm']
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

#: transfer_syntax names accepted by the writers (all lossless).
TRANSFER_SYNTAXES = {
    "explicit_le": "1.2.840.10008.1.2.1",
    "implicit_le": "1.2.840.10008.1.2",
    "rle": "1.2.840.10008.1.2.5",
    "jpeg_ls": "1.2.840.10008.1.2.4.80",
    "jpeg2000": "1.2.840.10008.1.2.4.90",
}
CT_IMAGE_STORAGE = "1.2.840.10008.5.1.4.1.1.2"
ENHANCED_CT_IMAGE_STORAGE = "1.2.840.10008.5.1.4.1.1.2.1"


def _uid(*parts) -> str:
    from pydicom.uid import generate_uid

    return str(generate_uid(entropy_srcs=["lvox-synthetic", *[str(p) for p in parts]]))


def _geometry(hu, spacing, origin, row_cos, col_cos, slice_step, positions):
    """Unit cosines and one ImagePositionPatient per slice."""
    row = np.asarray(row_cos, float)
    col = np.asarray(col_cos, float)
    row, col = row / np.linalg.norm(row), col / np.linalg.norm(col)
    nz = hu.shape[0]
    if positions is not None:
        pos = np.asarray(positions, float).reshape(-1, 3)
        if len(pos) != nz:
            raise ValueError(f"positions: got {len(pos)}, expected one per slice ({nz})")
        return row, col, pos
    step = np.cross(row, col) * float(spacing[2]) if slice_step is None else np.asarray(slice_step, float)
    return row, col, np.asarray(origin, float)[None, :] + np.arange(nz)[:, None] * step[None, :]


def _stored(hu, slope, intercept, signed, padding_value):
    values = np.rint((np.asarray(hu, np.float64) - intercept) / slope)
    dtype = np.int16 if signed else np.uint16
    info = np.iinfo(dtype)
    if values.min() < info.min or values.max() > info.max:
        raise ValueError(f"hu maps to stored values {values.min():g}..{values.max():g}, outside {np.dtype(dtype).name}")
    if padding_value is not None and not info.min <= padding_value <= info.max:
        raise ValueError(f"padding_value {padding_value} does not fit {np.dtype(dtype).name}")
    return values.astype(dtype)


def _base_dataset(sop_class, sop_instance, *, rows, columns, signed, modality, series_uid, description, seed):
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, PYDICOM_IMPLEMENTATION_UID

    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = sop_class
    meta.MediaStorageSOPInstanceUID = sop_instance
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.ImplementationClassUID = PYDICOM_IMPLEMENTATION_UID
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = sop_class
    ds.SOPInstanceUID = sop_instance
    ds.Modality = modality
    ds.SeriesDescription = description
    ds.StudyDescription = "lvox synthetic"
    # Placeholders a loader must not copy into its metadata.
    ds.PatientName = "Synthetic^Phantom"
    ds.PatientID = "LVOX-SYNTHETIC"
    ds.PatientBirthDate = "19000101"
    ds.PatientSex = "O"
    ds.StudyInstanceUID = _uid("study", seed)
    ds.SeriesInstanceUID = series_uid
    ds.FrameOfReferenceUID = _uid("frame-of-reference", seed)
    ds.StudyID = "1"
    ds.SeriesNumber = 1
    ds.Manufacturer = "lvox datasets_synthetic"
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.Rows, ds.Columns = int(rows), int(columns)
    ds.BitsAllocated, ds.BitsStored, ds.HighBit = 16, 16, 15
    ds.PixelRepresentation = 1 if signed else 0
    return ds


def _encode(ds, stored, transfer_syntax, path):
    from pydicom.uid import UID

    if transfer_syntax not in TRANSFER_SYNTAXES:
        raise ValueError(f"transfer_syntax {transfer_syntax!r} must be one of {', '.join(TRANSFER_SYNTAXES)}")
    uid = UID(TRANSFER_SYNTAXES[transfer_syntax])
    if uid.is_compressed:
        ds.PixelData = stored.tobytes()
        ds.compress(uid, stored, generate_instance_uid=False)
    else:
        ds.file_meta.TransferSyntaxUID = uid
        ds.PixelData = stored.astype(stored.dtype.newbyteorder("<")).tobytes()
        ds["PixelData"].VR = "OW"
    ds.save_as(path, enforce_file_format=True)


def write_ct_series(folder, hu, *, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), row_cos=(1.0, 0.0, 0.0),
                    col_cos=(0.0, 1.0, 0.0), slice_step=None, positions=None, series_uid=None,
                    description: str = "synthetic", slope: float = 1.0, intercept: float = -1024.0,
                    padding_value: int | None = None, padding_range_limit: int | None = None, signed: bool = True,
                    transfer_syntax: str = "explicit_le", shuffle_names: bool = False, modality: str = "CT",
                    window=(40.0, 400.0), seed: int = 0) -> list[Path]:
    """Writes ``hu`` (nz, ny, nx) as one CT Image Storage file per slice; returns the paths in slice order.

    Parameters
    ----------
    folder : path
        Created if missing.
    hu : array (nz, ny, nx)
        Hounsfield units; voxel (i, j, k) is column i, row j of slice k.
    spacing : (sx, sy, sz)
        Column spacing, row spacing (written as PixelSpacing = [sy, sx]) and slice spacing.
    origin, row_cos, col_cos : 3-vectors
        ImagePositionPatient of slice 0 and ImageOrientationPatient (LPS).
    slice_step : 3-vector, optional
        Vector from one slice's position to the next; default ``row_cos x col_cos * sz``. A step
        off the normal gives a gantry-tilted (sheared) series.
    positions : array (nz, 3), optional
        Explicit ImagePositionPatient per slice (overrides origin and slice_step).
    slope, intercept : float
        RescaleSlope / RescaleIntercept; stored = round((hu - intercept) / slope).
    padding_value, padding_range_limit : int, optional
        Written as PixelPaddingValue / PixelPaddingRangeLimit (stored units); voxels whose stored
        value is in that range are padding.
    signed : bool
        PixelRepresentation 1 (int16) or 0 (uint16).
    transfer_syntax : {"explicit_le", "implicit_le", "rle", "jpeg_ls", "jpeg2000"}
        The compressed ones are lossless.
    shuffle_names : bool
        Name files (and number instances) in a shuffled order, so neither gives the slice order.
    modality, window, seed
        Modality, (WindowCenter, WindowWidth), and a seed mixed into the UIDs.

    Returns
    -------
    list of Path

    Examples
    --------
    >>> import numpy as np, tempfile, pydicom
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = write_ct_series(d, np.full((2, 3, 4), 40, np.int16), origin=(0, 0, 10))[1]
    ...     ds = pydicom.dcmread(f)
    ...     [float(x) for x in ds.ImagePositionPatient], int(ds.pixel_array[0, 0])
    ([0.0, 0.0, 11.0], 1064)
    """
    from pydicom.uid import CTImageStorage

    hu = np.asarray(hu)
    if hu.ndim != 3 or min(hu.shape) < 1:
        raise ValueError(f"hu must be a non-empty (nz, ny, nx) array, got shape {hu.shape}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    nz, ny, nx = hu.shape
    row, col, pos = _geometry(hu, spacing, origin, row_cos, col_cos, slice_step, positions)
    stored = _stored(hu, slope, intercept, signed, padding_value)
    digest = hashlib.sha1(np.ascontiguousarray(stored).tobytes()).hexdigest()[:16]
    series_uid = series_uid or _uid("series", digest, seed, description, pos.tobytes().hex()[:64])
    order = np.random.default_rng(seed).permutation(nz) if shuffle_names else np.arange(nz)
    paths = []
    for k in range(nz):
        ds = _base_dataset(CTImageStorage, _uid("instance", series_uid, k), rows=ny, columns=nx, signed=signed,
                           modality=modality, series_uid=series_uid, description=description, seed=seed)
        ds.ImageType = ["ORIGINAL", "PRIMARY", "AXIAL"]
        ds.InstanceNumber = int(order[k]) + 1
        ds.ImagePositionPatient = [round(float(v), 6) for v in pos[k]]
        ds.ImageOrientationPatient = [round(float(v), 8) for v in (*row, *col)]
        ds.PixelSpacing = [float(spacing[1]), float(spacing[0])]
        ds.SliceThickness = float(spacing[2])
        ds.RescaleIntercept = float(intercept)
        ds.RescaleSlope = float(slope)
        ds.RescaleType = "HU"
        if window is not None:
            ds.WindowCenter, ds.WindowWidth = float(window[0]), float(window[1])
        if padding_value is not None:
            ds.PixelPaddingValue = int(padding_value)
            ds["PixelPaddingValue"].VR = "SS" if signed else "US"
            if padding_range_limit is not None:
                ds.PixelPaddingRangeLimit = int(padding_range_limit)
                ds["PixelPaddingRangeLimit"].VR = "SS" if signed else "US"
        path = folder / f"slice_{int(order[k]):04d}.dcm"
        _encode(ds, np.ascontiguousarray(stored[k]), transfer_syntax, path)
        paths.append(path)
    return paths


def write_enhanced_ct(path, hu, *, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), row_cos=(1.0, 0.0, 0.0),
                      col_cos=(0.0, 1.0, 0.0), slice_step=None, positions=None, series_uid=None,
                      description: str = "synthetic enhanced", slope: float = 1.0, intercept: float = -1024.0,
                      padding_value: int | None = None, signed: bool = True, transfer_syntax: str = "explicit_le",
                      per_frame_rescale: bool = False, shuffle_frames: bool = False, seed: int = 0) -> Path:
    """Writes ``hu`` (nz, ny, nx) as one multi-frame Enhanced CT Image Storage object.

    PixelMeasures and PlaneOrientation go in the SharedFunctionalGroupsSequence, PlanePosition per
    frame; the rescale (PixelValueTransformation) is shared unless ``per_frame_rescale``.
    ``shuffle_frames`` stores the frames in a shuffled order. Other parameters as in
    :func:`write_ct_series`.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib, pydicom
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_enhanced_ct(pathlib.Path(d, "e.dcm"), np.zeros((3, 2, 2), np.int16))
    ...     ds = pydicom.dcmread(p)
    ...     int(ds.NumberOfFrames), len(ds.PerFrameFunctionalGroupsSequence)
    (3, 3)
    """
    from pydicom.dataset import Dataset
    from pydicom.sequence import Sequence

    hu = np.asarray(hu)
    if hu.ndim != 3 or min(hu.shape) < 1:
        raise ValueError(f"hu must be a non-empty (nz, ny, nx) array, got shape {hu.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    nz, ny, nx = hu.shape
    row, col, pos = _geometry(hu, spacing, origin, row_cos, col_cos, slice_step, positions)
    stored = _stored(hu, slope, intercept, signed, padding_value)
    digest = hashlib.sha1(np.ascontiguousarray(stored).tobytes()).hexdigest()[:16]
    series_uid = series_uid or _uid("enhanced-series", digest, seed, description)
    ds = _base_dataset(ENHANCED_CT_IMAGE_STORAGE, _uid("enhanced-instance", series_uid), rows=ny, columns=nx,
                       signed=signed, modality="CT", series_uid=series_uid, description=description, seed=seed)
    ds.ImageType = ["ORIGINAL", "PRIMARY", "AXIAL", "NONE"]
    ds.InstanceNumber = 1
    ds.NumberOfFrames = nz
    if padding_value is not None:
        ds.PixelPaddingValue = int(padding_value)
        ds["PixelPaddingValue"].VR = "SS" if signed else "US"

    def item(**values):
        d = Dataset()
        for k, v in values.items():
            setattr(d, k, v)
        return d

    def rescale():
        return Sequence([item(RescaleIntercept=float(intercept), RescaleSlope=float(slope), RescaleType="HU")])

    shared = item(
        PixelMeasuresSequence=Sequence([item(PixelSpacing=[float(spacing[1]), float(spacing[0])],
                                             SliceThickness=float(spacing[2]))]),
        PlaneOrientationSequence=Sequence([item(ImageOrientationPatient=[round(float(v), 8) for v in (*row, *col)])]),
    )
    if not per_frame_rescale:
        shared.PixelValueTransformationSequence = rescale()
    ds.SharedFunctionalGroupsSequence = Sequence([shared])
    order = np.random.default_rng(seed).permutation(nz) if shuffle_frames else np.arange(nz)
    per_frame = []
    for k in order:
        frame = item(PlanePositionSequence=Sequence([item(ImagePositionPatient=[round(float(v), 6) for v in pos[k]])]),
                     FrameContentSequence=Sequence([item(InStackPositionNumber=int(k) + 1)]))
        if per_frame_rescale:
            frame.PixelValueTransformationSequence = rescale()
        per_frame.append(frame)
    ds.PerFrameFunctionalGroupsSequence = Sequence(per_frame)
    _encode(ds, np.ascontiguousarray(stored[order]), transfer_syntax, path)
    return path


__all__ = ["TRANSFER_SYNTAXES", "write_ct_series", "write_enhanced_ct"]

