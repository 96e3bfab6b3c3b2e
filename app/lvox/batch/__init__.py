"""Scripted batch renders of many scans, and turntables of one: ``lvox batch`` and :func:`batch`.

Inputs are scans (folders, files, globs, or a CSV/JSON manifest with per-scan overrides) and a scene
template whose volume source path is ``{scan}``; the outputs go to one folder: per scan an EXR, a PNG
and a sidecar JSON (what produced them: version, git revision, integrator and settings, seed, the
inputs' sizes and SHA-256, timings, point-cloud stats, host). Items run on Dask (a LocalCluster of
worker processes by default, or a cluster's scheduler) or here; outputs are atomic and a rerun skips
the items whose sidecar matches their inputs and settings; a scan that fails is recorded in
``failures.json`` and the batch goes on.

Examples
--------
>>> from lvox.batch import batch; batch.__name__
'batch'
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from lvox.batch.executor import run_on_dask, run_serial
from lvox.batch.inputs import expand_inputs
from lvox.batch.template import read_template, scan_slot, scene_for, template_path

__all__ = ["batch", "BatchReport"]


class BatchReport(dict):
    """What a batch did: ``results`` (one record per item: name, scan, status done/skipped/failed,
    error), and the counts ``done``, ``skipped``, ``failed``; ``ok`` is True when nothing failed.

    Examples
    --------
    >>> BatchReport(results=[{"status": "done"}, {"status": "failed"}]).counts()
    {'done': 1, 'skipped': 0, 'failed': 1}
    """

    def counts(self) -> dict:
        """How many items were done, skipped (complete already) and failed.

        Examples
        --------
        >>> BatchReport(results=[]).counts()
        {'done': 0, 'skipped': 0, 'failed': 0}
        """
        out = {"done": 0, "skipped": 0, "failed": 0}
        for r in self["results"]:
            out[r["status"]] += 1
        return out

    @property
    def ok(self) -> bool:
        """Whether no item failed.

        Examples
        --------
        >>> BatchReport(results=[{"status": "skipped"}]).ok
        True
        """
        return self.counts()["failed"] == 0


def _clean_partials(out: Path) -> None:
    """Temporary files of a batch that was killed (hidden ``.name.tmp-*``): never outputs; removed."""
    for tmp in out.rglob(".*.tmp-*"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)


def batch(inputs, template: str | os.PathLike | None = None, out: str | os.PathLike = "lvox-batch", *,
          workers: int | None = None, scheduler: str | None = None, turntable: int | None = None,
          fps: int = 24, video: bool = True, exposure: float = 0.0, memory_limit: str | int | None = None,
          progress: bool = True, log=print) -> BatchReport:
    """Renders every scan of ``inputs`` with the scene ``template`` into the folder ``out``.

    ``workers``: a LocalCluster of that many worker processes (default: 2 where Dask is installed and
    the machine has more than one core, else here, one after another; 0 forces here); ``scheduler``:
    an existing Dask cluster's address. ``turntable``: N frames around each scan (one point cloud for
    all of them) and an MP4 next to them. Returns a :class:`BatchReport`; failures are also written to
    ``out/failures.json``.

    Examples
    --------
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> batch(["/no/such/scan"], out=d)  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    lvox.errors.LoadError: /no/such/scan: no such scan, folder or manifest
    """
    from lvox.atomic import write_text

    items = expand_inputs(inputs)
    tmpl = read_template(template)
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    _clean_partials(out)
    specs = []
    for item in items:
        scene, frame = scene_for(tmpl, item.scan, item.overrides)
        specs.append({"name": item.name, "scan": str(item.scan), "scene": scene, "template": template_path(tmpl),
                      "slot": scan_slot(tmpl), "frame": frame, "out": str(out), "frames": turntable, "fps": fps,
                      "video": video, "exposure": exposure})
    if workers is None and scheduler is None:
        workers = 2 if (os.cpu_count() or 1) > 1 and _have_dask() else 0
    if scheduler or workers:
        results = run_on_dask(specs, workers=workers, scheduler=scheduler, memory_limit=memory_limit,
                              progress=progress, log=log)
    else:
        results = run_serial(specs, progress=progress)
    # Again at the end: a worker of a killed earlier run may still have been finishing a write when
    # this one started (its partial file is never an output).
    _clean_partials(out)
    report = BatchReport(results=results)
    failures = [r for r in results if r["status"] == "failed"]
    failures_path = out / "failures.json"
    if failures:
        write_text(failures_path, json.dumps({"failures": failures}, indent=1) + "\n")
    elif failures_path.exists():
        failures_path.unlink()  # a rerun that finished everything: nothing failed any more
    counts = report.counts()
    log(f"batch: {counts['done']} rendered, {counts['skipped']} already complete, {counts['failed']} failed"
        + (f" (see {failures_path})" if failures else "") + f"; outputs in {out}")
    return report


def _have_dask() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True
