"""``lvox bench load``: loading real scans against reading the same files with plain pydicom /
numpy, and the loaders' memory peak relative to the volume's own bytes."""

from __future__ import annotations

import json
import os
import tracemalloc
from pathlib import Path

from lvox.atomic import write_text

#: Where the shared real scans live, relative to the repository root.
from lvox.bench.timing import median_seconds  # noqa: E402
from lvox.bench.scenes import BUNNY_CT, HEAD_CT, find_scan  # noqa: E402  (one rule for where the shared scans are)


def _median_seconds(fn, repeats: int) -> float:
    return median_seconds(lambda k: fn(), repeats)[0]


def _peak_bytes(fn) -> tuple[int, object]:
    tracemalloc.start()
    try:
        out = fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak, out


def dicom_head(folder: Path, repeats: int = 5) -> dict:
    """lvox's DICOM loader vs ``[pydicom.dcmread(f).pixel_array for f in files]`` on one series.

    Examples
    --------
    >>> r = dicom_head(find_scan(HEAD_CT), repeats=3)  # doctest: +SKIP
    >>> sorted(r)[:3]  # doctest: +SKIP
    ['dims', 'files', 'lvox_seconds']
    """
    import pydicom

    from lvox.io.dicom import load_dicom

    files = sorted(p for p in folder.iterdir() if p.is_file())
    plain = _median_seconds(lambda: [pydicom.dcmread(f).pixel_array for f in files], repeats)
    ours = _median_seconds(lambda: load_dicom(folder), repeats)
    peak, vol = _peak_bytes(lambda: load_dicom(folder))
    return {"files": len(files), "dims": list(vol.dims), "plain_pydicom_seconds": plain, "lvox_seconds": ours,
            "time_ratio": ours / plain, "volume_bytes": vol.nbytes, "peak_bytes": peak,
            "peak_over_volume": peak / vol.nbytes}


def raw_bunny(path: Path, repeats: int = 5) -> dict:
    """lvox's raw loader vs ``numpy.fromfile`` on the bunny.

    Examples
    --------
    >>> r = raw_bunny(find_scan(BUNNY_CT), repeats=3)  # doctest: +SKIP
    >>> r["dims"]  # doctest: +SKIP
    [256, 256, 180]
    """
    import numpy as np

    from lvox.io.raw import load_raw

    spec = dict(dims=(256, 256, 180), dtype="int16", endian="big", spacing=(0.675782, 0.675782, 1.0),
                intercept=-1024.0)
    plain = _median_seconds(lambda: np.fromfile(path, dtype=">i2"), repeats)
    ours = _median_seconds(lambda: load_raw(path, **spec), repeats)
    peak, vol = _peak_bytes(lambda: load_raw(path, **spec))
    return {"dims": list(vol.dims), "plain_numpy_seconds": plain, "lvox_seconds": ours, "time_ratio": ours / plain,
            "volume_bytes": vol.nbytes, "peak_bytes": peak, "peak_over_volume": peak / vol.nbytes}


def run(out_dir: str | os.PathLike = "bench-load", *, repeats: int = 5) -> dict:
    """Runs the loading benchmark on the shared real scans that are present; writes results.json.

    Examples
    --------
    >>> results = run("bench-load", repeats=3)  # doctest: +SKIP
    >>> sorted(results)  # doctest: +SKIP
    ['bunny_raw', 'repeats', 'vhf_head_ct']
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results: dict = {"repeats": repeats}
    head, bunny = find_scan(HEAD_CT), find_scan(BUNNY_CT)  # a missing scan stops the bench, saying where it looked
    results["vhf_head_ct"] = dicom_head(head, repeats)
    results["bunny_raw"] = raw_bunny(bunny, repeats)
    write_text(out / "results.json", json.dumps(results, indent=2) + "\n")
    for name, r in results.items():
        if isinstance(r, dict) and "time_ratio" in r:
            print(f"{name}: lvox {r['lvox_seconds']:.3f} s vs plain {r.get('plain_pydicom_seconds', r.get('plain_numpy_seconds')):.3f} s "
                  f"(x{r['time_ratio']:.2f}); peak memory {r['peak_bytes'] / 2**20:.0f} MiB = "
                  f"{r['peak_over_volume']:.2f} x the volume's {r['volume_bytes'] / 2**20:.0f} MiB")
        elif isinstance(r, dict) and "skipped" in r:
            print(f"{name}: skipped ({r['skipped']})")
    return results
