"""Where a batch's items run: one after another in this process, or as Dask tasks on a
``LocalCluster`` of worker processes (one render at a time per worker, with the cores shared among
workers as render threads) or on an existing cluster given by its scheduler address."""

from __future__ import annotations

import os
import sys
import uuid

from lvox.errors import LvoxError

#: What installs the Dask executor.
DASK_HINT = "pip install 'dask[distributed]' (or pip install 'lvox[batch]')"


def threads_per_render(workers: int, cores: int | None = None) -> int:
    """Render threads per worker so that workers x threads = cores (at least one).

    Examples
    --------
    >>> threads_per_render(2, 16), threads_per_render(4, 2)
    (8, 1)
    """
    cores = cores or os.cpu_count() or 1
    return max(1, cores // max(1, workers))


def run_serial(specs: list[dict], progress: bool = True) -> list[dict]:
    """Runs the items here, one after another, with a progress bar on a terminal.

    Examples
    --------
    >>> run_serial([{"name": "x", "scan": "/no/such", "scene": {}, "out": "/tmp"}], progress=False)[0]["status"]
    'failed'
    """
    from lvox.batch.run_item import render_item
    from lvox.progress import progress_bar

    results = []
    with progress_bar(total=len(specs), label="batch", unit="scan", enabled=progress) as bar:
        for spec in specs:
            results.append(render_item(spec))
            bar.update(1)
    return results


def run_on_dask(specs: list[dict], *, workers: int | None = None, scheduler: str | None = None,
                memory_limit: str | int | None = None, progress: bool = True, log=print) -> list[dict]:
    """Runs each item as one Dask task: on a new ``LocalCluster`` of ``workers`` processes, or on the
    cluster at ``scheduler``; a worker that dies has its task run again elsewhere (outputs are atomic,
    so nothing is left half-written or written twice). Prints the dashboard's address.

    Examples
    --------
    >>> run_on_dask.__name__  # see tests/batch for a real LocalCluster
    'run_on_dask'
    """
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise LvoxError(f"running a batch on Dask needs the distributed package ({DASK_HINT})") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
        n = max(1, len(client.scheduler_info().get("workers", {})))
    else:
        n = workers or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               memory_limit=memory_limit if memory_limit is not None else "auto",
                               dashboard_address=":0", silence_logs=40)
        client = Client(cluster)
    try:
        log(f"dask: {n} worker(s); dashboard {client.dashboard_link}")
        from lvox.batch.run_item import render_item

        futures = []
        for spec in specs:
            # A local cluster shares this machine's cores; a cluster's workers render with their own.
            threads = None if scheduler else threads_per_render(n)
            spec = {**spec, "threads": spec.get("threads") or threads}
            futures.append(client.submit(render_item, spec, key=f"lvox-{spec['name']}-{uuid.uuid4().hex[:8]}",
                                         pure=False, retries=2))
        by_key = {f.key: spec for f, spec in zip(futures, specs)}
        if progress and sys.stderr.isatty():
            from distributed.diagnostics.progressbar import progress as dask_progress

            dask_progress(futures)
        results = []
        for future in as_completed(futures):
            spec = by_key[future.key]
            try:
                results.append(future.result())
            except Exception as e:  # noqa: BLE001 - a worker lost for good (KilledWorker), a scheduler gone
                results.append({"name": spec["name"], "scan": str(spec["scan"]), "status": "failed",
                                "error": f"the task was lost: {type(e).__name__}: {e}"})
        order = {spec["name"]: i for i, spec in enumerate(specs)}
        return sorted(results, key=lambda r: order[r["name"]])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
