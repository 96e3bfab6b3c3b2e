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

from lvox.errors import LvoxError, SettingsError
from lvox.io.atomic import temporary_sibling

IMAGE_EXTENSIONS = (".exr", ".png", ".tif", ".tiff")


def _parse_set(items: Sequence[str]) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SettingsError(f"--set expects NAME=VALUE, got {item!r}")
        try:
            out[key] = int(value)
        except ValueError:
            try:
                out[key] = float(value)
            except ValueError:
                raise SettingsError(f"--set {key}: {value!r} is not a number") from None
    return out


def _add_render_options(p: argparse.ArgumentParser, integrator_default: str | None) -> None:
    p.add_argument("--integrator", default=integrator_default,
                   help="direct or mc (pcb and pcbex as they are built); default: the scene's")
    p.add_argument("--width", type=int, help="film width in pixels (default: the scene's)")
    p.add_argument("--height", type=int, help="film height in pixels (default: the scene's)")
    p.add_argument("--seed", type=int, help="random seed (default: the scene's)")
    p.add_argument("--spp", type=int, help="samples per pixel")
    p.add_argument("--threads", type=int, default=0, help="worker threads (0: all cores)")
    p.add_argument("--exposure", type=float, default=0.0, help="exposure in stops for PNG/TIFF output")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="any integrator setting, e.g. --set step_size=0.25 (repeatable)")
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
    p.add_argument("scene", help="scene file (.json)")
    p.add_argument("-o", "--output", required=True, help="output image (.exr with AOVs, .png, .tif)")
    _add_render_options(p, None)

    p = sub.add_parser("demo", help="render the built-in demo scene")
    p.add_argument("--out", default="lvox-demo", help="output prefix: writes PREFIX.png and PREFIX.exr")
    p.add_argument("--save-scene", metavar="FILE", help="also write the demo scene as an editable scene file")
    _add_render_options(p, None)

    p = sub.add_parser("info", help="describe a scene file: contents, sizes, memory estimate")
    p.add_argument("scene", help="scene file (.json)")

    p = sub.add_parser("bench", help="benchmarks (speed against accuracy)")
    p.add_argument("target", choices=["mc"], help="mc: the Monte Carlo reference, thread scaling, vs Mitsuba 3")
    p.add_argument("--out", default=None, help="output folder (default: bench-TARGET)")
    p.add_argument("--quick", action="store_true", help="small sizes, for a smoke test")
    p.add_argument("--repeats", type=int, default=3, help="runs per measurement (the median is reported)")
    return parser


def _check_output(path: Path, inputs: Sequence[Path]) -> None:
    if path.suffix.lower() not in IMAGE_EXTENSIONS:
        raise LvoxError(f"output must end in one of {', '.join(IMAGE_EXTENSIONS)}", path=path)
    if path.is_dir():
        raise LvoxError("output is an existing folder; give a file name", path=path)
    resolved = path.resolve()
    for p in inputs:
        if p.resolve() == resolved:
            raise LvoxError("output would overwrite an input of the scene; choose another name", path=path)
    if not path.parent.resolve().is_dir():
        raise LvoxError(f"output folder {str(path.parent)!r} does not exist", path=path)


def _save_all(result, outputs: Sequence[Path], exposure: float) -> None:
    """Writes every output, or none: each goes to a temporary name first, and only when all are
    complete are they renamed into place."""
    done: list[tuple[Path, Path]] = []
    try:
        for out in outputs:
            tmp = temporary_sibling(out)
            done.append((tmp, out))
            result.save(tmp, exposure=exposure)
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

    settings = _parse_set(args.set)
    if args.spp is not None:
        settings["spp"] = args.spp
    if not abs(args.exposure) <= MAX_EXPOSURE_STOPS:
        raise SettingsError(f"--exposure must be in [-{MAX_EXPOSURE_STOPS}, {MAX_EXPOSURE_STOPS}] stops, "
                            f"got {args.exposure}")
    inputs = scene.input_paths()
    for out in outputs:
        _check_output(out, inputs)
    if save_scene:
        scene.save(save_scene)
        if not args.quiet:
            print(f"wrote {save_scene}")
    bar = ProgressBar(stream=sys.stderr) if not args.quiet else None
    try:
        result = render(scene, args.integrator, width=args.width, height=args.height, seed=args.seed,
                        threads=args.threads, progress=bar, **settings)
    finally:
        if bar is not None:
            bar.close()
    _save_all(result, outputs, args.exposure)
    if not args.quiet:
        print(result.summary())
        for out in outputs:
            print(f"wrote {out}")
    return 0


def _info(path: str) -> int:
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
    args = build_parser().parse_args(argv)
    try:
        if args.command == "render":
            from lvox.scene import Scene

            return _render(Scene.load(args.scene), args, [Path(args.output)])
        if args.command == "demo":
            from lvox.demo import demo_scene

            return _render(demo_scene(), args, [Path(args.out + ".png"), Path(args.out + ".exr")],
                           save_scene=args.save_scene)
        if args.command == "info":
            return _info(args.scene)
        if args.command == "bench":
            from lvox.bench import mc

            if args.repeats < 1:
                raise SettingsError(f"--repeats must be >= 1, got {args.repeats}")
            mc.run(args.out or f"bench-{args.target}", quick=args.quick, repeats=args.repeats)
            return 0
    except KeyboardInterrupt:
        print("lvox: interrupted; nothing was written", file=sys.stderr)
        return 130
    except LvoxError as e:
        print(f"lvox: error: {e}", file=sys.stderr)
        return 1
    return 2
