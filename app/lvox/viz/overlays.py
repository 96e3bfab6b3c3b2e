"""Debug overlays of the point cloud that pcb/pcbex build, as PyVista geometry: surfels as discs
along their normals coloured by their radiance, lvoxels as points coloured by density or cached
light, octree node boxes at one depth, and the gather rays of one pixel coloured by what they hit.

The cloud comes from ``lvox._core.PointCloud`` (see :func:`build_cloud`); these functions only
turn its arrays into meshes, so they run the same in the app and in a script."""

from __future__ import annotations

import numpy as np
import pyvista as pv

#: Colours of gather rays by what they met first.
RAY_COLORS = {"surfel": (1.0, 0.8, 0.1), "cluster": (1.0, 0.2, 0.8), "lvoxel": (0.2, 0.8, 1.0),
              "nothing": (0.5, 0.5, 0.5)}


def build_cloud(scene, integrator: str = "pcbex", settings: dict | None = None, seed: int = 0):
    """Builds the point cloud of an lvox Scene for the scene's film; returns ``(cloud, assembled)``.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> s = Scene.from_dict({"lvox_scene": 1, "film": {"width": 8, "height": 6}, "camera":
    ...     {"position": [0, 0, 5], "look_at": [0, 0, 0]}, "meshes": [{"source": {"kind": "generator",
    ...     "name": "quad", "params": {"size": [2, 2]}}}], "lights": [{"type": "point", "position": [0, 0, 3],
    ...     "intensity": 1}]})
    >>> cloud, _ = build_cloud(s)
    >>> cloud.stats["surfels"] > 0
    True
    """
    from lvox import _core
    from lvox._assemble import assemble
    from lvox.integrators import validate_settings

    assembled = assemble(scene)
    merged = validate_settings(integrator, dict(settings or {}))
    cloud = _core.PointCloud(assembled.core, integrator, merged, scene.film.width, scene.film.height, seed)
    return cloud, assembled


def _display(rgb: np.ndarray) -> np.ndarray:
    """Linear radiance to displayable [0, 1] colours (Reinhard, then gamma 2.2)."""
    rgb = np.clip(np.asarray(rgb, float), 0.0, None)
    return (rgb / (1.0 + rgb)) ** (1 / 2.2)


def _subsample(n: int, max_count: int, seed: int = 0) -> np.ndarray:
    if n <= max_count:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, max_count, replace=False))


def surfel_discs(surfels: dict, max_count: int = 20000) -> pv.PolyData:
    """Discs of each surfel's radius, facing along its normal, coloured by its front radiance
    (at most ``max_count`` of them, an even random subset).

    Examples
    --------
    >>> import numpy as np
    >>> s = {"position": np.zeros((2, 3)), "normal": np.tile([0, 0, 1.0], (2, 1)), "radius": np.ones(2),
    ...      "radiance_front": np.ones((2, 3))}
    >>> surfel_discs(s).n_cells > 0
    True
    """
    idx = _subsample(len(surfels["position"]), max_count)
    pts = pv.PolyData(np.asarray(surfels["position"], float)[idx])
    pts["normal"] = np.asarray(surfels["normal"], float)[idx]
    pts["radius"] = np.asarray(surfels["radius"], float).reshape(-1)[idx]
    pts["rgb"] = (_display(np.asarray(surfels["radiance_front"])[idx]) * 255).astype(np.uint8)
    disc = pv.Disc(inner=0.0, outer=1.0, normal=(1.0, 0.0, 0.0), r_res=1, c_res=12)
    return pts.glyph(orient="normal", scale="radius", geom=disc, factor=1.0)


def lvoxel_points(lvoxels: dict, color_by: str = "density") -> pv.PolyData:
    """Lvoxel centres with their half size, coloured by optical density (mean sigma_t times the
    lvoxel's edge) or by their cached direct light.

    Examples
    --------
    >>> import numpy as np
    >>> lv = {"center": np.zeros((1, 3)), "half_size": np.ones(1), "sigma_t": np.ones((1, 3)), "light": np.ones((1, 3))}
    >>> lvoxel_points(lv)["rgb"].shape
    (1, 3)
    """
    values = lvoxel_values(lvoxels, color_by)
    pts = pv.PolyData(np.asarray(lvoxels["center"], float))
    pts["half_size"] = np.asarray(lvoxels["half_size"], float).reshape(-1)
    if color_by == "density":
        rgb = _density_rgb(values)
    else:
        rgb = _display(np.asarray(lvoxels["light"], float))
    pts["rgb"] = _to_bytes(rgb)
    return pts


