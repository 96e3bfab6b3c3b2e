"""``lvox bench reuse``: what a re-render after orbiting the camera costs in the app, against the first
render of the scan. The app's session opens the scan (the shared head CT by default) and renders it
with the app's settings; the camera then orbits the scan by a few degrees and the same render runs
again: the scan read, the point cloud and its cached light are reused, only what depends on the view is
redone. Wall times as the app waits for them (reading the scan included), medians of several
repeats, and a check that the re-render equals a fresh render of the new view bit for bit."""

from __future__ import annotations

import json
import math
import os
import statistics
import time
from pathlib import Path

import numpy as np

from lvox.atomic import write_text


def orbit(camera, degrees: float) -> tuple:
    """The camera's (position, look_at, up) turned by ``degrees`` about its up axis through look_at.

    Examples
    --------
    >>> from lvox.scene import Camera
    >>> p, _, _ = orbit(Camera(position=(1, 0, 0), look_at=(0, 0, 0), up=(0, 0, 1)), 90)
    >>> [round(v, 6) for v in p]
    [0.0, 1.0, 0.0]
    """
    c = np.asarray(camera.look_at, float)
    k = np.asarray(camera.up, float)
    k /= np.linalg.norm(k)
    v = np.asarray(camera.position, float) - c
    a = math.radians(degrees)
    rotated = v * math.cos(a) + np.cross(k, v) * math.sin(a) + k * np.dot(k, v) * (1 - math.cos(a))
    return tuple((c + rotated).tolist()), tuple(camera.look_at), tuple(camera.up)


def run(path: str | os.PathLike, out_dir: str | os.PathLike = "bench-reuse", *, integrator: str = "pcbex",
        quality: str = "final", size=(320, 240), degrees: float = 15.0, repeats: int = 3) -> dict:
    """Measures first render, orbit and re-render on the scan at ``path``; writes ``reuse.json``.

    Examples
    --------
    >>> run.__doc__.split()[0]
    'Measures'
    """
    from lvox import _core
    from lvox.model.render_settings import RenderSettings
    from lvox.model.session import Session
    from lvox.render import render
    from lvox.volume_cache import VOLUMES

    session = Session()
    session.open(path)
    session.set_render_settings(RenderSettings(integrator, quality, *size))
    first_scene = session.to_scene()
    session.set_camera(*orbit(first_scene.camera, degrees))
    second_scene = session.to_scene()
    settings = session.render.settings()
    firsts, seconds, phases = [], [], {}
    for _ in range(repeats):
        VOLUMES.clear()
        _core.clear_point_cloud_cache()
        start = time.perf_counter()
        a = render(first_scene, integrator, seed=1, **settings)
        firsts.append(time.perf_counter() - start)
        start = time.perf_counter()
        b = render(second_scene, integrator, seed=1, **settings)
        seconds.append(time.perf_counter() - start)
        phases = {"first": a.stats["phase_seconds"], "after_orbit": b.stats["phase_seconds"]}
    _core.clear_point_cloud_cache()
    fresh = render(second_scene, integrator, seed=1, **settings)
    results = {"scan": str(path), "integrator": integrator, "quality": quality, "settings": settings,
               "size": list(size), "orbit_degrees": degrees, "repeats": repeats,
               "first_seconds": statistics.median(firsts), "after_orbit_seconds": statistics.median(seconds),
               "ratio": statistics.median(seconds) / statistics.median(firsts), "phases": phases,
               "reused_cloud": bool(b.stats.get("point_cloud", {}).get("point_cloud_reused")),
               "bit_identical_to_fresh": bool(np.array_equal(b.image, fresh.image))}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "reuse.json", json.dumps(results, indent=2) + "\n")
    return results


def summary(results: dict) -> str:
    """One line for the terminal.

    Examples
    --------
    >>> summary({"integrator": "pcbex", "quality": "final", "first_seconds": 2.0, "after_orbit_seconds": 0.5,
    ...          "ratio": 0.25, "bit_identical_to_fresh": True, "orbit_degrees": 15.0})
    'pcbex final: first render 2.00 s, after a 15 degree orbit 0.50 s (25% of the first); bit-identical to a fresh render: True'
    """
    return (f"{results['integrator']} {results['quality']}: first render {results['first_seconds']:.2f} s, after a "
            f"{results['orbit_degrees']:g} degree orbit {results['after_orbit_seconds']:.2f} s "
            f"({100 * results['ratio']:.0f}% of the first); bit-identical to a fresh render: "
            f"{results['bit_identical_to_fresh']}")
