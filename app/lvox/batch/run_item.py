"""One batch item, as a worker runs it: skip it when its outputs are complete for its fingerprint,
else load the scan (under the worker's memory limit), frame it, render it (or its turntable's frames,
one point cloud for all), write the images, then the sidecar. Errors come back as a record, not an
exception, so that one bad scan never stops a batch."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

from lvox.errors import LvoxError


def orbit_camera(camera: dict, angle_deg: float) -> dict:
    """``camera`` turned by ``angle_deg`` about its look-at point, around its up axis (a turntable).

    Examples
    --------
    >>> c = orbit_camera({"position": [0, -10, 0], "look_at": [0, 0, 0], "up": [0, 0, 1]}, 90)
    >>> [round(v, 6) + 0.0 for v in c["position"]]
    [10.0, 0.0, 0.0]
    """
    eye, centre = np.asarray(camera["position"], float), np.asarray(camera["look_at"], float)
    axis = np.asarray(camera.get("up", [0.0, 0.0, 1.0]), float)
    axis /= np.linalg.norm(axis)
    v, a = eye - centre, math.radians(angle_deg)
    # Rodrigues' rotation of the eye about the up axis through the look-at point.
    turned = v * math.cos(a) + np.cross(axis, v) * math.sin(a) + axis * np.dot(axis, v) * (1 - math.cos(a))
    return {**camera, "position": (centre + turned).tolist()}


def _memory_limit_of_worker() -> int | None:
    """The Dask worker's memory limit in bytes, when running on one that has one."""
    try:
        from distributed import get_worker

        limit = get_worker().memory_manager.memory_limit
    except (ImportError, ValueError, AttributeError):
        return None
    return int(limit) if limit else None


def render_item(spec: dict) -> dict:
    """Renders one item described by ``spec`` (``name``, ``scan``, ``scene`` data, ``template`` (the
    template file: relative paths in the scene are its), ``slot`` (the index of the scan's volume),
    ``frame`` (frame the camera on that volume), ``out`` folder, ``frames`` (None, or a turntable's
    count), ``threads``, ``exposure``, ``fps``, ``video``); returns ``{"name", "status":
    done|skipped|failed, ...}``. Afterwards the process holds neither the scan nor its point cloud.

    Examples
    --------
    >>> render_item({"name": "x", "scan": "/no/such/scan", "scene": {}, "out": "/tmp"})["status"]
    'failed'
    """
    name = spec["name"]
    try:
        return _render_item(spec)
    except (LvoxError, OSError, ValueError) as e:
        return {"name": name, "scan": str(spec["scan"]), "status": "failed", "error": str(e)}
    except Exception as e:  # noqa: BLE001 - recorded in failures.json; the batch goes on
        return {"name": name, "scan": str(spec["scan"]), "status": "failed", "error": f"{type(e).__name__}: {e}"}
    finally:
        _drop_caches()


def _drop_caches() -> None:
    """Forgets the cached volumes and point clouds: the next item is another scan, and a worker that
    kept the last one would hold its memory for nothing."""
    from lvox.volume_cache import VOLUMES

    VOLUMES.clear()
    try:
        from lvox import _core

        _core.clear_point_cloud_cache()
    except (ImportError, AttributeError):
        pass


def _slot(spec: dict) -> int:
    """The index of the scan's volume in the scene: the spec's, else the volume whose source is the scan."""
    if spec.get("slot") is not None:
        return int(spec["slot"])
    scan = str(Path(spec["scan"]).resolve())
    volumes = spec["scene"].get("volumes") or []
    return next((i for i, v in enumerate(volumes) if (v.get("source") or {}).get("path") == scan), 0)


def output_options(spec: dict) -> dict:
    """What besides the scene changes an item's files: the exposure (PNGs, video) and, for a
    turntable, its video's fps (and whether there is one).

    Examples
    --------
    >>> output_options({"exposure": 1.0}), output_options({"frames": 4, "video": False, "fps": 30})
    ({'exposure': 1.0}, {'exposure': 0.0, 'video': False})
    """
    options = {"exposure": float(spec.get("exposure", 0.0))}
    if spec.get("frames"):
        options["video"] = bool(spec.get("video", True))
        if options["video"]:
            options["fps"] = spec.get("fps", 24)
    return options


