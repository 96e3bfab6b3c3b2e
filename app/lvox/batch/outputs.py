"""What a batch leaves per scan: images (EXR + PNG) and a sidecar JSON saying what produced them,
written atomically with the sidecar last, so that a sidecar whose fingerprint matches means the item
is complete and a rerun skips it; anything else is redone."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import socket
import subprocess
from pathlib import Path

from lvox.atomic import write_text

#: Version of the sidecar format.
SIDECAR_VERSION = 1
# Bytes read at a time while hashing inputs.
_CHUNK = 1 << 20


def input_files(source) -> list[Path]:
    """The files a render reads: for a :class:`~lvox.scene.Scene`, every path of its
    ``input_paths()`` (the scan, the template's meshes, transfer-function files and environment map);
    for a path, that one. Each path brings what the loader reads with it: a folder's regular files,
    the raw sidecar of a raw file or slice folder, and the data half of a header + data pair
    (MetaImage ``.mhd``, detached NRRD ``.nhdr``, Analyze/NIfTI ``.hdr``/``.img``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = pathlib.Path(d, "a.dcm").write_bytes(b"x"); [p.name for p in input_files(d)]
    ['a.dcm']
    """
    from lvox.io.raw import sidecar_path as raw_sidecar

    paths = source.input_paths() if hasattr(source, "input_paths") else [Path(source)]
    out: list[Path] = []
    for path in paths:
        path = Path(path)
        if path.is_dir():
            found = sorted(p for p in path.rglob("*") if p.is_file() and not p.name.startswith("."))
        else:
            found = [path] + _data_files(path)
        side = raw_sidecar(path)
        found += [side] if side.is_file() else []
        out += [p for p in found if p not in out]
    return out


def _data_files(header: Path) -> list[Path]:
    """The data files a header names or pairs with (best effort: a header the loader refuses is its
    error to report; a file that is not there is left out)."""
    from lvox.io.load import extension

    ext = extension(header)
    names: list[str] = []
    if ext in (".hdr",):
        names = [header.with_suffix(e).name for e in (".img", ".IMG")]
    elif ext in (".mhd", ".mha"):
        names = _detached(header, r"ElementDataFile\s*=\s*(.*)", stop_blank=False)
    elif ext in (".nhdr", ".nrrd"):
        names = _detached(header, r"data ?file\s*:=?\s*(.*)", stop_blank=True)
    files = []
    for name in names:
        data = Path(name) if os.path.isabs(name) else header.parent / name
        if data.is_file() and data not in files:
            files.append(data)
    return files


def _detached(header: Path, field: str, *, stop_blank: bool) -> list[str]:
    """The file names of a header's data-file ``field``: one name, a ``LIST`` (the names follow, one a
    line) or a printf pattern ``name%d.raw first last step``."""
    import re

    try:
        with open(header, "rb") as f:
            lines = f.read(1 << 16).decode("latin-1").splitlines()
    except OSError:
        return []
    for k, line in enumerate(lines):
        if stop_blank and k and not line.strip():
            return []  # the header's end: the data follow in the file itself
        match = re.fullmatch(field, line.strip(), flags=re.IGNORECASE)
        if not match:
            continue
        value = match.group(1).strip()
        words = value.split()
        if not words or words[0].upper() == "LOCAL":
            return []
        if words[0].upper() == "LIST":
            return " ".join(lines[k + 1:]).split()
        if "%" in words[0] and len(words) >= 4:
            try:
                first, last, step = (int(w) for w in words[1:4])
                return [words[0] % n for n in range(first, last + (1 if step > 0 else -1), step)][:100000]
            except (ValueError, TypeError, ZeroDivisionError):
                return []
        return [value]
    return []


def describe_inputs(source) -> list[dict]:
    """Each input file's path, size and SHA-256 (what the sidecar records and resumes compare);
    ``source`` is a scene or a path, as :func:`input_files` takes.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "v.raw"); _ = p.write_bytes(b"abc")
    ...     describe_inputs(p)[0]["sha256"][:8]
    'ba7816bf'
    """
    out = []
    for path in input_files(source):
        digest = hashlib.sha256()
        with open(path, "rb") as f:
            while chunk := f.read(_CHUNK):
                digest.update(chunk)
        out.append({"path": str(path), "bytes": path.stat().st_size, "sha256": digest.hexdigest()})
    return out


def fingerprint(scene: dict, frames: int | None, inputs: list[dict], options: dict | None = None) -> str:
    """What decides an item's outputs: the lvox version, the scene data, the frame count, the inputs'
    hashes and the output ``options`` (exposure; a turntable's fps and video). Same fingerprint, same
    outputs.

    Examples
    --------
    >>> fingerprint({"a": 1}, None, []) == fingerprint({"a": 1}, None, [])
    True
    >>> fingerprint({"a": 1}, None, [], {"exposure": 1.0}) == fingerprint({"a": 1}, None, [])
    False
    """
    import lvox

    doc = {"lvox": getattr(lvox, "__version__", "?"), "scene": scene, "frames": frames,
           "inputs": [(i["bytes"], i["sha256"]) for i in inputs]}
    if options:
        doc["options"] = options
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def sidecar_path(out_dir: str | os.PathLike, name: str) -> Path:
    """Where an item's sidecar goes.

    Examples
    --------
    >>> sidecar_path("/out", "head").name
    'head.json'
    """
    return Path(out_dir) / f"{name}.json"


def finished(out_dir: str | os.PathLike, name: str, print_: str) -> dict | None:
    """The item's sidecar when it is complete for fingerprint ``print_`` (every output it lists is
    there with its size), else None: the item is to be (re)done.

    Examples
    --------
    >>> finished("/nonexistent", "head", "abc") is None
    True
    """
    side = sidecar_path(out_dir, name)
    try:
        doc = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("fingerprint") != print_ or not isinstance(doc.get("outputs", []), list):
        return None
    for out in doc.get("outputs", []):  # a sidecar not as this lvox writes it: the item is redone
        if not isinstance(out, dict) or not isinstance(out.get("path"), str) or not isinstance(out.get("bytes"), int):
            return None
        path = Path(out_dir) / out["path"]
        try:
            if not path.is_file() or path.stat().st_size != out["bytes"]:
                return None
        except (OSError, ValueError):
            return None
    return doc


def save_image(result, path: Path, exposure: float = 0.0) -> dict:
    """Writes one image (atomically, as every lvox image is written); returns its sidecar record (path relative to the batch folder later).

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from lvox.render import RenderResult
    >>> r = RenderResult(np.ones((2, 2, 3), np.float32), {}, {}, "direct")
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_image(r, pathlib.Path(d, "x.png"))["bytes"] > 0
    True
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    result.save(path, exposure=exposure)  # lvox.io.image.write_image: atomic already
    return {"path": str(path), "bytes": path.stat().st_size}


