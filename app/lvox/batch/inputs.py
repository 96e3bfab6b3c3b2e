"""What a batch renders: scans given as folders, files, globs or a manifest (CSV or JSON) with
per-scan overrides, each made one :class:`BatchItem` with a stable, unique output name."""

from __future__ import annotations

import csv
import glob
import hashlib
import io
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
    # A file loses its extension only (a series UID 1.2.840.5.nrrd keeps its dotted stem).
    name = path.name
    if path.is_file():
        from lvox.io.load import extension

        ext = extension(path)
        if ext and len(ext) < len(name) and not ext[1:].isdigit():  # "1.2.840.5" (a DICOM file) is all stem
            name = name[:-len(ext)]
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "scan"


#: What a manifest's ``name`` may be: a plain file stem (it names files in the output folder).
_NAME = re.compile(r"[A-Za-z0-9._-]{1,200}")
#: Names an item may not take: ``failures.json`` is the batch's own file in the output folder.
RESERVED_NAMES = ("failures",)


def _reserved(name: str) -> bool:
    return name.lower() in RESERVED_NAMES


def _check_name(value, i: int, path: Path) -> str:
    if not isinstance(value, str):
        raise LoadError(f"row {i}: name must be a string, got {type(value).__name__} {value!r}", path=path)
    if not _NAME.fullmatch(value) or value.startswith("."):
        raise LoadError(f"row {i}: name {value[:80]!r} must be 1 to 200 of the characters A-Z a-z 0-9 . _ - and "
                        "not start with '.' (it names the item's files in the output folder)", path=path)
    if _reserved(value):
        raise LoadError(f"row {i}: name {value!r} is reserved (the batch writes {value}.json itself)", path=path)
    return value


def _check_int(value, key: str, i: int, path: Path) -> int:
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    if isinstance(value, str) and re.fullmatch(r"\s*[+-]?\d{1,19}\s*", value):
        return int(value)
    raise LoadError(f"row {i}: {key} {value!r} is not an integer", path=path)


def _check_transfer_function(value, i: int, path: Path):
    """A preset name stays a name; a file (``{"file": ...}``, or a string naming a .json file) is made
    absolute against the manifest's folder; inline curves (an object) are the scene's to check."""
    if isinstance(value, str):
        from lvox.transfer import preset_names

        if value in preset_names() or not (value.lower().endswith(".json") or "/" in value or os.sep in value):
            return value  # a preset (an unknown one is the item's error, listing the presets)
        value = {"file": value}
    if not isinstance(value, dict):
        raise LoadError(f"row {i}: transfer_function must be a preset name, a file or an object, got "
                        f"{type(value).__name__} {value!r}", path=path)
    if "file" in value:
        file = value["file"]
        if not isinstance(file, str) or not file:
            raise LoadError(f"row {i}: transfer_function file must be a path, got {file!r}", path=path)
        file = Path(file).expanduser()
        value = {**value, "file": str(file if file.is_absolute() else path.parent.resolve() / file)}
    return value


def _manifest_rows(path: Path) -> list[dict]:
    try:
        text = path.read_text(encoding="utf-8-sig")  # Excel starts its UTF-8 CSVs with a byte-order mark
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
        try:  # newline="": a quoted field may hold line breaks
            reader = csv.DictReader(io.StringIO(text, newline=""))
            rows = [{k.strip(): (v or "").strip() for k, v in row.items() if isinstance(k, str) and k.strip()}
                    for row in reader]
        except csv.Error as e:
            raise LoadError(f"invalid CSV: {e}", path=path) from None
    out = []
    for i, row in enumerate(rows, start=1):
        unknown = sorted(set(row) - set(MANIFEST_FIELDS))
        if unknown:
            raise LoadError(f"row {i}: unknown field(s) {', '.join(map(repr, unknown))}; a row has "
                            f"{', '.join(MANIFEST_FIELDS)}", path=path)
        if not row.get("scan"):
            raise LoadError(f"row {i}: no scan path", path=path)
        if not isinstance(row["scan"], str):
            raise LoadError(f"row {i}: scan must be a path, got {type(row['scan']).__name__} {row['scan']!r}",
                            path=path)
        clean = {k: v for k, v in row.items() if v not in ("", None)}
        if "name" in clean:
            clean["name"] = _check_name(clean["name"], i, path)
        for key in ("width", "height", "seed"):
            if key in clean:
                clean[key] = _check_int(clean[key], key, i, path)
        if "integrator" in clean and not isinstance(clean["integrator"], str):
            raise LoadError(f"row {i}: integrator must be a name, got {clean['integrator']!r}", path=path)
        if isinstance(clean.get("settings"), str):
            try:
                clean["settings"] = json.loads(clean["settings"])
            except json.JSONDecodeError:
                raise LoadError(f"row {i}: settings must be a JSON object, got {clean['settings']!r}", path=path) from None
        if "settings" in clean and not isinstance(clean["settings"], dict):
            raise LoadError(f"row {i}: settings must be a JSON object (setting: value), got "
                            f"{type(clean['settings']).__name__} {clean['settings']!r}", path=path)
        if "transfer_function" in clean:
            clean["transfer_function"] = _check_transfer_function(clean["transfer_function"], i, path)
        scan = Path(clean.pop("scan")).expanduser()
        out.append({"scan": scan if scan.is_absolute() else path.parent / scan, **clean})
    return out


