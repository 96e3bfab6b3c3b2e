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
        self._derived: dict = {}  # volume key -> (what it was made for, what was made)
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

    def derived(self, volume: Volume, key, make: Callable[[object], object]):
        """What ``make`` builds from ``volume`` for ``key`` (the core's medium for a transfer function and
        a placement), kept beside the cached volume whose voxels ``volume`` shares: the same key finds it
        again; another key calls ``make(previous)``, ``previous`` being what was kept for the key before
        (``None`` if nothing: a cheap edit may start from it), and keeps the new one instead. It leaves
        with the volume. A volume not in the cache (never read through it, or since forgotten) gets
        ``make(None)`` each time.

        Examples
        --------
        >>> import numpy as np
        >>> from lvox.volume import Volume
        >>> cache = VolumeCache()
        >>> v = cache.get(("generator", "box", "{}"), lambda: Volume.from_spacing(np.zeros((2, 2, 2), np.int16)))
        >>> cache.derived(v, "tf a", lambda before: [1]) is cache.derived(v, "tf a", lambda before: [2])
        True
        >>> cache.derived(v, "tf b", lambda before: before + [3])
        [1, 3]
        """
        with self._lock:
            owner = next((k for k, found in self._items.items() if found.hu is volume.hu), None)
            kept = self._derived.get(owner) if owner is not None else None
        if kept is not None and kept[0] == key:
            return kept[1]
        value = make(None if kept is None else kept[1])
        if owner is not None:
            with self._lock:
                if owner in self._items:
                    self._derived[owner] = (key, value)
        return value


#: The process-wide cache that scene assembly reads through.
VOLUMES = VolumeCache()
