"""``lvox bench --preset NAME``: a matrix of scenes x integrators x quality ladders, each run measured
against a converged ``mc`` reference of the same scene and depth, written into one folder: every run
as JSON (and all of them as CSV), the images and their FLIP maps, charts, and one HTML report.

Completed runs are kept under ``runs/``: an interrupted matrix resumes where it stopped. References
are cached under ``references/``, keyed by a hash of the scene and their settings."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import resource
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

import lvox
from lvox.bench.metrics import flip, hdr_flip, relative_mse, time_to_error
from lvox.bench.provenance import scene_data
from lvox.atomic import write_text
from lvox.io.image import write_image
from lvox.integrators import point_cloud_integrators
from lvox.render import PCB_MATCHING_DEPTH


@dataclass
class BenchScene:
    """One scene of a preset: how to build it, its reference, and the runs to measure on it.

    Examples
    --------
    >>> from lvox.bench import scenes
    >>> bs = BenchScene("demo", lambda: scenes.demo(8, 6), [("mc", "mc", {"spp": 4})])
    >>> bs.reference_spp, bs.depth
    (1024, 2)
    """

    name: str
    build: Callable[[], "lvox.Scene"]
    runs: list[tuple[str, str, dict]]  # (label, integrator, settings); the label names the ladder
    reference_spp: int = 1024
    depth: int = PCB_MATCHING_DEPTH
    note: str = ""
    frames: int = 0  # > 0: a camera dolly of this many frames, scored by temporal std (flicker)
    dolly: Callable[[int], "lvox.Scene"] | None = None


@dataclass
class Preset:
    """A named list of bench scenes (see :mod:`lvox.bench.presets`).

    Examples
    --------
    >>> Preset("empty", []).scenes
    []
    """

    name: str
    scenes: list[BenchScene]
    description: str = ""
    extra: dict = field(default_factory=dict)


def _key(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _integrator_seconds(phase_seconds: dict) -> float:
    """Time of what the integrator did (point cloud and pixels), not of loading the scene."""
    return sum(v for k, v in phase_seconds.items() if k not in ("load", "build"))


def reference(scene, spp: int, depth: int, folder: Path) -> tuple[np.ndarray, dict]:
    """A long ``mc`` render (the mean of two independent halves, whose difference gives its own
    noise level), cached in ``folder`` under a hash of the scene, spp and depth.

    Examples
    --------
    >>> import tempfile
    >>> from lvox.bench import scenes
    >>> with tempfile.TemporaryDirectory() as d:
    ...     img, info = reference(scenes.demo(8, 6), 4, 2, Path(d))
    >>> img.shape, info["spp"]
    ((6, 8, 3), 4)
    """
    folder.mkdir(parents=True, exist_ok=True)
    key = _key([scene.to_dict(), spp, depth])
    cache = folder / f"reference-{key}.npz"
    if cache.is_file():
        data = np.load(cache)
        return data["image"], json.loads(str(data["info"]))
    halves, seconds, alpha = [], 0.0, None
    for seed in (1001, 2002):
        r = lvox.render(scene, "mc", seed=seed, spp=max(1, spp // 2), pass_spp=min(16, max(1, spp // 2)),
                        max_depth=depth)
        halves.append(r.image)
        alpha = r.aovs["alpha"]
        seconds += _integrator_seconds(r.stats["phase_seconds"])
    image = 0.5 * (halves[0] + halves[1])
    half_flip, _, _ = flip(halves[0], halves[1])
    info = {"spp": spp, "depth": depth, "seconds": seconds, "key": key,
            "noise_relmse": relative_mse(halves[0], halves[1]) / 4.0, "halves_flip": half_flip,
            "visible_pixels": int((alpha > 0).sum())}
    tmp = cache.with_name(cache.stem + ".tmp.npz")
    np.savez(tmp, image=image, info=json.dumps(info))
    os.replace(tmp, cache)
    return image, info


class Unavailable(Exception):
    """A run that cannot happen here (e.g. Mitsuba is not installed, or cannot express the scene).

    Examples
    --------
    >>> str(Unavailable("Mitsuba 3 is not installed"))
    'Mitsuba 3 is not installed'
    """


def _render(scene, integrator: str, settings: dict) -> tuple[np.ndarray, dict]:
    """The image and stats of one run. ``mitsuba`` is Mitsuba 3's volpath (see
    :mod:`lvox.bench.mitsuba_peer`), timed whole: scene translation, JIT and render."""
    if integrator != "mitsuba":
        from lvox import _core
        from lvox.errors import MissingPackageError

        _core.clear_point_cloud_cache()  # every run timed here builds its own point cloud
        try:
            r = lvox.render(scene, integrator, seed=7, **settings)
        except MissingPackageError as e:  # e.g. a +oidn line without pyoidn
            raise Unavailable(str(e)) from None
        return r.image, r.stats
    try:
        from lvox.bench.mitsuba_peer import render_mitsuba
        import mitsuba  # noqa: F401
    except ImportError:
        raise Unavailable("Mitsuba 3 is not installed (pip install mitsuba)") from None
    from lvox.bench.mitsuba_variant import choose_cpu_variant
    from lvox.errors import SettingsError

    choice = choose_cpu_variant()  # a test render in a child process (cached), outside the timing
    if not choice.variant:
        raise Unavailable(f"no Mitsuba CPU variant renders here: {choice.why}")
    start = time.perf_counter()
    try:
        image = render_mitsuba(scene, spp=int(settings["spp"]), max_depth=int(settings["max_depth"]), seed=7,
                               variant=choice.variant)
    except SettingsError as e:
        raise Unavailable(f"Mitsuba cannot express this scene: {e}") from None
    seconds = time.perf_counter() - start
    return image, {"phase_seconds": {"render": seconds}, "mitsuba_variant": choice.variant,
                   "mitsuba_variant_why": choice.why}


def _measure(bs: BenchScene, scene, label: str, integrator: str, settings: dict, ref: np.ndarray,
             folder: Path, run_id: str) -> dict:
    raw, stats = _render(scene, integrator, settings)
    finite = bool(np.isfinite(raw).all())
    image = np.nan_to_num(raw, nan=0.0, posinf=0.0, neginf=0.0)
    mean, share, error_map = flip(image, ref)
    write_image(folder / "images" / f"{run_id}.png", image)
    write_image(folder / "images" / f"{run_id}-flip.png", np.repeat(error_map[..., None], 3, axis=2))
    row = {"scene": bs.name, "label": label, "integrator": integrator, "settings": settings,
           "seconds": _integrator_seconds(stats["phase_seconds"]),
           "phase_seconds": stats["phase_seconds"], "flip": mean, "flip_share": share,
           "hdr_flip": hdr_flip(image, ref), "relmse": relative_mse(image, ref), "finite": finite,
           "image": f"images/{run_id}.png", "flip_map": f"images/{run_id}-flip.png",
           "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
           "voxels": stats.get("voxels", 0), "bytes": stats.get("bytes", {})}
    if "mitsuba_variant" in stats:
        row["mitsuba_variant"], row["mitsuba_variant_why"] = stats["mitsuba_variant"], stats["mitsuba_variant_why"]
    if "point_cloud" in stats:
        row["point_cloud"] = stats["point_cloud"]
        row["cloud_rays"] = stats["cloud_rays"]
        row["cluster_share"] = stats["cluster_share"]
    return row


def _flicker(bs: BenchScene, label: str, integrator: str, settings: dict) -> dict:
    """Per-pixel temporal standard deviation over a slow dolly (the true image barely changes)."""
    frames, seconds = [], 0.0
    for k in range(bs.frames):
        r = lvox.render(bs.dolly(k), integrator, seed=7, **settings)
        frames.append(np.minimum(r.image, 1.0))
        seconds += _integrator_seconds(r.stats["phase_seconds"])
    stack = np.stack(frames)
    return {"scene": bs.name, "label": label, "integrator": integrator, "settings": settings,
            "frames": bs.frames, "seconds": seconds, "temporal_std": float(stack.std(axis=0).mean()),
            "finite": bool(np.isfinite(stack).all())}


class _Progress:
    def __init__(self, total: int, stream=None):
        self.total, self.done, self.start = total, 0, time.monotonic()
        self.stream = stream or sys.stderr  # looked up now, so that redirections since import apply

    def step(self, what: str, skipped: bool = False) -> None:
        self.done += 1
        width = 30
        filled = int(width * self.done / max(1, self.total))
        bar = "#" * filled + "-" * (width - filled)
        tail = "kept from an earlier run" if skipped else f"{time.monotonic() - self.start:.0f} s"
        print(f"\r[{bar}] {self.done}/{self.total} {what[:60]:60} {tail}", end="", file=self.stream, flush=True)
        if self.done == self.total:
            print(file=self.stream)


def run_preset(preset: Preset, out_dir: str | os.PathLike, *, progress: bool = True) -> dict:
    """Runs every scene and run of ``preset`` into ``out_dir`` (resuming), then writes results.json,
    results.csv, the charts and report.html. Returns the results.

    Examples
    --------
    >>> import tempfile
    >>> from lvox.bench.presets import preset
    >>> with tempfile.TemporaryDirectory() as d:
    ...     res = run_preset(preset("smoke", width=16, height=12), d, progress=False)
    >>> sorted({r["integrator"] for r in res["runs"]} - {"mitsuba"})  # mitsuba where installed
    ['mc', 'pcb', 'pcbex']
    """
    folder = Path(out_dir)
    (folder / "runs").mkdir(parents=True, exist_ok=True)
    (folder / "images").mkdir(exist_ok=True)
    total = sum(len(bs.runs) for bs in preset.scenes)
    bar = _Progress(total) if progress else None
    runs, references, flicker, skipped = [], {}, [], []
    for bs in preset.scenes:
        scene = bs.build()
        data = scene_data(scene)  # what this scene really renders, recorded in every row
        if bs.frames:
            for label, integrator, settings in bs.runs:
                run_id = _key([bs.name, label, integrator, settings, bs.frames, "flicker"])
                path = folder / "runs" / f"{run_id}.json"
                kept = path.is_file()
                row = json.loads(path.read_text()) if kept else {**_flicker(bs, label, integrator, settings),
                                                                   "data": data}
                if not kept:
                    write_text(path, json.dumps(row))
                flicker.append(row)
                if bar:
                    bar.step(f"{bs.name} {label}", kept)
            continue
        ref, info = reference(scene, bs.reference_spp, bs.depth, folder / "references")
        write_image(folder / "images" / f"{bs.name}-reference.png", ref)
        info["note"], info["data"] = bs.note, data
        references[bs.name] = info
        for label, integrator, settings in bs.runs:
            run_id = _key([info["key"], label, integrator, settings])
            path = folder / "runs" / f"{run_id}.json"
            kept = path.is_file()
            if kept:
                row = json.loads(path.read_text())
            else:
                try:
                    row = {**_measure(bs, scene, label, integrator, settings, ref, folder, run_id), "data": data}
                except Unavailable as e:
                    skipped.append({"scene": bs.name, "label": label, "settings": settings, "why": str(e)})
                    if bar:
                        bar.step(f"{bs.name} {label}: skipped")
                    continue
                write_text(path, json.dumps(row))
            runs.append(row)
            if bar:
                bar.step(f"{bs.name} {label} {integrator} {settings}", kept)
    results = {"preset": preset.name, "description": preset.description, "machine": _machine(),
               "references": references, "runs": runs, "flicker": flicker, "skipped": skipped,
               "equal_error": equal_error(runs), **preset.extra}
    from lvox.bench import report

    if "thesis_numbers" in results:
        results["thesis_table_markdown"], results["thesis_table_html"] = report.thesis_table(results)
        write_text(folder / "thesis-table.md", results["thesis_table_markdown"] + "\n")
    write_text(folder / "results.json", json.dumps(results, indent=1))
    write_text(folder / "results.csv", _csv(runs))
    report.write(results, folder)
    return results


def _machine() -> str:
    import platform

    return f"{platform.node()} {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"


#: The peer ladders every pcb/pcbex rung is timed against, by label, and the key suffix of their ratios.
PEERS = (("mc", ""), ("mc+oidn", "_vs_oidn"))


def equal_error(runs: list[dict]) -> list[dict]:
    """For each scene and each rung of the pcb/pcbex ladders (denoised ones included): the time ``mc``
    needs for the same error (interpolated on its ladder, log-log) over the rung's time, and the same
    against ``mc+oidn`` (keys ``..._vs_oidn``) where that ladder ran.

    Examples
    --------
    >>> rows = [{"scene": "s", "label": "mc", "integrator": "mc", "seconds": t, "flip": e, "relmse": e}
    ...         for t, e in [(1, 0.4), (4, 0.1)]]
    >>> rows.append({"scene": "s", "label": "pcbex", "integrator": "pcbex", "seconds": 0.5, "flip": 0.2,
    ...              "relmse": 0.2, "settings": {}})
    >>> round(equal_error(rows)[0]["speedup_flip"], 2)
    4.0
    """
    out = []
    for scene in sorted({r["scene"] for r in runs}):
        peers = {label: sorted((r for r in runs if r["scene"] == scene and r["label"] == label),
                               key=lambda r: r["seconds"]) for label, _ in PEERS}
        if len(peers["mc"]) < 2:
            continue
        for r in runs:
            if r["scene"] != scene or r["integrator"] not in point_cloud_integrators():
                continue
            entry = {"scene": scene, "label": r["label"], "integrator": r["integrator"],
                     "settings": r.get("settings", {}), "seconds": r["seconds"]}
            for label, suffix in PEERS:
                ladder = peers[label]
                if len(ladder) < 2:
                    continue
                for metric in ("flip", "relmse"):
                    errors = [m[metric] for m in ladder]
                    key = label.replace("+", "_") + "_seconds_" + metric
                    if min(errors) <= 0.0 or r[metric] <= 0.0:  # exact (e.g. an image that must be black)
                        entry[key] = entry[f"speedup{suffix}_{metric}"] = float("nan")
                        continue
                    t_peer = time_to_error([m["seconds"] for m in ladder], errors, r[metric])
                    entry[key] = t_peer
                    entry[f"speedup{suffix}_{metric}"] = t_peer / r["seconds"] if r["seconds"] > 0 else float("nan")
            out.append(entry)
    return out


def _csv(runs: list[dict]) -> str:
    buf = io.StringIO()
    cols = ["scene", "label", "integrator", "settings", "seconds", "flip", "flip_share", "hdr_flip", "relmse", "finite",
            "peak_rss_bytes", "surfels", "lvoxels", "bytes_point_cloud", "bytes_lvoxels", "phase_seconds"]
    w = csv.writer(buf)
    w.writerow(cols)
    for r in runs:
        pc = r.get("point_cloud", {})
        w.writerow([r["scene"], r["label"], r["integrator"], json.dumps(r["settings"]), f"{r['seconds']:.4f}",
                    f"{r['flip']:.5f}", f"{r['flip_share']:.5f}", f"{r.get('hdr_flip', float('nan')):.5f}",
                    f"{r['relmse']:.6f}", r["finite"],
                    r["peak_rss_bytes"], pc.get("surfels", ""), pc.get("lvoxels", ""),
                    pc.get("bytes_point_cloud", ""), pc.get("bytes_lvoxels", ""), json.dumps(r["phase_seconds"])])
    return buf.getvalue()
