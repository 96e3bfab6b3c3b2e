"""The exceptions and warnings lvox raises.

Every error names the file (when there is one), the field or setting, the bad value
and what was expected, so a user can fix the input without reading lvox's source.

Examples
--------
>>> from lvox.errors import SceneError
>>> str(SceneError("camera.fov_y: got 200, expected a number in (0, 180)", path="demo.json"))
'demo.json: camera.fov_y: got 200, expected a number in (0, 180)'
"""

from __future__ import annotations

import os


class LvoxError(Exception):
    """Base class of every error lvox raises on purpose.

    Examples
    --------
    >>> str(LvoxError("no such preset 'x'"))
    "no such preset 'x'"
    >>> str(LvoxError("bad header", path="/tmp/a.raw"))
    '/tmp/a.raw: bad header'
    """

    def __init__(self, message: str, *, path: str | os.PathLike | None = None):
        self.path = None if path is None else os.fspath(path)
        self.message = message
        super().__init__(f"{self.path}: {message}" if self.path else message)


class SceneError(LvoxError, ValueError):
    """A scene file or scene object is invalid (the message names the field path).

    Examples
    --------
    >>> isinstance(SceneError("film.width: got -1"), ValueError)
    True
    """


class TransferFunctionError(LvoxError, ValueError):
    """A transfer function or preset is invalid.

    Examples
    --------
    >>> isinstance(TransferFunctionError("opacity: points not sorted"), ValueError)
    True
    """


class SettingsError(LvoxError, ValueError):
    """An integrator name or render setting is unknown or out of range.

    Examples
    --------
    >>> isinstance(SettingsError("unknown setting 'spp2'"), ValueError)
    True
    """


class LoadError(LvoxError, OSError):
    """A data file (volume, mesh, image) could not be read or is malformed.

    Examples
    --------
    >>> isinstance(LoadError("truncated", path="x.raw"), OSError)
    True
    """


class MissingDataError(LvoxError, FileNotFoundError):
    """Data that a benchmark or example names is not where lvox looked (the message says where, and
    how to point lvox elsewhere).

    Examples
    --------
    >>> isinstance(MissingDataError("the bunny CT is not in /data"), FileNotFoundError)
    True
    """


class MissingPackageError(LvoxError, ImportError):
    """An optional package that a setting or command needs is not installed (the message says which,
    and the pip command).

    Examples
    --------
    >>> isinstance(MissingPackageError("denoise='oidn' needs pyoidn: pip install pyoidn"), ImportError)
    True
    """


class ImageWriteError(LvoxError, OSError):
    """An output image could not be written; nothing at the destination was changed.

    Examples
    --------
    >>> str(ImageWriteError("unsupported extension '.bmp2'", path="out.bmp2"))
    "out.bmp2: unsupported extension '.bmp2'"
    """


class MemoryLimitError(LvoxError, MemoryError):
    """A render, a generated volume or a point cloud would need more memory than the limit
    (``LVOX_MEMORY_LIMIT``, default half of physical memory); nothing was allocated.

    Examples
    --------
    >>> isinstance(MemoryLimitError("film 16384x16384 needs 50 GiB"), MemoryError)
    True
    """


class RenderCancelled(LvoxError):
    """A render was cancelled (by a callback, an event, or Ctrl-C) before it finished.

    Examples
    --------
    >>> str(RenderCancelled("cancelled after 12% of tiles"))
    'cancelled after 12% of tiles'
    """


class LvoxWarning(UserWarning):
    """Base class of lvox's warnings (tests turn these into errors).

    Examples
    --------
    >>> issubclass(LvoxWarning, UserWarning)
    True
    """
