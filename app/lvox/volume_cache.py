"""Scans read once per process: a re-render of the same scene (the app after an orbit, a turntable)
finds the volume it read last instead of decoding the files again. An entry is found only while every
file behind it is unchanged (size and modification time), so an edited scan is read afresh; at most
two volumes are kept.

Examples
--------
>>> from lvox.volume import Volume
>>> import numpy as np
>>> cache = VolumeCache()
>>> v = cache.get(("generator", "box", "{}"), lambda: Volume.from_spacing(np.zeros((2, 2, 2), np.int16)))
>>> w = cache.get(("generator", "box", "{}"), lambda: 1 / 0)  # found: the loader is not called
>>> w.hu is v.hu, w is v
(True, False)
"""

from __future__ import annotations

import copy
import os
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Callable

from lvox.volume import Volume


def files_signature(path: str | os.PathLike) -> tuple:
    """(name, size, mtime_ns) of a file, or of every file in a folder (sorted): what must be unchanged for
    a cached read of it to stand.

    Examples
    --------
    >>> files_signature("/no/such/file")
    ()
    """
    p = Path(path)
    try:
        if p.is_file():
            st = p.stat()
            return ((p.name, st.st_size, st.st_mtime_ns),)
        if p.is_dir():
            out = []
            for child in sorted(p.iterdir()):
                if child.is_file():
                    st = child.stat()
                    out.append((child.name, st.st_size, st.st_mtime_ns))
            return tuple(out)
    except OSError:
        return ()
    return ()


class VolumeCache:
    """A small least-recently-used cache of volumes by key; returns copies that share the voxels.

    Examples
    --------
    >>> VolumeCache(capacity=1).capacity
    1
    """

    def __init__(self, capacity: int = 2):
        self.capacity = capacity
        self._items: OrderedDict = OrderedDict()
        self._derived: dict = {}  # volume key -> OrderedDict of what was made from it, by what for
        self._lock = threading.Lock()

    def get(self, key, load: Callable[[], Volume]) -> Volume:
        """The volume for ``key``: the cached one, or ``load()``'s (then kept). The copy returned has its own
        ``world_from_voxel`` and metadata; its voxels are the cached array, made read-only.

        Examples
        --------
        >>> VolumeCache.get.__name__
        'get'
        """
        with self._lock:
            found = self._items.get(key)
            if found is not None:
                self._items.move_to_end(key)
        if found is None:
            found = load()
            if isinstance(found, Volume):
                found.hu.setflags(write=False)  # shared by every render that finds it
                if found.albedo is not None:
                    found.albedo.setflags(write=False)
                with self._lock:
                    self._items[key] = found
                    self._items.move_to_end(key)
                    while len(self._items) > self.capacity:
                        evicted, _ = self._items.popitem(last=False)
                        self._derived.pop(evicted, None)
        if not isinstance(found, Volume):
            return found
        out = copy.copy(found)
        out.world_from_voxel = found.world_from_voxel.copy()
        out.metadata = copy.deepcopy(found.metadata)
        return out

    def clear(self) -> None:
        """Forgets every volume.

        Examples
        --------
        >>> c = VolumeCache(); c.clear(); len(c._items)
        0
        """
        with self._lock:
            self._items.clear()
            self._derived.clear()

    def derived(self, volume: Volume, key, make: Callable[[list], object], *, slots: int = 4):
        """What ``make`` builds from ``volume`` for ``key`` (the core's medium for a transfer function and
        a placement), kept beside the cached volume whose voxels ``volume`` shares: the same key finds it
        again; another key calls ``make(kept)``, ``kept`` being what is kept for this volume's other keys,
        most recent first (a cheap edit may start from one), and keeps the new one too. Each volume keeps
        its ``slots`` most recent (a scene may place one scan twice, as bone and as skin), and they leave
        with it. A volume not in the cache (never read through it, or since forgotten) gets ``make([])``
        each time.

        Examples
        --------
        >>> import numpy as np
        >>> from lvox.volume import Volume
        >>> cache = VolumeCache()
        >>> v = cache.get(("generator", "box", "{}"), lambda: Volume.from_spacing(np.zeros((2, 2, 2), np.int16)))
        >>> cache.derived(v, "tf a", lambda kept: [1]) is cache.derived(v, "tf a", lambda kept: [2])
        True
        >>> cache.derived(v, "tf b", lambda kept: kept[0] + [3])
        [1, 3]
        """
        with self._lock:
            owner = next((k for k, found in self._items.items() if found.hu is volume.hu), None)
            kept = self._derived.get(owner) if owner is not None else None
            if kept is not None and key in kept:
                kept.move_to_end(key)
                return kept[key]
            others = list(reversed(kept.values())) if kept is not None else []
        value = make(others)
        with self._lock:
            found = self._items.get(owner) if owner is not None else None
            if found is not None and found.hu is volume.hu:  # still that very scan (not evicted and read again)
                kept = self._derived.setdefault(owner, OrderedDict())
                kept[key] = value
                while len(kept) > slots:
                    kept.popitem(last=False)
        return value


#: The process-wide cache that scene assembly reads through.
VOLUMES = VolumeCache()
