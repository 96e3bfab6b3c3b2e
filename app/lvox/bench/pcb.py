"""``lvox bench pcb``: point-based color bleeding (``pcb``, ``pcbex``) against the ``mc`` reference
on the thesis' Table 5.1 scene (the bunny CT in the atrium): error against a converged ``mc`` image
of the same depth, time, point-cloud size, and the time ``mc`` needs to reach the same error."""

from __future__ import annotations

import json
import os
import platform
import resource
from pathlib import Path

import numpy as np

import lvox
from lvox.bench import scenes
from lvox.bench.metrics import flip, relative_mse, time_to_error
from lvox.io.atomic import write_text
from lvox.io.image import write_image
from lvox.render import PCB_MATCHING_DEPTH


def _integrator_seconds(r) -> float:
    """Time of everything the integrator did (point cloud and pixels), not loading the scene."""
    return sum(v for k, v in r.stats["phase_seconds"].items() if k not in ("load", "build"))


THESIS_SETTINGS = {"spp": 1, "gather_spacing": 1, "volume_gather_samples": 16, "step_size": 1.0,
                   "lvoxel_adaptive": False, "cluster_cut": 0.0}


def lvoxel_scaling(width: int = 64, height: int = 48) -> list[dict]:
    """Lvoxel count and bytes against the occupied voxels of the bunny at 64^3, 128^3 and 256^3 (the
    point cloud of the atrium scene built at each downsampling of the CT).

    Examples
    --------
    >>> rows = lvoxel_scaling(16, 12)
    >>> [r["downsample"] for r in rows]
    [4, 2, 1]
    """
    from lvox import _core
    from lvox._assemble import assemble

    rows = []
    for downsample in (4, 2, 1):
        assembled = assemble(scenes.atrium_bunny(width, height, downsample=downsample))
        cloud = _core.PointCloud(assembled.core, "pcbex", {}, width, height, seed=1)
        st = cloud.stats
        rows.append({"downsample": downsample, "voxels": int(sum(v.hu.size for v in assembled.volumes)),
                     "occupied_voxels": int(st["occupied_voxels"]), "lvoxels": int(st["lvoxels"]),
                     "surfels": int(st["surfels"]), "bytes_lvoxels": int(st["bytes_lvoxels"]),
                     "bytes_point_cloud": int(st["bytes_point_cloud"]),
                     "lvoxel_share_of_bytes": st["bytes_lvoxels"] / st["bytes_point_cloud"]})
    return rows


def _reference(scene, spp: int, folder: Path) -> tuple[np.ndarray, dict]:
    """The cached long ``mc`` render at the PCB depth (see :func:`lvox.bench.matrix.reference`)."""
    from lvox.bench.matrix import reference

    return reference(scene, spp, PCB_MATCHING_DEPTH, folder)


