"""Charts (matplotlib) and the self-contained HTML report of a bench matrix (no network resources:
images are files beside it)."""

from __future__ import annotations

import html
import json
from pathlib import Path

from lvox.io.atomic import write_text

COLORS = {"mc": "tab:blue", "pcb": "tab:orange", "pcbex": "tab:green", "direct": "tab:gray"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def error_chart(results: dict, scene: str, path: Path) -> None:
    """Error against time on log-log axes, one line per ladder (the Pareto view).

    Examples
    --------
    >>> import tempfile
    >>> res = {"references": {"s": {"noise_relmse": 1e-3, "spp": 8}}, "runs": [
    ...     {"scene": "s", "label": "mc", "integrator": "mc", "seconds": t, "flip": e, "relmse": e}
    ...     for t, e in [(1, .4), (4, .1)]]}
    >>> with tempfile.TemporaryDirectory() as d:
    ...     error_chart(res, "s", Path(d) / "c.png"); (Path(d) / "c.png").is_file()
    True
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    rows = [r for r in results["runs"] if r["scene"] == scene]
    for label in dict.fromkeys(r["label"] for r in rows):
        sel = sorted((r for r in rows if r["label"] == label), key=lambda r: r["seconds"])
        color = COLORS.get(sel[0]["integrator"])
        for ax, metric in zip(axes, ("flip", "relmse")):
            style = "o-" if len(sel) > 1 else "s"
            ax.loglog([r["seconds"] for r in sel], [max(r[metric], 1e-9) for r in sel], style, label=label,
                      color=color if label == sel[0]["integrator"] else None)
    ref = results["references"].get(scene, {})
    if "noise_relmse" in ref:
        axes[1].axhline(ref["noise_relmse"], color="gray", ls="--", lw=1, label="reference noise")
    for ax, name in zip(axes, ("mean FLIP (LDR)", "relative MSE")):
        ax.set_xlabel("seconds (integrator)")
        ax.set_ylabel(name)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{scene}: error against mc ({ref.get('spp', '?')} spp) vs time")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def cost_chart(results: dict, scene: str, path: Path) -> None:
    """Time per phase (stacked) and memory (peak RSS, point cloud) of each run of a scene.

    Examples
    --------
    >>> import tempfile
    >>> res = {"runs": [{"scene": "s", "label": "mc", "integrator": "mc", "settings": {"spp": 4},
    ...                  "phase_seconds": {"render": 1.0}, "peak_rss_bytes": 2**20}]}
    >>> with tempfile.TemporaryDirectory() as d:
    ...     cost_chart(res, "s", Path(d) / "c.png"); (Path(d) / "c.png").is_file()
    True
    """
    plt = _plt()
    rows = [r for r in results["runs"] if r["scene"] == scene]
    if not rows:
        return
    names = [f"{r['label']}\n{_short(r['settings'])}" for r in rows]
    phases = list(dict.fromkeys(k for r in rows for k in r["phase_seconds"] if k not in ("load", "build")))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    bottom = [0.0] * len(rows)
    for ph in phases:
        vals = [r["phase_seconds"].get(ph, 0.0) for r in rows]
        axes[0].bar(range(len(rows)), vals, bottom=bottom, label=ph)
        bottom = [b + v for b, v in zip(bottom, vals)]
    axes[0].set_ylabel("seconds")
    axes[0].legend(fontsize=7)
    mem = [r["peak_rss_bytes"] / 2**20 for r in rows]
    cloud = [r.get("point_cloud", {}).get("bytes_point_cloud", 0) / 2**20 for r in rows]
    x = range(len(rows))
    axes[1].bar([i - 0.2 for i in x], mem, width=0.4, label="peak RSS (process, so far)")
    axes[1].bar([i + 0.2 for i in x], cloud, width=0.4, label="point cloud")
    axes[1].set_ylabel("MiB")
    axes[1].legend(fontsize=7)
    for ax in axes:
        ax.set_xticks(list(x))
        ax.set_xticklabels(names, fontsize=6, rotation=60, ha="right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _short(settings: dict) -> str:
    keys = ("spp", "gather_samples", "surfel_radius", "lvoxel_size", "cluster_cut", "gather_spacing")
    return ", ".join(f"{k}={v}" for k, v in settings.items() if k in keys)


def write(results: dict, folder: Path) -> Path:
    """Charts for every scene and report.html in ``folder``; returns the report's path.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     write({"preset": "p", "machine": "m", "runs": [], "references": {}}, Path(d)).name
    'report.html'
    """
    scenes = list(dict.fromkeys(r["scene"] for r in results["runs"]))
    parts = [f"<h1>lvox bench: {html.escape(results['preset'])}</h1>",
             f"<p>{html.escape(results.get('description', ''))}</p>",
             f"<p>Machine: {html.escape(results['machine'])}. Times are of the integrator (point cloud and "
             "pixels), not of loading. FLIP is LDR on the sRGB image at exposure 0; &gt;0.1 is the share of "
             "pixels with FLIP above 0.1 (the analogue of the thesis' pdiff %).</p>"]
    for extra in ("thesis_table_html",):
        if extra in results:
            parts.append(results[extra])
    parts.append(summary_html(results))
    for scene in scenes:
        error_chart(results, scene, folder / f"chart-{scene}.png")
        cost_chart(results, scene, folder / f"cost-{scene}.png")
        ref = results["references"][scene]
        parts.append(f"<h2>{html.escape(scene)}</h2><p>{html.escape(ref.get('note', ''))} Reference: mc "
                     f"{ref['spp']} spp at depth {ref['depth']} ({ref['seconds']:.1f} s); its own noise: relMSE "
                     f"{ref['noise_relmse']:.2g}, FLIP between its halves {ref['halves_flip']:.3f}. Visible pixels: "
                     f"{ref.get('visible_pixels', '?')}.</p>")
        parts.append(f'<img src="chart-{scene}.png"><img src="cost-{scene}.png">')
        parts.append("<table border=1 cellspacing=0 cellpadding=3><tr><th>run</th><th>settings</th><th>s</th>"
                     "<th>FLIP</th><th>&gt;0.1</th><th>relMSE</th><th>finite</th><th>surfels</th><th>lvoxels</th>"
                     "<th>occupied voxels</th><th>cloud MiB</th><th>lvoxel MiB</th></tr>")
        for r in (r for r in results["runs"] if r["scene"] == scene):
            pc = r.get("point_cloud", {})
            parts.append(
                f"<tr><td>{html.escape(r['label'])}</td><td>{html.escape(json.dumps(r['settings']))}</td>"
                f"<td>{r['seconds']:.2f}</td><td>{r['flip']:.4f}</td><td>{100 * r['flip_share']:.1f}%</td>"
                f"<td>{r['relmse']:.4g}</td><td>{'yes' if r['finite'] else '<b>NO</b>'}</td>"
                f"<td>{pc.get('surfels', '')}</td><td>{pc.get('lvoxels', '')}</td><td>{pc.get('occupied_voxels', '')}</td>"
                f"<td>{pc.get('bytes_point_cloud', 0) / 2**20:.1f}</td><td>{pc.get('bytes_lvoxels', 0) / 2**20:.2f}</td></tr>")
        parts.append("</table>")
        eq = [e for e in results.get("equal_error", []) if e["scene"] == scene]
        if eq:
            parts.append("<p>Time mc needs for the same error, over the method's time:</p><ul>")
            for e in eq:
                parts.append(f"<li>{html.escape(e['label'])} {html.escape(_short(e['settings']))}: "
                             f"{e['seconds']:.2f} s; FLIP {e['speedup_flip']:.2f}x, relMSE {e['speedup_relmse']:.2f}x</li>")
            parts.append("</ul>")
        parts.append(f'<div><figure style="display:inline-block"><img src="images/{scene}-reference.png">'
                     f"<figcaption>reference</figcaption></figure>")
        for r in (r for r in results["runs"] if r["scene"] == scene):
            cap = html.escape(f"{r['label']} {_short(r['settings'])}: FLIP {r['flip']:.3f}")
            parts.append(f'<figure style="display:inline-block"><img src="{r["image"]}"><img src="{r["flip_map"]}">'
                         f"<figcaption>{cap}</figcaption></figure>")
        parts.append("</div>")
    if results.get("flicker"):
        parts.append("<h2>Flicker along a camera dolly</h2><table border=1 cellspacing=0 cellpadding=3>"
                     "<tr><th>scene</th><th>run</th><th>frames</th><th>mean temporal std</th><th>s</th></tr>")
        for f in results["flicker"]:
            parts.append(f"<tr><td>{html.escape(f['scene'])}</td><td>{html.escape(f['label'])}</td>"
                         f"<td>{f['frames']}</td><td>{f['temporal_std']:.4f}</td><td>{f['seconds']:.1f}</td></tr>")
        parts.append("</table>")
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>lvox bench</title><style>"
            "body{font-family:sans-serif;max-width:1400px} img{max-width:640px} figure{margin:4px}"
            "</style></head><body>" + "\n".join(parts) + "</body></html>")
    path = folder / "report.html"
    write_text(path, page)
    return path


def thesis_table(results: dict) -> tuple[str, str]:
    """The thesis' Tables 5.1/5.2 layout from a ``thesis`` preset run: per volume and size, the rows
    Monte Carlo (mc at its largest spp), traditional PCB (pcb) and extended PCB (pcbex), with time,
    image delta (share of pixels with FLIP > 0.1), point-cloud memory, the thesis' own numbers beside,
    and the time mc needs for pcbex's error. Returns (markdown, html).

    Examples
    --------
    >>> md, _ = thesis_table({"runs": [], "equal_error": [], "thesis_numbers": {}})
    >>> md.splitlines()[0].startswith("| scene")
    True
    """
    thesis = results.get("thesis_numbers", {})
    head = ("| scene | method | time (s) | FLIP > 0.1 | mean FLIP | point cloud (MiB) | lvoxels (MiB) | "
            "thesis time (s) | thesis pdiff | mc time for pcbex's FLIP |")
    lines = [head, "|" + "---|" * 10]
    for scene in dict.fromkeys(r["scene"] for r in results["runs"]):
        volume, _, size = scene.partition("-")
        ref = thesis.get(volume, {}).get(int(size) if size.isdigit() else size) or \
            thesis.get(volume, {}).get(size)
        rows = [r for r in results["runs"] if r["scene"] == scene]
        mc = max((r for r in rows if r["label"] == "mc"), key=lambda r: r["settings"].get("spp", 0), default=None)
        eq = {e["integrator"]: e for e in results.get("equal_error", []) if e["scene"] == scene}
        for label, run, t_ref, p_ref in (("Monte Carlo", mc, ref and ref[0], None),
                                         ("traditional PCB", next((r for r in rows if r["label"] == "pcb"), None),
                                          ref and ref[1], ref and ref[2]),
                                         ("extended PCB", next((r for r in rows if r["label"] == "pcbex"), None),
                                          ref and ref[3], ref and ref[4])):
            if run is None:
                continue
            pc = run.get("point_cloud", {})
            speed = ""
            if label == "extended PCB" and "pcbex" in eq:
                e = eq["pcbex"]
                speed = f"{e['mc_seconds_flip']:.1f} s ({e['speedup_flip']:.1f}x)"
            name = label + (f" ({run['settings'].get('spp')} spp)" if run["integrator"] == "mc" else "")
            lines.append(f"| {scene} | {name} | {run['seconds']:.1f} | {100 * run['flip_share']:.1f}% | "
                         f"{run['flip']:.4f} | {pc.get('bytes_point_cloud', 0) / 2**20:.1f} | "
                         f"{pc.get('bytes_lvoxels', 0) / 2**20:.2f} | {t_ref if t_ref is not None else ''} | "
                         f"{'' if p_ref is None else f'{p_ref}%'} | {speed} |")
    md = "\n".join(lines)
    rows_html = []
    for i, line in enumerate(lines):
        if i == 1:
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        tag = "th" if i == 0 else "td"
        rows_html.append("<tr>" + "".join(f"<{tag}>{html.escape(c)}</{tag}>" for c in cells) + "</tr>")
    page = ("<h2>The thesis' tables 5.1 and 5.2, reproduced</h2><table border=1 cellspacing=0 cellpadding=3>"
            + "".join(rows_html) + "</table>")
    return md, page


def summary_html(results: dict) -> str:
    """One line per scene: every output finite or not, and the mean FLIP of each ladder's last rung,
    with pcb/pcbex marked where they are more than twice mc's (the regime where a method fails).

    Examples
    --------
    >>> summary_html({"runs": []}).startswith("<h2>")
    True
    """
    labels = list(dict.fromkeys(r["label"] for r in results["runs"]))
    out = ["<h2>Summary</h2><table border=1 cellspacing=0 cellpadding=3><tr><th>scene</th><th>all finite</th>"
           + "".join(f"<th>{html.escape(l)}</th>" for l in labels) + "</tr>"]
    for scene in dict.fromkeys(r["scene"] for r in results["runs"]):
        rows = [r for r in results["runs"] if r["scene"] == scene]
        best = {l: min((r["flip"] for r in rows if r["label"] == l), default=None) for l in labels}
        mc = best.get("mc")
        cells = []
        for l in labels:
            v = best[l]
            if v is None:
                cells.append("<td></td>")
                continue
            fails = l in ("pcb", "pcbex") and mc is not None and v > 2 * mc + 0.005
            cells.append(f"<td>{'<b>' if fails else ''}{v:.3f}{' (fails here)</b>' if fails else ''}</td>")
        finite = all(r["finite"] for r in rows)
        out.append(f"<tr><td>{html.escape(scene)}</td><td>{'yes' if finite else '<b>NO</b>'}</td>{''.join(cells)}</tr>")
    out.append("</table><p>Mean FLIP of each ladder's best rung; pcb/pcbex in bold where above twice mc's.</p>")
    return "".join(out)