#: What each lvoxel colouring shows, for its legend.
LVOXEL_LEGEND_TITLES = {"density": "lvoxel density: share of light stopped",
                        "light": "lvoxel direct light (mean RGB)"}


def lvoxel_values(lvoxels: dict, color_by: str = "density") -> np.ndarray:
    """The number each lvoxel's colour stands for: with ``density`` the share of light one lvoxel
    stops, ``1 - exp(-tau)`` with ``tau`` its mean sigma_t times its edge; with ``light`` the mean
    of its cached direct light's RGB.

    Examples
    --------
    >>> import numpy as np
    >>> lv = {"half_size": np.array([0.5]), "sigma_t": np.full((1, 3), np.log(2)), "light": [[1.0, 2.0, 3.0]]}
    >>> lvoxel_values(lv, "density").round(6).tolist(), lvoxel_values(lv, "light").tolist()
    ([0.5], [2.0])
    """
    if color_by not in ("density", "light"):
        raise ValueError(f"color_by must be 'density' or 'light', got {color_by!r}")
    if color_by == "density":
        half = np.asarray(lvoxels["half_size"], float).reshape(-1)
        tau = np.asarray(lvoxels["sigma_t"], float).reshape(-1, 3).mean(axis=1) * 2.0 * half
        return 1.0 - np.exp(-tau)
    return np.asarray(lvoxels["light"], float).reshape(-1, 3).mean(axis=1)


def lvoxel_legend(lvoxels: dict, color_by: str = "density", steps: int = 64) -> dict:
    """The legend of :func:`lvoxel_points`' colouring: ``{"title", "lo", "hi", "colors"}``, the
    smallest and largest value of :func:`lvoxel_values` and ``steps`` colours (uint8) of the values
    evenly between them, as the points show them (for ``light``, a gray light of that value).

    Examples
    --------
    >>> import numpy as np
    >>> lv = {"half_size": np.ones(2), "sigma_t": np.array([[0.0] * 3, [1e3] * 3]), "light": np.ones((2, 3))}
    >>> legend = lvoxel_legend(lv, "density", steps=2)
    >>> legend["lo"], round(legend["hi"], 6), legend["colors"].tolist()
    (0.0, 1.0, [[0, 76, 255], [255, 178, 0]])
    """
    values = lvoxel_values(lvoxels, color_by)
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if len(finite) else (0.0, 0.0)
    ramp = np.linspace(lo, hi, steps)
    rgb = _density_rgb(ramp) if color_by == "density" else _display(np.repeat(ramp[:, None], 3, axis=1))
    return {"title": LVOXEL_LEGEND_TITLES[color_by], "lo": lo, "hi": hi, "colors": _to_bytes(rgb)}


def _density_rgb(share: np.ndarray) -> np.ndarray:
    """Blue (stops nothing) through to orange (stops all light), in [0, 1]."""
    t = np.asarray(share, float)
    return np.stack([t, 0.3 + 0.4 * t, 1.0 - t], axis=-1)


def _to_bytes(rgb: np.ndarray) -> np.ndarray:
    return (np.clip(rgb, 0, 1) * 255).astype(np.uint8)


def node_boxes(nodes: dict, depth: int) -> pv.PolyData:
    """The bounding boxes of the octree nodes at ``depth``, as lines.

    Examples
    --------
    >>> import numpy as np
    >>> n = {"lower": np.zeros((2, 3)), "upper": np.ones((2, 3)), "depth": np.array([0, 1])}
    >>> node_boxes(n, 1).n_lines
    12
    """
    sel = np.asarray(nodes["depth"]).reshape(-1) == depth
    lo, hi = np.asarray(nodes["lower"], float)[sel], np.asarray(nodes["upper"], float)[sel]
    corners = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], float)
    edges = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    pts = (lo[:, None, :] + corners[None] * (hi - lo)[:, None, :]).reshape(-1, 3)
    base = (np.arange(len(lo)) * 8)[:, None, None]
    lines = (base + np.array(edges)[None]).reshape(-1, 2)
    cells = np.hstack([np.full((len(lines), 1), 2), lines]).ravel()
    return pv.PolyData(pts, lines=cells) if len(lo) else pv.PolyData()


