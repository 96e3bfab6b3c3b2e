"""``lvox bench mc``: speed of the Monte Carlo reference, its thread scaling, and its time to a
given error against Mitsuba 3 on the shared scene, all in one run on one machine."""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import lvox
from lvox.bench import scenes
from lvox.bench.metrics import relative_mse, time_to_error
from lvox.bench.provenance import scene_data
from lvox.bench.timing import median_seconds
from lvox.atomic import write_text


def _median_render(scene, repeats: int, **kwargs) -> tuple[float, dict]:
    seconds, r = median_seconds(lambda k: lvox.render(scene, "mc", seed=k, **kwargs), repeats,
                                excluded=lambda r: r.stats["phase_seconds"]["load"] + r.stats["phase_seconds"]["build"])
    return seconds, r.stats


def throughput(scene, *, spp: int, max_depth: int, threads: int, repeats: int) -> dict:
    """Median render time and samples/s, paths/s and rays/s of ``mc`` on one scene.

    Examples
    --------
    >>> t = throughput(scenes.demo(16, 12), spp=2, max_depth=2, threads=1, repeats=1)
    >>> sorted(t)[:3]
    ['max_depth', 'paths_per_second', 'pixels']
    """
    seconds, st = _median_render(scene, repeats, spp=spp, max_depth=max_depth, threads=threads)
    rays = st["camera_rays"] + st["bounce_rays"] + st["shadow_rays"]
    w, h = scene.film.width, scene.film.height
    return {"seconds": seconds, "samples_per_second": w * h * spp / seconds,
            "paths_per_second": st["camera_rays"] / seconds, "rays_per_second": rays / seconds,
            "threads": threads, "spp": spp, "max_depth": max_depth, "pixels": w * h}


def thread_scaling(scene, *, spp: int, max_depth: int, repeats: int) -> dict:
    """Speed-up from 1 to 2 threads: the median over pairs of back-to-back runs (1 thread, then 2,
    same seed), so that the machine's slow drifts cancel within each pair.

    Examples
    --------
    >>> sorted(thread_scaling(scenes.demo(16, 12), spp=2, max_depth=1, repeats=1))
    ['one_thread_seconds', 'pairs', 'speedup', 'two_threads_seconds']
    """
    ones, twos = [], []
    for k in range(repeats):
        for threads, into in ((1, ones), (2, twos)):
            r = lvox.render(scene, "mc", seed=k, spp=spp, max_depth=max_depth, threads=threads)
            into.append(r.stats["phase_seconds"]["render"])
    ratios = [a / b for a, b in zip(ones, twos)]
    return {"speedup": statistics.median(ratios), "pairs": ratios, "one_thread_seconds": statistics.median(ones),
            "two_threads_seconds": statistics.median(twos)}


def _ladder(render_fn, reference, spps, repeats):
    rows = []
    for spp in spps:
        times, errors = [], []
        for k in range(repeats):
            start = time.perf_counter()
            image = render_fn(spp, 1000 + 17 * k + spp)
            times.append(time.perf_counter() - start)
            errors.append(relative_mse(image, reference))
        rows.append({"spp": spp, "seconds": statistics.median(times), "relmse": statistics.median(errors)})
    return rows


def versus_mitsuba(*, width: int, height: int, max_depth: int, spps, reference_spp: int, repeats: int) -> dict:
    """Time-to-error of lvox ``mc`` and Mitsuba 3 (best CPU variant) on the shared scene.

    The reference is the average of a long lvox run and a long Mitsuba run (both unbiased), so
    neither renderer is favoured. Times are render times with scenes already loaded (Mitsuba's
    JIT kernels warmed up by one render first).

    Examples
    --------
    >>> r = versus_mitsuba(width=64, height=48, max_depth=2, spps=[8, 32], reference_spp=256,
    ...                    repeats=1)  # doctest: +SKIP
    >>> r["variant"], r["width"], r["max_depth"]  # doctest: +SKIP
    ('llvm_ad_rgb', 64, 2)
    """
    import mitsuba as mi

    from lvox._assemble import assemble
    from lvox import _core
    from lvox.bench.mitsuba_peer import to_mitsuba_dict
    from lvox.bench.mitsuba_variant import choose_cpu_variant

    scene = scenes.mitsuba_shared(width, height)
    choice = choose_cpu_variant()
    if not choice.variant:
        return {"skipped": f"no Mitsuba CPU variant renders here: {choice.why}"}
    variant = choice.variant
    mi.set_variant(variant)
    core = assemble(scene).core

    def ours(spp, seed):
        return _core.render(core, "mc", {"spp": spp, "pass_spp": min(spp, 16), "max_depth": max_depth},
                            width, height, seed=seed)["image"]

    import tempfile

    with tempfile.TemporaryDirectory(prefix="lvox-bench-") as workdir:
        loaded = mi.load_dict(to_mitsuba_dict(scene, spp=16, max_depth=max_depth, workdir=workdir))

        def theirs(spp, seed):
            return np.array(mi.render(loaded, seed=seed, spp=spp), dtype=np.float32)[..., :3]

        theirs(16, 0)  # compile and cache the kernels
        reference = 0.5 * (ours(reference_spp, 1) + theirs(reference_spp, 2))
        a = _ladder(ours, reference, spps, repeats)
        b = _ladder(theirs, reference, spps, repeats)
    targets = sorted({row["relmse"] for row in a[1:-1]} | {row["relmse"] for row in b[1:-1]})
    # Common error levels: the geometric middle of the ladders' range.
    lo = max(min(r["relmse"] for r in a), min(r["relmse"] for r in b))
    hi = min(max(r["relmse"] for r in a), max(r["relmse"] for r in b))
    levels = [float(x) for x in np.geomspace(hi, lo, 3)] if hi > lo else targets[:3]
    ratios = []
    for level in levels:
        t_ours = time_to_error([r["seconds"] for r in a], [r["relmse"] for r in a], level)
        t_theirs = time_to_error([r["seconds"] for r in b], [r["relmse"] for r in b], level)
        ratios.append({"relmse": level, "lvox_seconds": t_ours, "mitsuba_seconds": t_theirs,
                       "mitsuba_over_lvox": t_theirs / t_ours})
    return {"variant": variant, "variant_why": choice.why, "width": width, "height": height, "max_depth": max_depth,
            "reference_spp": reference_spp, "lvox": a, "mitsuba": b, "time_to_error": ratios}


