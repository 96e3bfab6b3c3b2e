"""Atomic writes: every output goes to a temporary name beside its destination and is renamed
onto it only when complete, so a crash or a cancelled job never leaves a partial file and an
existing file is replaced whole or not at all."""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import Iterator


def temporary_sibling(dest: Path) -> Path:
    """A fresh, unused hidden name next to ``dest`` that keeps its extension.

    The extension is kept because some writers (OpenImageIO) choose the format from it.

    Examples
    --------
    >>> p = temporary_sibling(Path("/tmp/out.exr"))
    >>> p.parent == Path("/tmp"), p.suffix, p.name.startswith(".out.tmp-")
    (True, '.exr', True)
    """
    while True:
        tmp = dest.with_name(f".{dest.stem}.tmp-{secrets.token_hex(6)}{dest.suffix}")
        if not os.path.lexists(tmp):
            return tmp


@contextlib.contextmanager
def atomic_destination(dest: str | os.PathLike) -> Iterator[Path]:
    """Yields a temporary path to write; on success it replaces ``dest``, on error it is removed.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     target = Path(d, "a.txt")
    ...     with atomic_destination(target) as tmp:
    ...         _ = tmp.write_text("done")
    ...     print(target.read_text(), sorted(p.name for p in Path(d).iterdir()))
    done ['a.txt']
    """
    dest = Path(dest)
    tmp = temporary_sibling(dest)
    try:
        yield tmp
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise


def write_text(dest: str | os.PathLike, text: str) -> Path:
    """Writes a UTF-8 text file atomically and returns its path.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     print(write_text(Path(d, "x.json"), "{}").read_text())
    {}
    """
    dest = Path(dest)
    with atomic_destination(dest) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return dest