def expand_inputs(inputs) -> list[BatchItem]:
    """The batch's items for ``inputs``: paths of scans (folders or files), glob patterns, and
    manifests (``.csv``/``.json`` with a ``scan`` column and optional overrides). Names are the scans'
    stems (or the manifest's ``name``), made unique with a short hash of the path where two scans share
    one; a path given twice is one item unless its rows differ (other names or overrides: one item
    each, and two that would take one name are an error). A glob skips raw sidecars. Nothing matching,
    or a missing path, is an error naming it.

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
            rows += [{"scan": Path(m)} for m in matches if not Path(m).name.startswith(".") and not _is_sidecar(m)]
        else:
            raise LoadError("no such scan, folder or manifest", path=path)
    # One scan listed twice is one item when the rows are the same, or when a row says nothing (no
    # name, no overrides) about a scan another row lists; rows that differ are items of their own.
    by_path: dict[Path, list[dict]] = {}
    for row in rows:
        by_path.setdefault(Path(os.path.abspath(row["scan"])), []).append(row)
    kept: list[tuple[Path, dict]] = []
    for path, listed in by_path.items():
        full = [r for r in listed if set(r) - {"scan"}]
        distinct: list[dict] = []
        for r in (full or listed[:1]):
            r = {k: v for k, v in r.items() if k != "scan"}
            if r not in distinct:
                distinct.append(r)
        kept += [(path, r) for r in distinct]
    stems: dict[str, int] = {}
    for path in by_path:
        stems[_safe_stem(path)] = stems.get(_safe_stem(path), 0) + 1
    items = []
    for path, row in kept:
        # A manifest's missing scan is that item's failure (failures.json), not the batch's.
        stem = row.get("name") or _safe_stem(path)
        if "name" not in row and (stems.get(_safe_stem(path), 0) > 1 or _reserved(stem)):
            stem = f"{stem}-{hashlib.sha1(str(path).encode()).hexdigest()[:6]}"
        overrides = {k: v for k, v in row.items() if k != "name"}
        items.append(BatchItem(path, stem, overrides))
    names = [i.name for i in items]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise LoadError(f"two scans would write the same outputs ({', '.join(dupes)}); give them distinct names "
                        "in the manifest")
    return items


def _is_sidecar(match: str) -> bool:
    """Whether a glob's match is the sidecar of a raw file or slice folder beside it (not a scan)."""
    from lvox.io.raw import sidecar_path

    path = Path(match)
    if not path.name.lower().endswith(".json") or len(path.name) <= len(".json"):
        return False
    described = path.with_name(path.name[:-len(".json")])
    return described.exists() and sidecar_path(described) == path


def _is_manifest(path: Path) -> bool:
    """A .json that is a scene or a raw sidecar is a scan's file, not a manifest."""
    if path.suffix.lower() == ".csv":
        return True
    try:
        head = path.read_text(encoding="utf-8")[:4096]
    except (OSError, UnicodeDecodeError):
        return False
    return '"lvox_scene"' not in head and '"lvox_raw"' not in head
