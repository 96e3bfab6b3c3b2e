"""``lvox bench reuse``: what a re-render after orbiting the camera, and after a colour-only edit of the
transfer function, costs in the app, against the first render of the scan. The app's session opens the
scan (the shared head CT by default) and renders it with the app's settings; the camera then orbits the
scan by a few degrees and the same render runs again: the scan read, the point cloud and its cached
light are reused, only what depends on the view is redone. Then the transfer function's colours are
tinted (its opacity kept) and it renders once more: the lvoxels keep their boxes and direct light and
re-derive only their sigma_s. Wall times as the app waits for them (reading the scan included), medians
of several repeats, and checks that each re-render equals a fresh render of its scene bit for bit."""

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


def tinted(tf, factors=(1.0, 0.85, 0.7)):
    """``tf`` with its colour points' albedo scaled per channel (a warmer tint), its opacity kept.

    Examples
    --------
    >>> from lvox.transfer import preset
    >>> t = tinted(preset("bone"))
    >>> t.opacity == preset("bone").opacity and t.color != preset("bone").color
    True
    """
    color = [(hu, r * factors[0], g * factors[1], b * factors[2]) for hu, r, g, b in tf.color]
    return tf.model_copy(update={"color": color, "name": f"{tf.name} (tinted)"})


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
    session.set_transfer_function(tinted(session.transfer_function))
    third_scene = session.to_scene()
    settings = session.render.settings()
    def timed(scene, into):
        start = time.perf_counter()
        result = render(scene, integrator, seed=1, **settings)
        into.append(time.perf_counter() - start)
        return result

    def fresh(scene):
        _core.clear_point_cloud_cache()
        return render(scene, integrator, seed=1, **settings)

    firsts, seconds, thirds, phases = [], [], [], {}
    for _ in range(repeats):
        VOLUMES.clear()
        _core.clear_point_cloud_cache()
        a, b, c = timed(first_scene, firsts), timed(second_scene, seconds), timed(third_scene, thirds)
        phases = {"first": a.stats["phase_seconds"], "after_orbit": b.stats["phase_seconds"],
                  "after_recolour": c.stats["phase_seconds"]}
    fresh_orbit, fresh_tinted = fresh(second_scene), fresh(third_scene)
    first = statistics.median(firsts)
    cloud = c.stats.get("point_cloud", {})
    results = {"scan": str(path), "integrator": integrator, "quality": quality, "settings": settings,
               "size": list(size), "orbit_degrees": degrees, "repeats": repeats,
               "first_seconds": first, "after_orbit_seconds": statistics.median(seconds),
               "ratio": statistics.median(seconds) / first, "phases": phases,
               "reused_cloud": bool(b.stats.get("point_cloud", {}).get("point_cloud_reused")),
               "bit_identical_to_fresh": bool(np.array_equal(b.image, fresh_orbit.image)),
               "after_recolour_seconds": statistics.median(thirds),
               "recolour_ratio": statistics.median(thirds) / first,
               "recoloured_cloud": bool(cloud.get("point_cloud_recoloured") or cloud.get("point_cloud_reused")),
               "recolour_bit_identical_to_fresh": bool(np.array_equal(c.image, fresh_tinted.image))}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "reuse.json", json.dumps(results, indent=2) + "\n")
    return results


def summary(results: dict) -> str:
    """One line for the terminal.

    Examples
    --------
    >>> summary({"integrator": "pcbex", "quality": "final", "first_seconds": 2.0, "after_orbit_seconds": 0.5,
    ...          "ratio": 0.25, "bit_identical_to_fresh": True, "orbit_degrees": 15.0,
    ...          "after_recolour_seconds": 1.0, "recolour_ratio": 0.5, "recolour_bit_identical_to_fresh": True})
    'pcbex final: first render 2.00 s, after a 15 degree orbit 0.50 s (25% of the first), after a colour edit 1.00 s (50%); bit-identical to fresh renders: True'
    """
    same = results["bit_identical_to_fresh"] and results["recolour_bit_identical_to_fresh"]
    return (f"{results['integrator']} {results['quality']}: first render {results['first_seconds']:.2f} s, after a "
            f"{results['orbit_degrees']:g} degree orbit {results['after_orbit_seconds']:.2f} s "
            f"({100 * results['ratio']:.0f}% of the first), after a colour edit {results['after_recolour_seconds']:.2f} s "
            f"({100 * results['recolour_ratio']:.0f}%); bit-identical to fresh renders: {same}")