def git_revision() -> str | None:
    """The lvox source tree's git revision, when it is a checkout (None for an installed wheel).

    Examples
    --------
    >>> git_revision() is None or len(git_revision()) == 40
    True
    """
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    rev = out.stdout.strip()
    return rev if out.returncode == 0 and len(rev) == 40 else None


def host() -> dict:
    """The machine that rendered: name, platform, CPU count.

    Examples
    --------
    >>> sorted(host())
    ['cpus', 'name', 'platform']
    """
    return {"name": socket.gethostname(), "platform": platform.platform(), "cpus": os.cpu_count()}


def write_sidecar(out_dir: str | os.PathLike, name: str, doc: dict) -> Path:
    """Writes the item's sidecar (atomically, last: it marks the item complete).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     write_sidecar(d, "head", {"fingerprint": "x", "outputs": []}).name
    'head.json'
    """
    import lvox

    out_dir = Path(out_dir).resolve()
    rel = []  # paths relative to the batch folder: it may be moved or shared as a whole
    for out in doc.get("outputs", []):
        rel.append({**out, "path": Path(out["path"]).resolve().relative_to(out_dir).as_posix()})
    full = {"lvox_batch_item": SIDECAR_VERSION, "lvox_version": getattr(lvox, "__version__", "?"),
            "git_revision": git_revision(), "host": host(), **doc, "outputs": rel}
    return write_text(sidecar_path(out_dir, name), json.dumps(full, indent=1, default=str) + "\n")