def _render_item(spec: dict) -> dict:
    import lvox
    from lvox.batch.outputs import describe_inputs, finished, fingerprint, save_image, write_sidecar
    from lvox.batch.template import framed_camera
    from lvox.scene import Scene

    name, out, frames = spec["name"], Path(spec["out"]), spec.get("frames")
    template = spec.get("template")  # relative paths in the scene are the template file's
    started = time.monotonic()
    scan = Path(spec["scan"])
    if not scan.exists():
        raise LvoxError(f"{scan}: no such scan")
    data = dict(spec["scene"])
    probe = Scene.from_dict(data, path=template)
    inputs = describe_inputs(probe)  # the scan and every file of the template it reads
    print_ = fingerprint(spec["scene"], frames, inputs, output_options(spec))
    done = finished(out, name, print_)
    if done is not None:
        return {"name": name, "scan": str(scan), "status": "skipped"}
    limit = _memory_limit_of_worker()
    if limit:  # the loader's memory guard refuses a scan this worker cannot hold, with a clear error
        os.environ["LVOX_MEMORY_LIMIT"] = str(int(0.8 * limit))
    if spec.get("frame"):
        from lvox._assemble import load_volume

        slot = _slot(spec)
        volume = load_volume(probe, probe.volumes[slot], slot)
        data["camera"] = framed_camera(volume, data["camera"].get("fov_y", 40.0))
    base_camera = data["camera"]
    threads = spec.get("threads")
    exposure = float(spec.get("exposure", 0.0))
    outputs, frame_stats, timings = [], [], []
    count = frames or 1
    for k in range(count):
        if frames:
            data = {**data, "camera": orbit_camera(base_camera, 360.0 * k / frames)}
        scene = Scene.from_dict(data, path=template)
        # One seed for every frame: the noise stays put on the object while the camera turns.
        t0 = time.monotonic()
        result = lvox.render(scene, threads=threads)
        timings.append(time.monotonic() - t0)
        # The name is the file's stem whole: a dotted series UID keeps its last part.
        folder, stem = (out / name, f"frame_{k:04d}") if frames else (out, name)
        for ext in (".exr", ".png"):
            outputs.append(save_image(result, folder / f"{stem}{ext}", exposure))
        cloud = result.stats.get("point_cloud", {})
        frame_stats.append({"seconds": timings[-1], "point_cloud_reused": bool(cloud.get("point_cloud_reused")),
                            "phase_seconds": result.stats.get("phase_seconds", {})})
    video = None
    if frames and spec.get("video", True):
        from lvox.batch.video import write_video

        video = write_video([out / name / f"frame_{k:04d}.png" for k in range(frames)], out / f"{name}.mp4",
                            fps=spec.get("fps", 24))
        if video is not None:
            outputs.append({"path": str(video), "bytes": video.stat().st_size})
    elif frames:
        (out / f"{name}.mp4").unlink(missing_ok=True)  # a video of other frames, from an earlier run
    scene_final = Scene.from_dict({**data, "camera": base_camera}, path=template)
    doc = {"fingerprint": print_, "name": name, "scan": str(scan), "template": template, "inputs": inputs,
           "integrator": scene_final.integrator.name, "settings": dict(scene_final.integrator.settings),
           "seed": scene_final.seed, "camera": base_camera, "frames": frames, **output_options(spec),
           "film": {"width": scene_final.film.width, "height": scene_final.film.height},
           "timings": {"total_seconds": time.monotonic() - started, "render_seconds": timings},
           "point_cloud": result.stats.get("point_cloud", {}), "frame_stats": frame_stats if frames else None,
           "outputs": outputs}
    write_sidecar(out, name, doc)
    return {"name": name, "scan": str(scan), "status": "done", "seconds": time.monotonic() - started,
            "reused_frames": sum(f["point_cloud_reused"] for f in frame_stats)}
