"""Where the app keeps its own files: recent files, the user's transfer-function presets and the
recovery file. ``LVOX_CONFIG_DIR`` moves all of them (tests use it); otherwise they live under
``$XDG_CONFIG_HOME/lvox`` (``~/.config/lvox``)."""

from __future__ import annotations

import json
import os
from contextlib import contextmanager
from pathlib import Path

from lvox._validation import read_json
from lvox.errors import LoadError, LvoxError
from lvox.atomic import write_text


def config_dir() -> Path:
    """The app's folder (created on first use).

    Examples
    --------
    >>> config_dir().name in ("lvox",) or "LVOX_CONFIG_DIR" in os.environ
    True
    """
    if os.environ.get("LVOX_CONFIG_DIR"):
        folder = Path(os.environ["LVOX_CONFIG_DIR"])
    else:
        folder = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config") / "lvox"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def recent_files(limit: int = 10) -> list[str]:
    """Recently opened paths that still exist, newest first.

    Examples
    --------
    >>> isinstance(recent_files(), list)
    True
    """
    path = config_dir() / "recent.json"
    try:
        items = read_json(path, LoadError, "recent-files list")
    except LvoxError:
        return []
    if not isinstance(items, list):
        return []
    return [p for p in items if isinstance(p, str) and Path(p).exists()][:limit]


def add_recent(path: str | os.PathLike, limit: int = 10) -> list[str]:
    """Puts ``path`` first in the recent files and returns the list.

    Examples
    --------
    >>> add_recent(".")[0] == str(Path(".").resolve())
    True
    """
    p = str(Path(path).resolve())
    items = [p] + [q for q in recent_files(limit) if q != p]
    write_text(config_dir() / "recent.json", json.dumps(items[:limit], indent=1))
    return items[:limit]


def user_preset_dir() -> Path:
    """The folder of the user's own transfer-function presets.

    Examples
    --------
    >>> user_preset_dir().name
    'presets'
    """
    folder = config_dir() / "presets"
    folder.mkdir(exist_ok=True)
    return folder


def recovery_path() -> Path:
    """The autosave file: the session as a scene, rewritten every minute while the app runs.

    Examples
    --------
    >>> recovery_path().name
    'recovery.json'
    """
    return config_dir() / "recovery.json"


@contextmanager
def using_config_dir(folder: str | os.PathLike):
    """Keeps the app's files in ``folder`` inside a ``with`` block (scripts and examples that must not
    touch the user's own recent files and presets); the previous setting comes back after it.

    Examples
    --------
    >>> import tempfile
    >>> with using_config_dir(tempfile.mkdtemp()) as folder:
    ...     config_dir() == folder
    True
    """
    old = os.environ.get("LVOX_CONFIG_DIR")
    os.environ["LVOX_CONFIG_DIR"] = str(folder)
    try:
        yield config_dir()
    finally:
        if old is None:
            os.environ.pop("LVOX_CONFIG_DIR", None)
        else:
            os.environ["LVOX_CONFIG_DIR"] = old
