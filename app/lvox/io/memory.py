"""Memory guard and downsampling shared by the volume loaders.

Every loader estimates the bytes a volume will take *before* allocating it and calls
:func:`check_memory`; above the limit (default: half of physical memory, or ``LVOX_MEMORY_LIMIT``
in bytes) it refuses with a message that proposes the smallest block-average ``downsample``
factor that fits. :func:`downsample_blocks` does that averaging.

Examples
--------
>>> check_memory(10 * 2**20, shape=(100, 100, 100), itemsize=2, path="scan", limit=2**30)
>>> downsample_blocks(np.ones((4, 4, 4), np.float32), 2)[0].shape
(2, 2, 2)
"""

from __future__ import annotations

import math
import os

import numpy as np

from lvox.errors import LoadError

STORAGE_DTYPES = {"int16": np.int16, "float32": np.float32}


def physical_memory() -> int:
    """Bytes of physical memory of this machine (a conservative 4 GiB when unknown).

    Examples
    --------
    >>> physical_memory() > 0
    True
    """
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 4 * 2**30


def memory_limit(limit: int | None = None) -> int:
    """The limit in bytes: ``limit`` if given, else ``LVOX_MEMORY_LIMIT``, else half of physical memory.

    Examples
    --------
    >>> memory_limit(1000)
    1000
    """
    if limit is not None:
        if limit <= 0:
            raise LoadError(f"memory limit must be > 0 bytes, got {limit}")
        return int(limit)
    env = os.environ.get("LVOX_MEMORY_LIMIT")
    if env:
        try:
            return int(float(env))
        except ValueError:
            raise LoadError(f"LVOX_MEMORY_LIMIT={env!r} is not a number of bytes") from None
    return physical_memory() // 2


def check_memory(nbytes: int, *, shape, itemsize: int, path=None, limit: int | None = None,
                 downsample: int = 1) -> None:
    """Raises LoadError when ``nbytes`` exceed the limit, proposing a downsample factor that fits.

    ``shape`` is the voxel grid (any axis order) before downsampling by ``downsample``.

    Examples
    --------
    >>> try:
    ...     check_memory(8 * 2**30, shape=(2048, 2048, 1024), itemsize=2, path="big.raw", limit=2**30)
    ... except LoadError as e:
    ...     print(e)
    big.raw: loading needs 8.0 GiB, above the limit of 1.0 GiB; downsample=2 would need 1.0 GiB (or raise the limit with memory_limit= or LVOX_MEMORY_LIMIT)
    """
    cap = memory_limit(limit)
    if nbytes <= cap:
        return
    voxels = math.prod(int(s) for s in shape)
    factor = max(1, downsample)
    while True:
        factor += 1
        after = math.prod(-(-int(s) // factor) for s in shape) * itemsize
        if after <= cap or factor >= 64:
            break
    if not voxels:
        raise LoadError("empty volume", path=path)
    if after > cap:  # not even downsample=64 fits: proposing a factor would mislead
        raise LoadError(f"loading needs {format_size(nbytes)}, far above the limit of {format_size(cap)} (even "
                        f"downsample=64 would need {format_size(after)}); raise the limit with memory_limit= or "
                        "LVOX_MEMORY_LIMIT",
                        path=path)
    raise LoadError(
        f"loading needs {format_size(nbytes)}, above the limit of {format_size(cap)}; downsample={factor} would "
        f"need {format_size(after)} (or raise the limit with memory_limit= or LVOX_MEMORY_LIMIT)",
        path=path,
    )


def require_memory(need: int, what: str, remedy: str, *, path=None, error: type = LoadError,
                   limit: int | None = None) -> int:
    """Raises ``error`` when ``what`` needs more than the memory limit (nothing is allocated yet);
    returns the limit. The one guard of every allocation that grows with the input; volume loaders
    use :func:`check_memory`, which also proposes a downsample factor.

    Examples
    --------
    >>> require_memory(2**20, "a test", "use less", limit=2**30) == 2**30
    True
    >>> require_memory(2**31, "reading x", "use less", limit=2**30)
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: reading x needs about 2.0 GiB, above the memory limit of 1.0 GiB (LVOX_MEMORY_LIMIT); use less
    """
    cap = memory_limit(limit)
    if need > cap:
        message = (f"{what} needs about {format_size(need)}, above the memory limit of {format_size(cap)} "
                   f"(LVOX_MEMORY_LIMIT); {remedy}")
        raise error(message, path=path) if path is not None else error(message)
    return cap


def format_size(n: float) -> str:
    """Bytes as GiB (from 1 GiB) or MiB, one decimal: how memory messages state sizes.

    Examples
    --------
    >>> format_size(3 * 2**30), format_size(5 * 2**20)
    ('3.0 GiB', '5.0 MiB')
    """
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.1f} MiB"


def downsample_blocks(hu: np.ndarray, factor: int, spacing=(1.0, 1.0, 1.0)):
    """Block average by ``factor`` along each axis of a (nz, ny, nx) array; partial edge blocks
    average what they have. Returns (array as float32, new spacing (sx, sy, sz)).

    Examples
    --------
    >>> a, sp = downsample_blocks(np.arange(8, dtype=np.float32).reshape(2, 2, 2), 2, (0.5, 0.5, 1.0))
    >>> a.tolist(), sp
    ([[[3.5]]], (1.0, 1.0, 2.0))
    """
    if int(factor) != factor or factor < 1:
        raise LoadError(f"downsample must be a positive integer, got {factor!r}")
    factor = int(factor)
    if factor == 1:
        return hu, tuple(float(s) for s in spacing)
    nz, ny, nx = hu.shape
    pad = [(0, (-n) % factor) for n in (nz, ny, nx)]
    data = hu.astype(np.float32)
    weights = np.ones_like(data)
    if any(p[1] for p in pad):
        data = np.pad(data, pad)
        weights = np.pad(weights, pad)
    shape = (data.shape[0] // factor, factor, data.shape[1] // factor, factor, data.shape[2] // factor, factor)
    total = data.reshape(shape).sum(axis=(1, 3, 5))
    count = weights.reshape(shape).sum(axis=(1, 3, 5))
    return (total / count).astype(np.float32), tuple(float(s) * factor for s in spacing)


def to_storage(hu: np.ndarray, storage: str | None):
    """Casts to the storage dtype (``"int16"`` rounds and clips to the int16 range; ``"float32"``);
    None keeps int16 data as int16 and makes anything else float32.

    Examples
    --------
    >>> to_storage(np.array([1.6, -40000.0]), "int16").tolist()
    [2, -32768]
    """
    if storage is None:
        return hu if hu.dtype == np.int16 else hu.astype(np.float32)
    if storage not in STORAGE_DTYPES:
        raise LoadError(f"storage {storage!r} must be one of {', '.join(STORAGE_DTYPES)}")
    if storage == "int16":
        if hu.dtype == np.int16:
            return hu
        return np.clip(np.rint(hu), -32768, 32767).astype(np.int16)
    return hu.astype(np.float32)
