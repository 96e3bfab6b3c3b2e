"""What a batch renders: scans given as folders, files, globs or a manifest (CSV or JSON) with
per-scan overrides, each made one :class:`BatchItem` with a stable, unique output name."""

from __future__ import annotations

import csv
import glob
import hashlib
import json
import os
import re
from pathlib import Path
from typing import NamedTuple

from lvox.errors import LoadError

#: Manifest columns (CSV) or keys (JSON) besides ``scan``: what a row may override.
MANIFEST_FIELDS = ("scan", "name", "transfer_function", "integrator", "width", "height", "seed", "settings")
_MANIFEST_SUFFIXES = (".csv", ".json")


class BatchItem(NamedTuple):
    """One scan of a batch: its ``scan`` path, the output ``name`` (file stem, unique in the batch) and
    the manifest's ``overrides`` (``transfer_function``, ``integrator``, ``width``, ``height``,
    ``seed``, ``settings``).

    Examples
    --------
    >>> BatchItem(Path("/data/head"), "head", {}).name
    'head'
    """

    scan: Path
    name: str
    overrides: dict


def _safe_stem(path: Path) -> str:
    stem = path.name[:-len("".join(path.suffixes))] if path.suffixes and path.is_file() else path.name
    return re.sub(r"[^A-Za-z0-9._-]+", "_", stem).strip("._") or "scan"


def _manifest_rows(path: Path) -> list[dict]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise LoadError(f"cannot read the manifest: {e}", path=path) from None
    if path.suffix.lower() == ".json":
        try:
            rows = json.loads(text)
        except json.JSONDecodeError as e:
            raise LoadError(f"invalid JSON at line {e.lineno}: {e.msg}", path=path) from None
        rows = rows.get("scans") if isinstance(rows, dict) else rows
        if not isinstance(rows, list) or not all(isinstance(r, (dict, str)) for r in rows):
            raise LoadError('expected a list of scans (paths or objects with "scan"), or {"scans": [...]}', path=path)
        rows = [{"scan": r} if isinstance(r, str) else r for r in rows]
    else:
        rows = [{k.strip(): (v or "").strip() for k, v in row.items() if k} for row in csv.DictReader(text.splitlines())]
    out = []
    for i, row in enumerate(rows, start=1):
        unknown = sorted(set(row) - set(MANIFEST_FIELDS))
        if unknown:
            raise LoadError(f"row {i}: unknown field(s) {', '.join(map(repr, unknown))}; a row has "
                            f"{', '.join(MANIFEST_FIELDS)}", path=path)
        if not row.get("scan"):
            raise LoadError(f"row {i}: no scan path", path=path)
        clean = {k: v for k, v in row.items() if v not in ("", None)}
        for key in ("width", "height", "seed"):
            if key in clean:
                try:
                    clean[key] = int(clean[key])
                except (TypeError, ValueError):
                    raise LoadError(f"row {i}: {key} {clean[key]!r} is not an integer", path=path) from None
        if isinstance(clean.get("settings"), str):
            try:
                clean["settings"] = json.loads(clean["settings"])
            except json.JSONDecodeError:
                raise LoadError(f"row {i}: settings must be a JSON object, got {clean['settings']!r}", path=path) from None
        scan = Path(clean.pop("scan")).expanduser()
        out.append({"scan": scan if scan.is_absolute() else path.parent / scan, **clean})
    return out


def expand_inputs(inputs) -> list[BatchItem]:
    """The batch's items for ``inputs``: paths of scans (folders or files), glob patterns, and
    manifests (``.csv``/``.json`` with a ``scan`` column and optional overrides). Names are the scans'
    stems, made unique with a short hash of the path where two scans share one; a path given twice is
    one item. Nothing matching, or a missing path, is an error naming it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     for n in ("a", "b"):
    ...         _ = pathlib.Path(d, n, "x.raw").parent.mkdir()
    ...     [i.name for i in expand_inputs([f"{d}/*"])]
    ['a', 'b']
    """
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    rows: list[dict] = []
    for given in inputs:
        text = str(given)
        path = Path(text).expanduser()
        if path.is_file() and path.suffix.lower() in _MANIFEST_SUFFIXES and _is_manifest(path):
            rows += _manifest_rows(path)
        elif path.exists():
            rows.append({"scan": path})
        elif glob.has_magic(text):
            matches = sorted(glob.glob(os.path.expanduser(text)))
            if not matches:
                raise LoadError(f"the pattern {text!r} matches no file or folder")
            rows += [{"scan": Path(m)} for m in matches if not Path(m).name.startswith(".")]
        else:
            raise LoadError("no such scan, folder or manifest", path=path)
    seen: dict[Path, dict] = {}
    for row in rows:
        seen.setdefault(Path(os.path.abspath(row["scan"])), row)
    stems: dict[str, int] = {}
    for path in seen:
        stems[_safe_stem(path)] = stems.get(_safe_stem(path), 0) + 1
    items = []
    for path, row in seen.items():
        # A manifest's missing scan is that item's failure (failures.json), not the batch's.
        stem = row.get("name") or _safe_stem(path)
        if stems.get(_safe_stem(path), 0) > 1 and "name" not in row:
            stem = f"{stem}-{hashlib.sha1(str(path).encode()).hexdigest()[:6]}"
        overrides = {k: v for k, v in row.items() if k not in ("scan", "name")}
        items.append(BatchItem(path, stem, overrides))
    names = [i.name for i in items]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise LoadError(f"two scans would write the same outputs ({', '.join(dupes)}); give them distinct names "
                        "in the manifest")
    return items


def _is_manifest(path: Path) -> bool:
    """A .json that is a scene or a raw sidecar is a scan's file, not a manifest."""
    if path.suffix.lower() == ".csv":
        return True
    try:
        head = path.read_text(encoding="utf-8")[:4096]
    except (OSError, UnicodeDecodeError):
        return False
    return '"lvox_scene"' not in head and '"lvox_raw"' not in head
