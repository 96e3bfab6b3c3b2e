"""Volume files by extension. For now: numpy ``.npy`` (a 3D HU array, spacing 1 mm) and ``.npz``
(``hu`` plus ``spacing`` and ``origin``, or ``world_from_voxel``). DICOM, NRRD, NIfTI, MetaImage
and VTI readers are added beside these.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     p = pathlib.Path(d, "v.npz")
...     np.savez(p, hu=np.zeros((2, 3, 4), np.int16), spacing=[0.5, 0.5, 1.0])
...     load_volume_file(p).dims
(4, 3, 2)
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from lvox.errors import LoadError
from lvox.volume import affine_from_spacing, Volume

VOLUME_EXTENSIONS = (".npy", ".npz")


def load_volume_file(path: str | os.PathLike) -> Volume:
    """Reads a volume file, picking the reader by extension.

    Examples
    --------
    >>> load_volume_file("scan.xyz")
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: scan.xyz: unsupported volume format '.xyz'; supported: .npy, .npz (or a raw spec)
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in VOLUME_EXTENSIONS:
        raise LoadError(f"unsupported volume format {ext!r}; supported: {', '.join(VOLUME_EXTENSIONS)} (or a raw spec)",
                        path=path)
    if not path.is_file():
        raise LoadError("no such volume file", path=path)
    try:
        if ext == ".npy":
            hu = np.load(path, allow_pickle=False)
            return Volume(hu, np.eye(4), {"source": str(path)})
        with np.load(path, allow_pickle=False) as z:
            if "hu" not in z:
                raise LoadError(f"archive has no 'hu' array (has: {', '.join(z.files) or 'nothing'})", path=path)
            hu = z["hu"]
            if "world_from_voxel" in z:
                m = z["world_from_voxel"]
            else:
                m = affine_from_spacing(z["spacing"] if "spacing" in z else (1, 1, 1),
                                        z["origin"] if "origin" in z else (0, 0, 0))
            return Volume(hu, m, {"source": str(path)})
    except LoadError as e:
        raise LoadError(e.message, path=path) from None
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as e:
        raise LoadError(f"not a readable {ext} volume: {e}", path=path) from None
