"""What data a benchmark really rendered: every volume and mesh source of a scene, with the sizes and
content hashes of the files behind it, so that each result row says what it measured.

Examples
--------
>>> from lvox.scene import Scene
>>> s = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]},
...                      "meshes": [{"name": "q", "source": {"kind": "generator", "name": "quad"}}]})
>>> [(d["name"], d["kind"], d["stand_in"]) for d in scene_data(s)]
[('q', 'generator', False)]
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_CHUNK = 1 << 20


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB"):
        if n < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GiB"


def _hash_file(path: Path, digest) -> int:
    size = 0
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            digest.update(chunk)
            size += len(chunk)
    return size


def describe_path(path: str | Path) -> dict:
    """The size, file count and SHA-256 of a file, or of every regular file in a folder (by sorted name).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = pathlib.Path(d, "a.raw").write_bytes(b"abc")
    ...     info = describe_path(pathlib.Path(d, "a.raw"))
    >>> info["bytes"], info["files"], info["sha256"][:12]
    (3, 1, 'ba7816bf8f01')
    """
    path = Path(path)
    digest = hashlib.sha256()
    if path.is_file():
        size, files = _hash_file(path, digest), 1
    elif path.is_dir():
        size = files = 0
        for child in sorted(p for p in path.iterdir() if p.is_file()):
            digest.update(child.name.encode() + b"\0")
            size += _hash_file(child, digest)
            files += 1
    else:
        return {"path": str(path), "exists": False}
    return {"path": str(path), "exists": True, "bytes": size, "files": files, "sha256": digest.hexdigest()}


def scene_data(scene) -> list[dict]:
    """One entry per volume and mesh of ``scene``: its name, source kind, the generator and its
    parameters or the path with :func:`describe_path`'s facts, and ``stand_in`` (True for a synthetic
    stand-in of a missing scan, which the bench names ``...-stand-in``).

    Examples
    --------
    >>> from lvox.bench.scenes import atrium_bunny
    >>> [d["kind"] for d in scene_data(atrium_bunny(8, 6, stand_in=True))][0] in ("raw", "generator")
    True
    """
    out = []
    entries = [("volume", v) for v in scene.volumes] + [("mesh", m) for m in scene.meshes]
    for role, entry in entries:
        source = entry.source
        item = {"role": role, "name": entry.name, "kind": source.kind, "stand_in": "stand-in" in (entry.name or "")}
        if source.kind == "generator":
            item.update(generator=source.name, params=dict(source.params))
        else:
            item.update(describe_path(scene.resolve(source.path)))
            if getattr(source, "downsample", 1) != 1:
                item["downsample"] = source.downsample
        out.append(item)
    return out


def data_summary(data: list[dict]) -> str:
    """A one-line description of :func:`scene_data`'s volumes, for reports.

    Examples
    --------
    >>> data_summary([{"role": "volume", "name": "bunny", "kind": "raw", "path": "/d/b.raw", "bytes": 2048,
    ...                "files": 1, "sha256": "ab" * 32, "stand_in": False}])
    'bunny: raw /d/b.raw (1 file, 2.0 KiB, sha256 abababababab)'
    """
    parts = []
    for d in data:
        if d["role"] != "volume":
            continue
        if d["kind"] == "generator":
            what = f"generator {d['generator']}" + (" (a synthetic stand-in for a missing scan)" if d["stand_in"] else "")
        elif not d.get("exists", True):
            what = f"{d['kind']} {d['path']} (missing)"
        else:
            files = f"{d['files']} file" + ("s" if d["files"] != 1 else "")
            what = f"{d['kind']} {d['path']} ({files}, {_size(d['bytes'])}, sha256 {d['sha256'][:12]})"
        parts.append(f"{d['name']}: {what}")
    return "; ".join(parts) or "no volumes"
