"""The ``lvox`` command line: render, demo, info.

Exit codes: 0 done, 1 an lvox error (the message says which file and field), 2 bad usage,
130 interrupted (Ctrl-C; no partial output is left).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from pathlib import Path
from typing import Sequence

from lvox.errors import LoadError, LvoxError, SettingsError
from lvox.atomic import temporary_sibling

IMAGE_EXTENSIONS = (".exr", ".png", ".tif", ".tiff")


def _parse_set(items: Sequence[str], integrator: str) -> dict:
    """NAME=VALUE pairs, each typed by the integrator's spec of NAME (``lvox render --list-settings``)
    and checked against it."""
    from lvox.integrators import parse_setting

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SettingsError(f"--set expects NAME=VALUE, got {item!r}")
        out[key] = parse_setting(integrator, key, value)
    return out


def _add_render_options(p: argparse.ArgumentParser, integrator_default: str | None) -> None:
    from lvox.integrators import available_integrators

    p.add_argument("--integrator", default=integrator_default,
                   help=f"{', '.join(available_integrators())}; default: the scene's")
    p.add_argument("--width", type=int, help="film width in pixels (default: the scene's)")
    p.add_argument("--height", type=int, help="film height in pixels (default: the scene's)")
    p.add_argument("--seed", type=int, help="random seed (default: the scene's)")
    p.add_argument("--spp", type=int, help="samples per pixel")
    p.add_argument("--threads", type=int, default=0, help="worker threads (0: all cores)")
    p.add_argument("--exposure", type=float, default=0.0, help="exposure in stops for PNG/TIFF output")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="any integrator setting, e.g. --set step_size=0.25 (repeatable; --list-settings "
                        "INTEGRATOR lists them)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lvox``.

    Examples
    --------
    >>> build_parser().parse_args(["render", "s.json", "-o", "out.exr"]).output
    'out.exr'
    """

    parser = argparse.ArgumentParser(prog="lvox", description="Global-illumination rendering of CT scans.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("render", help="render a scene file to an image")
    p.add_argument("scene", nargs="?", help="scene file (.json)")
    p.add_argument("-o", "--output", help="output image (.exr with AOVs, .png, .tif); required with a scene")
    p.add_argument("--list-settings", metavar="INTEGRATOR",
                   help="print an integrator's settings (type, default, allowed values, what each does) and exit")
    _add_render_options(p, None)

    p = sub.add_parser("demo", help="render the built-in demo scene")
    p.add_argument("--out", default="lvox-demo", help="output prefix: writes PREFIX.png and PREFIX.exr")
    p.add_argument("--save-scene", metavar="FILE", help="also write the demo scene as an editable scene file")
    p.add_argument("--sky", action="store_true",
                   help="light the room by the built-in sky (through its ceiling opening and open front) instead "
                        "of its ceiling light")
    _add_render_options(p, None)

    p = sub.add_parser("info", help="describe a scene file (contents, sizes, memory estimate) or a data file or "
                                    "folder (DICOM series, volume, mesh, raw with sidecar)")
    p.add_argument("path", metavar="PATH", help="scene file (.json), or a data file or folder")
    p.add_argument("--series", metavar="UID", help="DICOM: the series to describe (default: the one lvox loads)")

    p = sub.add_parser("batch", help="render many scans (or a turntable of each) with one scene template, on Dask "
                                     "workers; reruns skip what is complete, failures go to failures.json")
    p.add_argument("inputs", nargs="+", metavar="SCAN",
                   help="scans: DICOM folders, volume files, raw slice folders, glob patterns, or a CSV/JSON "
                        "manifest (a scan column, and optional name, transfer_function, integrator, width, height, "
                        "seed, settings)")
    p.add_argument("--template", metavar="SCENE",
                   help="a scene file whose volume source path is {scan} (default: the app's scene around a scan, "
                        "framed the app's way, pcbex at final quality); without a camera each scan is framed")
    p.add_argument("--out", default="lvox-batch", help="output folder (default: lvox-batch)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of a local Dask cluster (default 2 where Dask is installed; 0: render "
                        "here, one scan after another); their render threads share the cores")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask cluster's scheduler (tcp://host:8786)")
    p.add_argument("--turntable", type=int, metavar="N", help="N frames around each scan, one point cloud for all, "
                                                                "and an MP4 of them")
    p.add_argument("--fps", type=int, default=24, help="turntable video frames per second")
    p.add_argument("--no-video", action="store_true", help="turntable: frames only, no MP4")
    p.add_argument("--exposure", type=float, default=0.0, help="PNG exposure in stops")
    p.add_argument("--memory-limit", help="per-worker memory limit for the local cluster (e.g. 4GB; default: auto)")

    p = sub.add_parser("gui", help="the desktop app: slices, transfer-function editor, 3D preview, GI renders")
    p.add_argument("path", metavar="PATH", nargs="?", help="a DICOM folder, a volume or mesh file, or a scene file")

    p = sub.add_parser("bench", help="benchmarks (speed against accuracy)")
    p.add_argument("target", nargs="?", choices=["mc", "load", "pcb", "gui", "reuse"],
                   help="mc: the Monte Carlo reference, thread scaling, vs Mitsuba 3; "
                        "load: loading the shared real scans against plain pydicom/numpy; "
                        "pcb: the atrium preset (every pcb/pcbex quality ladder against mc on the bunny CT in the "
                        "atrium), with its size, downsampling and reference spp set here; gui: the app's "
                        "responsiveness on the shared head CT (or --scan PATH); reuse: the app's re-render after "
                        "orbiting the camera and after a colour-only transfer-function edit, against its first render "
                        "(the head CT, or --scan PATH)")
    p.add_argument("--scan", help="gui, reuse: the scan to open (default: ../shared/data/vhf_head_ct)")
    p.add_argument("--width", type=int, help="pcb and presets: film width (pcb: 640, the thesis' size)")
    p.add_argument("--height", type=int, help="pcb and presets: film height (pcb: 480)")
    p.add_argument("--reference-spp", type=int, default=1024, help="pcb: samples per pixel of the mc reference")
    p.add_argument("--downsample", type=int, default=1, help="pcb: downsample the bunny CT (2: 128^3, 4: 64^3)")
    p.add_argument("--preset", choices=["smoke", "atrium", "thesis", "stability", "race"],
                   help="a matrix of scenes x integrators x quality ladders against mc, with charts and an HTML "
                        "report: smoke (tiny, CI), atrium (every ladder on the bunny in the atrium), thesis (the "
                        "thesis' tables 5.1/5.2), stability (failure cases), race (pcbex against mc and mc+oidn "
                        "to equal error on the demo, the Mitsuba Cornell box, the atrium, the head CT alone, a "
                        "512^2-slice scan); "
                        "interrupted runs resume")
    p.add_argument("--out", default=None, help="output folder (default: bench-TARGET or bench-PRESET)")
    p.add_argument("--stand-in", action="store_true",
                   help="where a shared real scan (the bunny or head CT) is missing, render a synthetic stand-in "
                        "instead of stopping; its scenes and result rows are named as stand-ins")
    p.add_argument("--quick", action="store_true", help="small sizes, for a smoke test")
    p.add_argument("--repeats", type=int, default=3, help="runs per measurement (the median is reported)")

    p = sub.add_parser("presets", help="the transfer-function presets: a contact sheet of them on one scan")
    psub = p.add_subparsers(dest="presets_command", required=True, metavar="ACTION")
    q = psub.add_parser("sheet", help="render every preset once on one scan and tile them, each named under its "
                                      "tile, into one image")
    q.add_argument("output", metavar="OUT.png", help="the contact sheet (.png, .tif or .exr)")
    q.add_argument("--scan", metavar="PATH", help="a DICOM folder, volume file or scene file (default: the demo's "
                                                  "synthetic head phantom)")
    q.add_argument("--size", default="192x144", metavar="WxH", help="size of each tile (default 192x144)")
    q.add_argument("--integrator", default="pcbex", help="the integrator of every tile (default pcbex)")
    q.add_argument("--spp", type=int, default=4, help="samples per pixel (default 4)")
    q.add_argument("--columns", type=int, help="tiles per row (default: the square root of their number)")
    q.add_argument("--exposure", type=float, default=0.0, help="exposure in stops")
    q.add_argument("--threads", type=int, default=0, help="worker threads (0: all cores)")
    q.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return parser


def _check_output(path: Path, inputs: Sequence[Path], extensions: Sequence[str] = IMAGE_EXTENSIONS) -> None:
    if path.suffix.lower() not in extensions:
        raise LvoxError(f"output must end in one of {', '.join(extensions)}", path=path)
    if path.is_dir():
        raise LvoxError("output is an existing folder; give a file name", path=path)
    resolved = path.resolve()
    for p in inputs:
        if p.resolve() == resolved:
            raise LvoxError("output would overwrite an input of the scene; choose another name", path=path)
    if not path.parent.resolve().is_dir():
        raise LvoxError(f"output folder {str(path.parent)!r} does not exist", path=path)
    if not os.access(path.parent.resolve(), os.W_OK | os.X_OK):
        raise LvoxError(f"output folder {str(path.parent)!r} is not writable", path=path)


def _save_all(result, outputs: Sequence[Path], exposure: float, scene=None, scene_path: Path | None = None) -> None:
    """Writes every output (and the scene file, when asked), or none: each goes to a temporary name
    first, and only when all are complete are they renamed into place."""
    done: list[tuple[Path, Path]] = []
    try:
        for out in outputs:
            tmp = temporary_sibling(out)
            done.append((tmp, out))
            try:
                result.save(tmp, exposure=exposure)
            except LvoxError as e:  # the message names the output, never its hidden temporary name
                raise LvoxError(e.message.replace(str(tmp), str(out)), path=out) from None
        if scene_path is not None:
            tmp = temporary_sibling(scene_path)
            done.append((tmp, scene_path))
            scene.save(tmp)
        for tmp, out in done:
            os.replace(tmp, out)
    except BaseException:
        for tmp, _ in done:
            with contextlib.suppress(OSError):
                os.remove(tmp)
        raise


def _render(scene, args, outputs: Sequence[Path], save_scene: str | None = None) -> int:
    from lvox.io.image import MAX_EXPOSURE_STOPS
    from lvox.progress import ProgressBar
    from lvox.render import render

    settings = _parse_set(args.set, args.integrator or scene.integrator.name)
    if args.spp is not None:
        settings["spp"] = args.spp
    if not abs(args.exposure) <= MAX_EXPOSURE_STOPS:
        raise SettingsError(f"--exposure must be in [-{MAX_EXPOSURE_STOPS}, {MAX_EXPOSURE_STOPS}] stops, "
                            f"got {args.exposure}")
    inputs = scene.input_paths()
    for out in outputs:
        _check_output(out, inputs)
    if save_scene:
        _check_output(Path(save_scene), inputs, (".json",))
    bar = ProgressBar(stream=sys.stderr) if not args.quiet else None
    try:
        result = render(scene, args.integrator, width=args.width, height=args.height, seed=args.seed,
                        threads=args.threads, progress=bar, **settings)
    finally:
        if bar is not None:
            bar.close()
    _save_all(result, outputs, args.exposure, scene, Path(save_scene) if save_scene else None)
    if not args.quiet:
        print(result.summary())
        for out in [*outputs, *([Path(save_scene)] if save_scene else [])]:
            print(f"wrote {out}")
    return 0


def _is_sidecar(path: Path) -> bool:
    """A raw sidecar (``"lvox_raw"`` and no ``"lvox_scene"``) rather than a scene file."""
    from lvox._validation import read_json

    try:
        data = read_json(path, LoadError, "scene")
    except LvoxError:
        return False  # Scene.load reports it
    return isinstance(data, dict) and "lvox_raw" in data and "lvox_scene" not in data


def _info(path: str, series: str | None = None) -> int:
    p = Path(path)
    if p.suffix.lower() == ".json" and not p.is_dir():
        if p.is_file() and _is_sidecar(p):
            return _info_data(p.with_name(p.name[: -len(".json")]), series)
        if series is not None:
            raise SettingsError("--series applies to DICOM data, not to scene files")
        return _info_scene(path)
    return _info_data(p, series)


def _fmt(values) -> str:
    return "(" + ", ".join(f"{float(v):.6g}" for v in values) + ")"


def _info_data(path: Path, series: str | None) -> int:
    """What a data file or folder holds. Prints chosen fields only: never the metadata wholesale,
    so nothing about the patient."""
    import warnings

    from lvox.errors import LvoxWarning
    from lvox.io.load import detect, load
    from lvox.volume import Volume

    found = detect(path)
    kinds = {"dicom": "DICOM", "volume": "volume file", "mesh": "mesh", "raw": "raw volume",
             "raw_folder": "raw slice folder"}
    print(f"{path}: {kinds[found.reader]} ({found.format}, recognised by its {found.by})")
    options = {}
    if series is not None:
        if found.reader != "dicom":
            raise SettingsError(f"--series applies to DICOM data, not to a {kinds[found.reader]}")
        options["series"] = series
    # Listing and loading both read the headers: their warnings are gathered once and printed once.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LvoxWarning)
        try:
            if found.reader == "dicom" and path.is_dir():
                from lvox.io.dicom import list_series

                listed = list_series(path)
                print(f"{len(listed)} series:")
                for s in listed:
                    image = "" if s.is_image else ", no image data"
                    print(f"  series {s.uid}: {s.modality or '?'} {s.description!r}, {s.columns}x{s.rows}x{s.slices}, "
                          f"{len(s.files)} file(s){image}")
            data = load(path, **options)
        finally:  # what was skipped explains a failure too
            for w in dict.fromkeys(str(w.message) for w in caught):
                print(f"warning: {w}")
    if isinstance(data, Volume):
        _print_volume(data)
    else:
        _print_mesh(data)
    return 0


def _print_volume(vol) -> None:
    meta = vol.metadata
    nx, ny, nz = vol.dims
    lo, hi = vol.world_bounds()
    print(f"dims {nx}x{ny}x{nz}, {vol.hu.dtype} voxels, spacing {_fmt(vol.spacing)} mm")
    print(f"world box {_fmt(lo)} .. {_fmt(hi)} mm")
    print(f"HU {float(vol.hu.min()):g}..{float(vol.hu.max()):g}")
    print(f"bytes {vol.nbytes:,} ({vol.nbytes / 2**20:.1f} MiB)")
    if meta.get("format") in ("raw", "raw slices"):
        print(f"stored {meta['dtype']} {meta['endian']} endian, {meta['order']}, header offset {meta['offset']}, "
              f"HU = stored * {meta['slope']:g} {'-' if meta['intercept'] < 0 else '+'} {abs(meta['intercept']):g}"
              + (f", stored dims {_dims(meta['stored_dims'])}" if meta.get("downsample", 1) != 1 else ""))
        if meta.get("outside_value") is not None:
            print(f"outside value {meta['outside_value']:g}: {meta['outside_voxels']:,} voxels set to air")
        print(f"sidecar {meta['sidecar']}" if meta.get("sidecar") else "no sidecar")
    for key, label in (("modality", "modality"), ("series_uid", "series"), ("series_description", "description")):
        if meta.get(key):
            print(f"{label} {meta[key]}")
    if meta.get("window_center") is not None and meta.get("window_width") is not None:
        print(f"window center {meta['window_center']:g}, width {meta['window_width']:g}")
    for note in meta.get("notes") or ():  # what the loader skipped or decided, said once
        print(f"note: {note}")


def _dims(d) -> str:
    return "x".join(str(n) for n in d)


def _print_mesh(mesh) -> None:
    import numpy as np

    print(f"mesh {mesh.name!r}: {mesh.triangle_count:,} triangles, {len(mesh.vertices):,} vertices")
    if len(mesh.vertices):
        v = np.asarray(mesh.vertices, dtype=np.float64)
        print(f"bounds {_fmt(v.min(axis=0))} .. {_fmt(v.max(axis=0))}")
    meta = getattr(mesh, "metadata", None) or {}
    if "removed_degenerate" in meta:
        extra = f", {meta['removed_nonfinite']} with a non-finite vertex" if meta.get("removed_nonfinite") else ""
        print(f"removed {meta['removed_degenerate']} degenerate triangle(s){extra} of the file's "
              f"{meta.get('file_triangles', '?')}")
    else:
        print("degenerate triangles removed: not reported by the reader")


def _info_scene(path: str) -> int:
    from lvox._assemble import load_meshes, load_volume
    from lvox.scene import Scene

    scene = Scene.load(path)
    print(f"scene {path} (lvox_scene {scene.lvox_scene})")
    print(f"film {scene.film.width}x{scene.film.height}; integrator {scene.integrator.name} "
          f"{scene.integrator.settings or ''}; seed {scene.seed}")
    c = scene.camera
    print(f"camera at {list(c.position)} looking at {list(c.look_at)}, fov_y {c.fov_y} deg")
    for light in scene.lights:
        print(f"light {light.type}: color {list(light.color)} x intensity {light.intensity}")
    total_bytes = 0
    triangles = 0
    for i, entry in enumerate(scene.meshes):
        meshes = load_meshes(scene, entry, i)
        n = sum(m.triangle_count for m in meshes)
        triangles += n
        print(f"mesh {entry.name!r}: {entry.source.kind} {getattr(entry.source, 'name', '') or entry.source.path}, "
              f"{len(meshes)} part(s), {n:,} triangles")
    # Core per-triangle storage (3 vectors + material) plus BVH nodes (~1 per 2 triangles, 32 B).
    total_bytes += triangles * 40 + triangles // 2 * 32
    for i, entry in enumerate(scene.volumes):
        vol = load_volume(scene, entry, i)
        nx, ny, nz = vol.dims
        lo, hi = vol.world_bounds()
        sp = ", ".join(f"{s:.3g}" for s in vol.spacing)
        tf = scene.transfer_function(entry).name  # loads a TF file, so a missing one is an error here
        print(f"volume {entry.name!r}: {nx}x{ny}x{nz} {vol.hu.dtype} voxels, spacing ({sp}) mm, "
              f"HU {float(vol.hu.min()):g}..{float(vol.hu.max()):g}, world box {lo.round(1).tolist()} .. "
              f"{hi.round(1).tolist()}, transfer function {tf}, {vol.nbytes / 2**20:.1f} MiB")
        if entry.clip is not None:
            box = entry.clip.box
            print(f"  clipped to {'the box ' + str(list(box.min)) + ' .. ' + str(list(box.max)) if box else 'no box'}"
                  + "".join(f"; keeping the side of the plane through {list(p.point)} its normal {list(p.normal)} "
                            "points to" for p in entry.clip.planes))
        total_bytes += vol.nbytes + (nx // 8 + 1) * (ny // 8 + 1) * (nz // 8 + 1) * 4
    w, h = scene.film.width, scene.film.height
    total_bytes += w * h * 4 * 11  # image + AOVs
    print(f"memory estimate for a render: {total_bytes / 2**20:.1f} MiB")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line; returns the exit code.

    Examples
    --------
    >>> main(["info", "/nonexistent/scene.json"])  # the message goes to stderr
    1
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "render" and args.list_settings is None and (args.scene is None or args.output is None):
        parser.error("render needs a scene file and -o/--output (or --list-settings INTEGRATOR)")
    try:
        with _plain_warnings():
            return _main(args)
    except KeyboardInterrupt:
        print("lvox: interrupted; nothing was written", file=sys.stderr)
        return 130
    except LvoxError as e:
        print(f"lvox: error: {e}", file=sys.stderr)
        return 1


@contextlib.contextmanager
def _plain_warnings():
    """lvox's own warnings print as one line, ``lvox: warning: ...``, not as Python source locations."""
    import warnings

    from lvox.errors import LvoxWarning

    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, LvoxWarning):
            print(f"lvox: warning: {message}", file=file or sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = default


def _main(args) -> int:
    if args.command == "render":
        from lvox.scene import Scene

        if args.list_settings:
            from lvox.integrators import settings_table

            print(settings_table(args.list_settings))
            return 0
        return _render(Scene.load(args.scene), args, [Path(args.output)])
    if args.command == "demo":
        from lvox.demo import demo_scene

        return _render(demo_scene(sky=args.sky), args, [Path(args.out + ".png"), Path(args.out + ".exr")],
                       save_scene=args.save_scene)
    if args.command == "gui":
        try:
            from lvox.gui.app import main as gui_main
        except ImportError as e:
            raise LvoxError(f"the app needs PySide6 and pyvistaqt: pip install 'lvox[gui]' ({e})") from None
        return gui_main([args.path] if args.path else [])
    if args.command == "info":
        return _info(args.path, args.series)
    if args.command == "batch":
        from lvox.batch import batch

        for name, v, low in (("--workers", args.workers, 0), ("--turntable", args.turntable, 1), ("--fps", args.fps, 1)):
            if v is not None and v < low:
                raise SettingsError(f"{name} must be >= {low}, got {v}")
        report = batch(args.inputs, args.template, args.out, workers=args.workers, scheduler=args.scheduler,
                       turntable=args.turntable, fps=args.fps, video=not args.no_video, exposure=args.exposure,
                       memory_limit=args.memory_limit)
        return 0 if report.ok else 1
    if args.command == "bench":
        if args.repeats < 1:
            raise SettingsError(f"--repeats must be >= 1, got {args.repeats}")
        if (args.target is None) == (args.preset is None):
            raise SettingsError("lvox bench needs a target (mc, load, pcb, gui, reuse) or --preset NAME, not both")
        out = args.out or f"bench-{args.target or args.preset}"
        if args.preset:
            from lvox.bench.matrix import run_preset
            from lvox.bench.presets import preset

            for v in (args.width, args.height):
                if v is not None and v < 1:
                    raise SettingsError("--width and --height must be >= 1")
            res = run_preset(preset(args.preset, width=args.width, height=args.height, folder=out,
                                    stand_in=args.stand_in), out)
            print(f"wrote {Path(out) / 'report.html'} ({len(res['runs']) + len(res['flicker'])} runs)")
        elif args.target == "load":
            from lvox.bench import load as bench_load

            bench_load.run(out, repeats=args.repeats)
        elif args.target == "gui":
            try:
                from lvox.gui import bench as bench_gui
            except ImportError as e:
                raise LvoxError(f"the app needs PySide6 and pyvistaqt: pip install 'lvox[gui]' ({e})") from None
            from lvox.bench.scenes import HEAD_CT, find_scan

            res = bench_gui.run(args.scan or find_scan(HEAD_CT), out, repeats=args.repeats)
            print(bench_gui.summary(res))
        elif args.target == "reuse":
            from lvox.bench import reuse
            from lvox.bench.scenes import HEAD_CT, find_scan

            res = reuse.run(args.scan or find_scan(HEAD_CT), out, repeats=args.repeats)
            print(reuse.summary(res))
        elif args.target == "pcb":
            from lvox.bench.matrix import run_preset
            from lvox.bench.presets import atrium

            width, height = args.width or 640, args.height or 480
            if width < 1 or height < 1 or args.reference_spp < 2 or args.downsample < 1:
                raise SettingsError("--width, --height, --downsample must be >= 1 and --reference-spp >= 2")
            res = run_preset(atrium(width, height, args.downsample, args.reference_spp, stand_in=args.stand_in), out)
            print(f"wrote {Path(out) / 'report.html'} ({len(res['runs'])} runs)")
        else:
            from lvox.bench import mc

            mc.run(out, quick=args.quick, repeats=args.repeats, stand_in=args.stand_in)
        return 0
    if args.command == "presets":
        return _presets_sheet(args)
    return 2


def _presets_sheet(args) -> int:
    """``lvox presets sheet OUT.png [--scan PATH] [--size WxH]``: checks everything before rendering."""
    from lvox.contact_sheet import contact_sheet

    width, sep, height = args.size.lower().partition("x")
    if not (sep and width.isdigit() and height.isdigit() and int(width) >= 1 and int(height) >= 1):
        raise SettingsError(f"--size expects WxH with positive integers (e.g. 192x144), got {args.size!r}")
    if args.spp < 1 or (args.columns is not None and args.columns < 1):
        raise SettingsError("--spp and --columns must be >= 1")
    out = Path(args.output)
    scan = Path(args.scan) if args.scan else None
    _check_output(out, [scan] if scan else [])
    if scan is not None and not scan.exists():
        raise LoadError("no such file or folder", path=scan)

    def report(name, seconds):
        if not args.quiet:
            print(f"{name}: {seconds:.1f} s", flush=True)

    if scan is None:
        from lvox.demo import demo_head_close_up

        scan = demo_head_close_up()
    contact_sheet(scan, out, width=int(width), height=int(height), integrator=args.integrator, spp=args.spp,
                  columns=args.columns, exposure=args.exposure, threads=args.threads or None, progress=report)
    if not args.quiet:
        print(f"wrote {out}")
    return 0