def _measure(scene, integrator: str, reference: np.ndarray, folder: Path, tag: str, **settings) -> dict:
    r = lvox.render(scene, integrator, seed=7, **settings)
    mean, share, error_map = flip(r.image, reference)
    write_image(folder / f"{tag}.png", r.image)
    write_image(folder / f"{tag}-flip.png", np.repeat(error_map[..., None], 3, axis=2), exposure=0.0)
    row = {"integrator": integrator, "settings": settings, "seconds": _integrator_seconds(r),
           "phase_seconds": r.stats["phase_seconds"], "flip": mean, "flip_share": share,
           "relmse": relative_mse(r.image, reference), "image": f"{tag}.png",
           "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}
    if "point_cloud" in r.stats:
        row["point_cloud"] = r.stats["point_cloud"]
        row["cloud_rays"] = r.stats["cloud_rays"]
        row["cluster_share"] = r.stats["cluster_share"]
    return row


def _chart(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for name, rows in results["ladders"].items():
        t = [r["seconds"] for r in rows]
        for ax, metric in zip(axes, ("flip", "relmse")):
            ax.loglog(t, [r[metric] for r in rows], "o-", label=name)
    for ax, metric in zip(axes, ("mean FLIP (LDR)", "relative MSE")):
        ax.set_xlabel("seconds (integrator, this machine)")
        ax.set_ylabel(metric)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    axes[1].axhline(results["reference"]["noise_relmse"], color="gray", ls="--", lw=1)
    fig.suptitle(f"{results['scene']}: error against mc (depth {PCB_MATCHING_DEPTH}, "
                 f"{results['reference']['spp']} spp) vs time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(out_dir: str | os.PathLike = "bench-pcb", *, width: int = 640, height: int = 480, quick: bool = False,
        reference_spp: int = 1024, downsample: int = 1) -> dict:
    """Runs the ladders and writes results.json, summary.txt, chart.png and the images to ``out_dir``.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     res = run(d, width=24, height=18, quick=True, reference_spp=16)
    >>> sorted(res["ladders"])
    ['mc', 'pcb', 'pcbex', 'pcbex-thesis']
    """
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    scene = scenes.atrium_bunny(width, height, downsample=downsample)
    reference, ref_info = _reference(scene, reference_spp, folder)
    write_image(folder / "reference.png", reference)
    mc_spps = [2, 8] if quick else [4, 16, 64, 256]
    gathers = [8, 16] if quick else [32, 64, 128, 256]
    ladders: dict[str, list] = {"mc": [], "pcb": [], "pcbex": []}
    for spp in mc_spps:
        ladders["mc"].append(_measure(scene, "mc", reference, folder, f"mc-{spp}spp", spp=spp,
                                      pass_spp=min(spp, 16), max_depth=PCB_MATCHING_DEPTH))
    for name in ("pcb", "pcbex"):
        for g in gathers:
            ladders[name].append(_measure(scene, name, reference, folder, f"{name}-{g}g", gather_samples=g))
    # The thesis' own settings: one camera ray per pixel, a gather at every pixel, a fixed lvoxel
    # grid, 16 sphere rays per march step, no far-field clusters.
    ladders["pcbex-thesis"] = [_measure(scene, "pcbex", reference, folder, "pcbex-thesis", **THESIS_SETTINGS,
                                        gather_samples=gathers[-2])]
    results = {"scene": "atrium_bunny", "width": width, "height": height, "downsample": downsample,
               "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} CPUs",
               "reference": ref_info, "ladders": ladders}
    # Time mc needs to reach each pcbex rung's error (interpolated on its ladder), over pcbex's time.
    speedups = []
    mc_t = [r["seconds"] for r in ladders["mc"]]
    for row in ladders["pcbex"]:
        entry = {"gather_samples": row["settings"]["gather_samples"], "pcbex_seconds": row["seconds"]}
        for metric in ("flip", "relmse"):
            t_mc = time_to_error(mc_t, [r[metric] for r in ladders["mc"]], row[metric])
            entry[f"mc_seconds_{metric}"] = t_mc
            entry[f"speedup_{metric}"] = t_mc / row["seconds"]
        speedups.append(entry)
    results["speedup"] = speedups
    results["lvoxel_scaling"] = lvoxel_scaling(width, height) if not quick else []
    write_text(folder / "results.json", json.dumps(results, indent=1))
    write_text(folder / "summary.txt", summary(results) + "\n")
    _chart(results, folder / "chart.png")
    return results


def summary(results: dict) -> str:
    """The results as a table: one line per rung, then the speed-ups at equal error.

    Examples
    --------
    >>> summary({"scene": "s", "width": 2, "height": 2, "machine": "m", "ladders": {},
    ...          "reference": {"spp": 4, "noise_relmse": 0.1, "halves_flip": 0.2, "seconds": 1.0}, "speedup": []}
    ...         ).splitlines()[0]
    's 2x2 on m; reference mc 4 spp (1.0 s), its relMSE noise 0.1, FLIP between its halves 0.2'
    """
    ref = results["reference"]
    lines = [f"{results['scene']} {results['width']}x{results['height']} on {results['machine']}; reference mc "
             f"{ref['spp']} spp ({ref['seconds']:.1f} s), its relMSE noise {ref['noise_relmse']:.3g}, "
             f"FLIP between its halves {ref['halves_flip']:.3g}",
             f"{'method':8} {'setting':>18} {'seconds':>9} {'FLIP':>7} {'>0.1':>6} {'relMSE':>8} {'points':>16}"]
    for name, rows in results["ladders"].items():
        for r in rows:
            setting = ", ".join(f"{k}={v}" for k, v in r["settings"].items() if k in ("spp", "gather_samples"))
            pc = r.get("point_cloud")
            points = f"{pc['surfels']}s+{pc['lvoxels']}lv" if pc else ""
            lines.append(f"{name:8} {setting:>18} {r['seconds']:9.2f} {r['flip']:7.4f} {100 * r['flip_share']:5.1f}%"
                         f" {r['relmse']:8.4f} {points:>16}")
    for row in results.get("lvoxel_scaling", []):
        lines.append(f"bunny /{row['downsample']}: {row['occupied_voxels']:,} occupied of {row['voxels']:,} voxels -> "
                     f"{row['lvoxels']:,} lvoxels ({100 * row['lvoxel_share_of_bytes']:.1f}% of the point cloud's "
                     f"{row['bytes_point_cloud'] / 2**20:.1f} MiB)")
    for s in results["speedup"]:
        lines.append(f"pcbex {s['gather_samples']} gathers: {s['pcbex_seconds']:.2f} s; mc needs "
                     f"{s['mc_seconds_flip']:.1f} s for its FLIP ({s['speedup_flip']:.2f}x) and "
                     f"{s['mc_seconds_relmse']:.1f} s for its relMSE ({s['speedup_relmse']:.2f}x)")
    return "\n".join(lines)
