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


def input_files(scan: str | os.PathLike) -> list[Path]:
    """The files a scan is read from: the file (and its raw sidecar), or every regular file of a folder.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = pathlib.Path(d, "a.dcm").write_bytes(b"x"); [p.name for p in input_files(d)]
    ['a.dcm']
    """
    scan = Path(scan)
    if scan.is_dir():
        return sorted(p for p in scan.rglob("*") if p.is_file() and not p.name.startswith("."))
    files = [scan]
    side = scan.with_name(scan.name + ".json")
    return files + [side] if side.is_file() else files


def describe_inputs(scan: str | os.PathLike) -> list[dict]:
    """Each input file's path, size and SHA-256 (what the sidecar records and resumes compare).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d, "v.raw"); _ = p.write_bytes(b"abc")
    ...     describe_inputs(p)[0]["sha256"][:8]
    'ba7816bf'
    """
    out = []
    for path in input_files(scan):
        digest = hashlib.sha256()
        with open(path, "rb") as f:
            while chunk := f.read(_CHUNK):
                digest.update(chunk)
        out.append({"path": str(path), "bytes": path.stat().st_size, "sha256": digest.hexdigest()})
    return out


def fingerprint(scene: dict, frames: int | None, inputs: list[dict]) -> str:
    """What decides an item's outputs: the lvox version, the scene data, the frame count and the
    inputs' hashes. Same fingerprint, same images.

    Examples
    --------
    >>> fingerprint({"a": 1}, None, []) == fingerprint({"a": 1}, None, [])
    True
    """
    import lvox

    doc = {"lvox": getattr(lvox, "__version__", "?"), "scene": scene, "frames": frames,
           "inputs": [(i["bytes"], i["sha256"]) for i in inputs]}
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
    if not isinstance(doc, dict) or doc.get("fingerprint") != print_:
        return None
    for out in doc.get("outputs", []):
        path = Path(out_dir) / out["path"]
        if not path.is_file() or path.stat().st_size != out["bytes"]:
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
