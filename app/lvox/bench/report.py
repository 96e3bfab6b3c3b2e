"""Charts (matplotlib) and the self-contained HTML report of a bench matrix (no network resources:
images are files beside it)."""

from __future__ import annotations

import html
import json
from pathlib import Path

from lvox.bench.provenance import data_summary
from lvox.atomic import write_text

COLORS = {"mc": "tab:blue", "pcb": "tab:orange", "pcbex": "tab:green", "direct": "tab:gray", "mitsuba": "tab:purple",
          "mc+oidn": "tab:cyan", "pcbex+oidn": "tab:olive"}  # by label first, then by integrator
METRICS = (("flip", "mean FLIP (LDR)"), ("hdr_flip", "mean HDR-FLIP"), ("relmse", "relative MSE"))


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
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    rows = [r for r in results["runs"] if r["scene"] == scene]
    styles = _ladder_styles(rows)
    for label, style in styles.items():
        sel = sorted((r for r in rows if r["label"] == label), key=lambda r: r["seconds"])
        for ax, (metric, _) in zip(axes, METRICS):
            pts = [(r["seconds"], max(r[metric], 1e-9)) for r in sel if metric in r]
            if pts:
                ax.loglog(*zip(*pts), label=label, **style)
    ref = results["references"].get(scene, {})
    if "noise_relmse" in ref:
        axes[2].axhline(ref["noise_relmse"], color="gray", ls="--", lw=1, label="reference noise")
    if "halves_flip" in ref:
        axes[0].axhline(ref["halves_flip"] / 2, color="gray", ls="--", lw=1, label="reference noise (FLIP of halves / 2)")
    from matplotlib.ticker import NullFormatter

    for ax, (_, name) in zip(axes, METRICS):
        ax.xaxis.set_minor_formatter(NullFormatter())  # decade labels only: minor ones overlap
        ax.set_xlabel("seconds (integrator)")
        ax.set_ylabel(name)
        ax.grid(True, which="both", alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.suptitle(f"{scene}: error against mc ({ref.get('spp', '?')} spp) vs time")
    fig.tight_layout(rect=(0, 0.1 + 0.03 * (len(styles) // 5), 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)


_MARKERS = "os^Dvp*"
_LINES = ("-", "--", ":", "-.")


def _ladder_styles(rows: list[dict]) -> dict:
    """A plot style per ladder: the integrator's colour, and a marker and line of its own within it."""
    seen: dict = {}
    out = {}
    for label in dict.fromkeys(r["label"] for r in rows):
        integrator = next(r["integrator"] for r in rows if r["label"] == label)
        k = seen.get(integrator, 0)
        seen[integrator] = k + 1
        n = sum(1 for r in rows if r["label"] == label)
        out[label] = {"color": COLORS.get(label, COLORS.get(integrator)), "marker": _MARKERS[k % len(_MARKERS)],
                      "linestyle": _LINES[k % len(_LINES)] if n > 1 else "none", "markersize": 5}
    return out


def cloud_chart(results: dict, scene: str, path: Path) -> bool:
    """Mean FLIP against the point cloud's size for every pcb/pcbex run of a scene, one line per
    ladder: what each byte of surfels and lvoxels buys. Returns False when the scene has none.

    Examples
    --------
    >>> import tempfile
    >>> res = {"runs": [{"scene": "s", "label": "pcbex", "integrator": "pcbex", "flip": e, "seconds": 1.0,
    ...                  "point_cloud": {"bytes_point_cloud": b}} for b, e in [(2**20, .1), (2**22, .05)]]}
    >>> with tempfile.TemporaryDirectory() as d:
    ...     cloud_chart(res, "s", Path(d) / "c.png")
    True
    """
    rows = [r for r in results["runs"] if r["scene"] == scene and r.get("point_cloud")]
    if not rows:
        return False
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for label, style in _ladder_styles(rows).items():
        sel = sorted((r for r in rows if r["label"] == label), key=lambda r: r["point_cloud"]["bytes_point_cloud"])
        ax.semilogx([r["point_cloud"]["bytes_point_cloud"] / 2**20 for r in sel], [r["flip"] for r in sel],
                    label=label, **style)
    from matplotlib.ticker import NullFormatter

    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("point cloud (MiB: surfels + lvoxels + octree)")
    ax.set_ylabel("mean FLIP (LDR)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"{scene}: error against point-cloud size")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def budget_html(results: dict, scene: str) -> str:
    """"Model no more than the scene needs": per pcb/pcbex run, surfels per visible pixel, lvoxels per
    occupied voxel, bytes per visible pixel, and the error at that budget.

    Examples
    --------
    >>> res = {"references": {"s": {"visible_pixels": 100}}, "runs": [{"scene": "s", "label": "pcbex",
    ...        "integrator": "pcbex", "settings": {}, "flip": 0.1, "seconds": 1.0, "point_cloud": {
    ...        "surfels": 400, "lvoxels": 10, "occupied_voxels": 40, "bytes_point_cloud": 5e4}}]}
    >>> "4.00" in budget_html(res, "s")
    True
    """
    rows = [r for r in results["runs"] if r["scene"] == scene and r.get("point_cloud")]
    if not rows:
        return ""
    visible = results["references"].get(scene, {}).get("visible_pixels") or 0
    out = ["<h3>What the point cloud costs</h3><p>Visible pixels (the reference's alpha &gt; 0): "
           f"{visible}. Occupied voxels: voxels whose transfer-function opacity is not 0.</p>"
           "<table border=1 cellspacing=0 cellpadding=3><tr><th>run</th><th>settings</th><th>surfels</th>"
           "<th>per visible pixel</th><th>lvoxels</th><th>occupied voxels</th><th>lvoxels per occupied voxel</th>"
           "<th>cloud MiB</th><th>bytes per visible pixel</th><th>FLIP</th><th>s</th></tr>"]
    for r in rows:
        pc = r["point_cloud"]
        occupied = pc.get("occupied_voxels", 0)
        per_px = f"{pc['surfels'] / visible:.2f}" if visible else ""
        per_vox = f"{pc['lvoxels'] / occupied:.3f}" if occupied else ""
        bytes_px = f"{pc['bytes_point_cloud'] / visible:.0f}" if visible else ""
        out.append(f"<tr><td>{html.escape(r['label'])}</td><td>{html.escape(_short(r['settings']))}</td>"
                   f"<td>{pc['surfels']:,}</td><td>{per_px}</td><td>{pc.get('lvoxels', 0):,}</td><td>{occupied:,}</td>"
                   f"<td>{per_vox}</td><td>{pc['bytes_point_cloud'] / 2**20:.1f}</td><td>{bytes_px}</td>"
                   f"<td>{r['flip']:.4f}</td><td>{r['seconds']:.2f}</td></tr>")
    out.append("</table>")
    return "".join(out)


def verdicts(results: dict) -> dict:
    """Per scene and ladder: ``(verdict, best FLIP, mc's best FLIP)``, where the verdict is ``exact``
    (both 0), ``ok`` (within twice mc's error plus 0.005), or ``fails`` (the regime where the method fails).

    With ``results["control"]`` naming a scene (e.g. the plain room), a ladder above twice mc's error
    whose ratio to mc is within 1.25x of its ratio on the control is ``as control``: the method's usual
    bias, not a failure of this scene. (The ratio, not the error itself: a scene that should be nearly
    black, where mc's error is small, must not pass on the room's larger error.)

    Examples
    --------
    >>> rows = [{"scene": "s", "label": l, "integrator": l, "flip": e} for l, e in [("mc", .02), ("pcb", .2)]]
    >>> verdicts({"runs": rows})["s"]["pcb"][0]
    'fails'
    """
    out: dict = {}
    control = results.get("control")
    baseline = {}  # label -> its best error over mc's best, on the control scene
    control_rows = [r for r in results["runs"] if r["scene"] == control]
    control_mc = min((r["flip"] for r in control_rows if r["integrator"] == "mc"), default=0.0)
    if control_mc > 0:
        for label in {r["label"] for r in control_rows}:
            baseline[label] = min(r["flip"] for r in control_rows if r["label"] == label) / control_mc
    for scene in dict.fromkeys(r["scene"] for r in results["runs"]):
        rows = [r for r in results["runs"] if r["scene"] == scene]
        mc = min((r["flip"] for r in rows if r["integrator"] == "mc"), default=None)
        out[scene] = {}
        for label in dict.fromkeys(r["label"] for r in rows):
            best = min(r["flip"] for r in rows if r["label"] == label)
            if mc is None:
                verdict = ""
            elif best == 0.0 and mc == 0.0:
                verdict = "exact"
            else:
                verdict = "ok" if best <= 2 * mc + 0.005 else "fails"
                if verdict == "fails" and scene != control and mc > 0 and best / mc <= 1.25 * baseline.get(label, -1.0):
                    verdict = "as control"
            out[scene][label] = (verdict, best, mc)
    return out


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


def settings_html(integrators) -> str:
    """The settings of the integrators that ran, from the registry: name, type, default, allowed
    values and why (so a report says what each run's settings mean and what the defaults were).

    Examples
    --------
    >>> "<td>max_depth</td><td>int</td><td>-1</td><td>[-1, 1024]</td>" in settings_html(["mc"])
    True
    """
    from lvox.integrators import available_integrators, format_range, integrator_settings

    parts = ["<h2>Settings of these integrators (their defaults as of this lvox)</h2>"]
    for name in (n for n in available_integrators() if n in set(integrators)):
        parts.append(f"<details><summary>{html.escape(name)}</summary><table border=1 cellspacing=0 cellpadding=3>"
                     "<tr><th>setting</th><th>type</th><th>default</th><th>allowed</th><th>what it does</th></tr>")
        for key, spec in integrator_settings(name).items():
            parts.append(f"<tr><td>{html.escape(key)}</td><td>{spec['type']}</td>"
                         f"<td>{html.escape(str(spec['default']))}</td><td>{html.escape(format_range(spec))}</td>"
                         f"<td>{html.escape(spec['doc'])}</td></tr>")
        parts.append("</table></details>")
    return "".join(parts)


def _short(settings: dict) -> str:
    keys = ("spp", "gather_samples", "surfel_radius", "lvoxel_size", "cluster_cut", "gather_spacing", "denoise")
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
        if ref.get("data"):
            parts.append(f"<p><b>Data:</b> {html.escape(data_summary(ref['data']))}.</p>")
        peers = {(r["mitsuba_variant"], r.get("mitsuba_variant_why", "")) for r in results["runs"]
                 if r["scene"] == scene and r.get("mitsuba_variant")}
        for variant, why in sorted(peers):
            parts.append(f"<p><b>Mitsuba ran as {html.escape(variant)}:</b> {html.escape(why)}.</p>")
        limit = results.get("limits", {}).get(scene)
        if limit:
            parts.append(f"<p><b>Where methods fail here:</b> {html.escape(limit)}</p>")
        parts.append(f'<img src="chart-{scene}.png"><img src="cost-{scene}.png">')
        if cloud_chart(results, scene, folder / f"cloud-{scene}.png"):
            parts.append(f'<img src="cloud-{scene}.png">')
        parts.append("<table border=1 cellspacing=0 cellpadding=3><tr><th>run</th><th>settings</th><th>s</th>"
                     "<th>FLIP</th><th>&gt;0.1</th><th>HDR-FLIP</th><th>relMSE</th><th>finite</th><th>surfels</th><th>lvoxels</th>"
                     "<th>occupied voxels</th><th>cloud MiB</th><th>lvoxel MiB</th></tr>")
        for r in (r for r in results["runs"] if r["scene"] == scene):
            pc = r.get("point_cloud", {})
            parts.append(
                f"<tr><td>{html.escape(r['label'])}</td><td>{html.escape(json.dumps(r['settings']))}</td>"
                f"<td>{r['seconds']:.2f}</td><td>{r['flip']:.4f}</td><td>{100 * r['flip_share']:.1f}%</td>"
                f"<td>{r.get('hdr_flip', float('nan')):.4f}</td>"
                f"<td>{r['relmse']:.4g}</td><td>{'yes' if r['finite'] else '<b>NO</b>'}</td>"
                f"<td>{pc.get('surfels', '')}</td><td>{pc.get('lvoxels', '')}</td><td>{pc.get('occupied_voxels', '')}</td>"
                f"<td>{pc.get('bytes_point_cloud', 0) / 2**20:.1f}</td><td>{pc.get('bytes_lvoxels', 0) / 2**20:.2f}</td></tr>")
        parts.append("</table>")
        parts.append(budget_html(results, scene))
        eq = [e for e in results.get("equal_error", []) if e["scene"] == scene]
        if eq:
            parts.append("<p>Time mc (and mc+oidn, where it ran) needs for the same error, over the method's time:"
                         "</p><ul>")
            for e in eq:
                vs_oidn = (f"; against mc+oidn: FLIP {e['speedup_vs_oidn_flip']:.2f}x, relMSE "
                           f"{e['speedup_vs_oidn_relmse']:.2f}x" if "speedup_vs_oidn_flip" in e else "")
                parts.append(f"<li>{html.escape(e['label'])} {html.escape(_short(e['settings']))}: "
                             f"{e['seconds']:.2f} s; FLIP {e['speedup_flip']:.2f}x, relMSE {e['speedup_relmse']:.2f}x"
                             f"{vs_oidn}</li>")
            parts.append("</ul>")
        parts.append(f'<div><figure style="display:inline-block"><img src="images/{scene}-reference.png">'
                     f"<figcaption>reference</figcaption></figure>")
        for r in (r for r in results["runs"] if r["scene"] == scene):
            cap = html.escape(f"{r['label']} {_short(r['settings'])}: FLIP {r['flip']:.3f}")
            parts.append(f'<figure style="display:inline-block"><img src="{r["image"]}"><img src="{r["flip_map"]}">'
                         f"<figcaption>{cap}</figcaption></figure>")
        parts.append("</div>")
    if results.get("skipped"):
        parts.append("<h2>Runs that could not happen here</h2><ul>")
        for k in results["skipped"]:
            parts.append(f"<li>{html.escape(k['scene'])} {html.escape(k['label'])} "
                         f"{html.escape(_short(k['settings']))}: {html.escape(k['why'])}</li>")
        parts.append("</ul>")
    if results.get("flicker"):
        parts.append("<h2>Flicker along a camera dolly</h2><table border=1 cellspacing=0 cellpadding=3>"
                     "<tr><th>scene</th><th>run</th><th>frames</th><th>mean temporal std</th><th>s</th></tr>")
        for f in results["flicker"]:
            parts.append(f"<tr><td>{html.escape(f['scene'])}</td><td>{html.escape(f['label'])}</td>"
                         f"<td>{f['frames']}</td><td>{f['temporal_std']:.4f}</td><td>{f['seconds']:.1f}</td></tr>")
        parts.append("</table>")
    parts.append(settings_html({r["integrator"] for r in results["runs"]}))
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
    """One line per scene: every output finite or not, and each ladder's best mean FLIP with its
    verdict (see :func:`verdicts`); "fails" is the regime where a method fails.

    Examples
    --------
    >>> summary_html({"runs": []}).startswith("<h2>")
    True
    """
    labels = list(dict.fromkeys(r["label"] for r in results["runs"]))
    table = verdicts(results)
    out = ["<h2>Summary</h2><table border=1 cellspacing=0 cellpadding=3><tr><th>scene</th><th>all finite</th>"
           + "".join(f"<th>{html.escape(l)}</th>" for l in labels) + "</tr>"]
    for scene, per_label in table.items():
        cells = []
        for l in labels:
            if l not in per_label:
                cells.append("<td></td>")
                continue
            verdict, best, _ = per_label[l]
            text = f"{best:.3f} {verdict}"
            cells.append(f"<td><b>{text}</b></td>" if verdict == "fails" else f"<td>{text}</td>")
        finite = all(r["finite"] for r in results["runs"] if r["scene"] == scene)
        out.append(f"<tr><td>{html.escape(scene)}</td><td>{'yes' if finite else '<b>NO</b>'}</td>{''.join(cells)}</tr>")
    control = f", <i>as control</i> where its ratio to mc is within 1.25x of its ratio on {results['control']}" \
        if results.get("control") else ""
    out.append("</table><p>Mean FLIP of each ladder's best rung; <i>fails</i> (bold) where above twice mc's "
               f"best plus 0.005{control}; <i>exact</i> where both are 0.</p>")
    return "".join(out)
