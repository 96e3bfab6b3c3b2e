"""The one door through which lvox opens a user's file: it must be a regular file of a plausible size.

A FIFO, a character device (``/dev/zero``, ``/dev/stdin``) or a socket blocks a reader forever or
feeds it without end, so every path a loader opens passes :func:`regular_file` first (``os.stat``
does not block on a FIFO). Text documents (scene files, transfer functions, sidecars) are read
whole through :func:`read_text`, which refuses files above a size no such document reaches.

Examples
--------
>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     p = pathlib.Path(d, "a.json"); _ = p.write_text("{}")
...     regular_file(p).name, read_text(p, what="scene")
('a.json', '{}')
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from lvox.errors import LoadError

#: Largest text document (scene file, transfer function, sidecar, preset) lvox reads: 16 MiB.
MAX_TEXT_BYTES = 16 * 2**20

_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory"))


def special_kind(mode: int) -> str | None:
    """What a non-regular ``st_mode`` is ("a FIFO (named pipe)", "a directory", ...); None for a regular file.

    Examples
    --------
    >>> import os
    >>> special_kind(os.stat("/dev/null").st_mode)
    'a character device'
    """
    if stat.S_ISREG(mode):
        return None
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _refuse_special(mode: int, path, expected: str, error_type: type[Exception]) -> None:
    kind = special_kind(mode)
    if kind is not None:
        raise error_type(f"is {kind}, not a regular file; expected {expected}", path=path)


def regular_file(path: str | os.PathLike, *, what: str = "file", max_bytes: int | None = None,
                 error_type: type[Exception] = LoadError) -> Path:
    """``path`` as a Path, after checking that it is an existing regular file of at most ``max_bytes``.

    Raises ``error_type`` (LoadError by default) naming the file and what it is instead.

    Examples
    --------
    >>> try:
    ...     regular_file("/dev/zero", what="transfer function")
    ... except LoadError as e:
    ...     print(e)
    /dev/zero: is a character device, not a regular file; expected a transfer function file
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error_type(f"no such {what} file", path=path) from None
    except OSError as e:
        raise error_type(f"cannot read: {e.strerror}", path=path) from None
    _refuse_special(st.st_mode, path, f"a {what} file", error_type)
    if max_bytes is not None and st.st_size > max_bytes:
        raise error_type(f"is {_size(st.st_size)}, more than any {what} file can be ({_size(max_bytes)} at most)",
                         path=path)
    return path


def open_regular(path: str | os.PathLike, *, what: str = "file"):
    """``path`` opened for binary reading, refusing anything but a regular file. Opened non-blocking and
    checked with fstat, so a FIFO put in a file's place after it was checked cannot hang the open.

    Examples
    --------
    >>> try:
    ...     open_regular("/dev/null", what="raw voxel data")
    ... except LoadError as e:
    ...     print(e)
    /dev/null: is a character device, not a regular file; expected raw voxel data
    """
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    try:
        _refuse_special(os.fstat(fd).st_mode, path, what, LoadError)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_text(path: str | os.PathLike, *, what: str, max_bytes: int | None = None,
              error_type: type[Exception] = LoadError) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` (default :data:`MAX_TEXT_BYTES`);
    ``error_type`` names the file otherwise.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "big.json"); _ = p.write_text("x" * 100)
    ...     try:
    ...         read_text(p, what="scene", max_bytes=10)
    ...     except LoadError as e:
    ...         print(e.message)
    is 100 bytes, more than any scene file can be (10 bytes at most)
    """
    max_bytes = MAX_TEXT_BYTES if max_bytes is None else max_bytes
    path = regular_file(path, what=what, max_bytes=max_bytes, error_type=error_type)
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)  # bounded even if the file grows between stat and read
    except OSError as e:
        raise error_type(f"cannot read: {e.strerror}", path=path) from None
    if len(data) > max_bytes:
        raise error_type(f"is more than {_size(max_bytes)}, more than any {what} file can be", path=path)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error_type(f"not a text file (byte {e.start} is not UTF-8); expected a {what} in JSON",
                         path=path) from None


def _size(n: int) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} bytes"