def camera_ray(camera, x: float, y: float, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """The render camera's ray through film position (x, y) in pixels, (0, 0) the top-left corner
    (the same rule as the C++ camera).

    Examples
    --------
    >>> from lvox.scene import Camera
    >>> o, d = camera_ray(Camera(position=(0, 0, 5), look_at=(0, 0, 0)), 2, 2, 4, 4)
    >>> d.round(6).tolist()
    [0.0, 0.0, -1.0]
    """
    pos = np.asarray(camera.position, float)
    forward = np.asarray(camera.look_at, float) - pos
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(camera.up, float))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    t = np.tan(np.radians(camera.fov_y) / 2)
    sx = (2 * x / width - 1) * t * width / height
    sy = (1 - 2 * y / height) * t
    d = forward + right * sx + up * sy
    return pos, d / np.linalg.norm(d)


def gather_rays(cloud, assembled, camera, x: int, y: int, width: int, height: int, count: int = 64,
                cluster_cut: float = 0.5, seed: int = 0) -> dict:
    """The gather of film pixel (x, y): the camera ray's first surface hit, ``count`` cosine-weighted
    rays from it cast into the cloud one by one, and what each met first (``surfel``, ``cluster``,
    ``lvoxel`` or ``nothing``). Returns ``{"hit", "normal", "directions", "lengths", "kinds"}`` or
    ``{}`` when the pixel sees no surface.

    Examples
    --------
    >>> gather_rays.__name__
    'gather_rays'
    """
    origin, d = camera_ray(camera, x + 0.5, y + 0.5, width, height)
    t, _ = assembled.core.intersect(origin[None].astype(np.float32), d[None].astype(np.float32))
    s = cloud.surfels()
    if not np.isfinite(t[0]) or len(s["position"]) == 0:
        return {}
    hit = origin + d * float(t[0])
    # The geometric normal from two nearby hits would be fragile; use the surfel nearest the hit.
    nearest = int(np.argmin(np.linalg.norm(np.asarray(s["position"]) - hit, axis=1)))
    n = np.asarray(s["normal"][nearest], float)
    if np.dot(n, d) > 0:
        n = -n
    rng = np.random.default_rng(seed)
    u1, u2 = rng.random(count), rng.random(count)
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    a = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    dirs = (r * np.cos(phi))[:, None] * a + (r * np.sin(phi))[:, None] * b + np.sqrt(1 - u1)[:, None] * n
    origin_off = hit + n * 1e-3 * max(1.0, float(np.linalg.norm(hit)))
    kinds, lengths = [], []
    extent = float(np.linalg.norm(np.ptp(np.asarray(s["position"]), axis=0))) or 1.0
    for k in range(count):
        out = cloud.cast(origin_off[None].astype(np.float32), dirs[k][None].astype(np.float32), cluster_cut, False, seed)
        ts = float(out["t_surface"][0])
        if np.isfinite(ts):
            kinds.append("cluster" if out["cluster_hits"] > 0 else "surfel")
            lengths.append(ts)
        elif float(np.mean(out["transmittance"][0])) < 0.999:
            kinds.append("lvoxel")
            lengths.append(0.25 * extent)
        else:
            kinds.append("nothing")
            lengths.append(0.25 * extent)
    return {"hit": hit, "normal": n, "directions": dirs, "lengths": np.array(lengths), "kinds": kinds}


def gather_lines(gather: dict) -> pv.PolyData:
    """The rays of :func:`gather_rays` as coloured line segments.

    Examples
    --------
    >>> import numpy as np
    >>> g = {"hit": np.zeros(3), "directions": np.eye(3), "lengths": np.ones(3), "kinds": ["surfel", "lvoxel", "nothing"]}
    >>> gather_lines(g).n_lines
    3
    """
    hit = np.asarray(gather["hit"], float)
    ends = hit + np.asarray(gather["directions"]) * np.asarray(gather["lengths"])[:, None]
    n = len(ends)
    pts = np.vstack([np.repeat(hit[None], n, axis=0), ends])
    cells = np.hstack([np.full((n, 1), 2), np.arange(n)[:, None], (np.arange(n) + n)[:, None]]).ravel()
    lines = pv.PolyData(pts, lines=cells)
    lines.cell_data["rgb"] = (np.array([RAY_COLORS[k] for k in gather["kinds"]]) * 255).astype(np.uint8)
    return lines