def run(out_dir: str | os.PathLike = "bench-mc", *, quick: bool = False, repeats: int = 3,
        stand_in: bool = False) -> dict:
    """Runs the whole benchmark, prints a summary and writes ``results.json`` into ``out_dir``.

    The head CT comes from the shared data; where it is missing this stops with a
    :class:`~lvox.errors.MissingDataError`, unless ``stand_in`` asks for a synthetic head instead
    (``results["ct_head"]["data"]`` says which ran).

    Examples
    --------
    >>> results = run("bench-mc", quick=True, repeats=1)  # doctest: +SKIP
    >>> "ct_head" in results  # doctest: +SKIP
    True
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    size = (80, 60) if quick else (320, 240)
    spp = 8 if quick else 32
    results: dict = {"machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                                 "processor": platform.processor()}, "quick": quick, "repeats": repeats}
    demo = scenes.demo(*size)
    head = scenes.ct_head(*(s * 3 // 4 for s in size), stand_in=stand_in)
    results["demo"] = {
        "max_depth_2": throughput(demo, spp=spp, max_depth=2, threads=0, repeats=repeats),
        "max_depth_unlimited": throughput(demo, spp=spp, max_depth=-1, threads=0, repeats=repeats),
    }
    results["ct_head"] = throughput(head, spp=spp, max_depth=-1, threads=0, repeats=repeats)
    results["ct_head"]["data"] = scene_data(head)
    results["thread_scaling"] = thread_scaling(demo, spp=spp, max_depth=-1, repeats=repeats)
    try:
        results["versus_mitsuba"] = versus_mitsuba(
            width=48 if quick else 96, height=36 if quick else 72, max_depth=2,
            spps=[8, 16, 32, 64] if quick else [16, 32, 64, 128, 256], reference_spp=1024 if quick else 8192,
            repeats=repeats)
    except ImportError as e:
        results["versus_mitsuba"] = {"skipped": f"Mitsuba 3 is not installed ({e}); pip install mitsuba"}
    write_text(out / "results.json", json.dumps(results, indent=2) + "\n")
    print(summary(results))
    return results


def summary(results: dict) -> str:
    """Human-readable lines of a results dict.

    Examples
    --------
    >>> print(summary({"thread_scaling": {"speedup": 1.9}}))
    thread scaling 1 -> 2 threads: 1.90x
    """
    lines = []
    for key in ("demo", "ct_head"):
        if key in results:
            rows = results[key] if "seconds" not in results[key] else {"": results[key]}
            for name, r in rows.items():
                lines.append(f"{key} {name}: {r['seconds']:.3f} s for {r['spp']} spp, "
                             f"{r['samples_per_second']:,.0f} samples/s, {r['paths_per_second']:,.0f} paths/s, "
                             f"{r['rays_per_second']:,.0f} rays/s")
    if "thread_scaling" in results:
        lines.append(f"thread scaling 1 -> 2 threads: {results['thread_scaling']['speedup']:.2f}x")
    vm = results.get("versus_mitsuba", {})
    if "skipped" in vm:
        lines.append(f"versus Mitsuba: skipped ({vm['skipped']})")
    if vm.get("variant"):
        lines.append(f"Mitsuba variant {vm['variant']}: {vm.get('variant_why', '')}")
    for row in vm.get("time_to_error", []):
        lines.append(f"time to relMSE {row['relmse']:.2e}: lvox {row['lvox_seconds']:.3f} s, "
                     f"Mitsuba {vm['variant']} {row['mitsuba_seconds']:.3f} s -> Mitsuba/lvox = "
                     f"{row['mitsuba_over_lvox']:.2f}")
    return "\n".join(lines)
