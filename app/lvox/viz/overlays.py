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
    return _box_lines(np.asarray(nodes["lower"], float)[sel], np.asarray(nodes["upper"], float)[sel])


def _box_lines(lo: np.ndarray, hi: np.ndarray) -> pv.PolyData:
    """The 12 edges of each axis-aligned box (lo[i], hi[i]) as line cells, box i's edges 12i..12i+11."""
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


def _frame(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors that make (a, b, n) an orthonormal frame about unit ``n`` (the core's rule)."""
    a = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    return a, np.cross(n, a)


def _cast_one(cloud, point, direction, cut: float, near_field: bool, seed: int) -> tuple[str, float, dict]:
    """One gather ray cast into the cloud (one a call: ``cluster_hits`` counts the whole call) and what it
    met first: ``(kind, t_surface, out)``, kind ``cluster`` or ``surfel`` when a surface ended it (at
    ``t_surface``), else ``lvoxel`` when media dimmed it or ``nothing`` (``t_surface`` inf)."""
    out = cloud.cast(np.asarray(point, np.float32)[None], np.asarray(direction, np.float32)[None], cut, near_field,
                     seed)
    ts = float(out["t_surface"][0])
    if np.isfinite(ts):
        return ("cluster" if out["cluster_hits"] > 0 else "surfel"), ts, out
    return ("lvoxel" if float(np.mean(out["transmittance"][0])) < 0.999 else "nothing"), ts, out


def gather_rays(cloud, assembled, camera, x: int, y: int, width: int, height: int, count: int = 64,
                cluster_cut: float = 0.5, seed: int = 0) -> dict:
    """The gather of film pixel (x, y): the camera ray's first surface hit, ``count`` cosine-weighted
    rays from it cast into the cloud one by one (``cluster_cut`` a solid angle [sr]), and what each met
    first (``surfel``, ``cluster``, ``lvoxel`` or ``nothing``). Returns ``{"hit", "normal",
    "directions", "lengths", "kinds"}`` or ``{}`` when the pixel sees no surface.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> s = Scene.from_dict({"lvox_scene": 1, "film": {"width": 8, "height": 6}, "camera":
    ...     {"position": [0, 0, 5], "look_at": [0, 0, 0]}, "meshes": [{"source": {"kind": "generator",
    ...     "name": "quad", "params": {"size": [2, 2]}}, "transform": {"rotate": [90, 0, 0]}}],
    ...     "lights": [{"type": "point", "position": [0, 0, 3], "intensity": 1}]})
    >>> cloud, a = build_cloud(s)
    >>> g = gather_rays(cloud, a, s.camera, 4, 3, 8, 6, count=8)
    >>> abs(round(float(g["hit"][2]), 3)), g["normal"].round(3).tolist(), len(g["kinds"])
    (0.0, [0.0, 0.0, 1.0], 8)
    >>> gather_rays(cloud, a, s.camera, 0, 0, 8, 6)  # a corner misses the quad
    {}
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
    a, b = _frame(n)
    dirs = (r * np.cos(phi))[:, None] * a + (r * np.sin(phi))[:, None] * b + np.sqrt(1 - u1)[:, None] * n
    origin_off = hit + n * 1e-3 * max(1.0, float(np.linalg.norm(hit)))
    kinds, lengths = [], []
    extent = float(np.linalg.norm(np.ptp(np.asarray(s["position"]), axis=0))) or 1.0
    for k in range(count):
        kind, ts, _ = _cast_one(cloud, origin_off, dirs[k], cluster_cut, False, seed)
        kinds.append(kind)
        lengths.append(ts if np.isfinite(ts) else 0.25 * extent)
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


# ----------------------------------------------------------------------------- camera rays in media
# A CT scan is mostly a medium with no triangle and no surfel: what a pixel shows is the in-scattered
# light gathered along its camera ray's march. These functions lay that march out for a debug view.

#: The camera-ray march settings of pcb/pcbex (the renderer's own defaults; a scene's settings override them).
MARCH_SETTINGS = ("step_size", "optical_step")


def _ray_boxes(origin, direction, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Slab test of one ray against boxes (lo[i], hi[i]): the entry and exit distances (entry > exit: missed)."""
    o, d = np.asarray(origin, float), np.asarray(direction, float)
    lo, hi = np.atleast_2d(np.asarray(lo, float)), np.atleast_2d(np.asarray(hi, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo - o) / d, (hi - o) / d
    near, far = np.minimum(ta, tb), np.maximum(ta, tb)
    # An axis the ray runs parallel to: all of t if the origin lies between the planes, none of it if not.
    flat = d == 0
    inside = (o >= lo) & (o <= hi)
    near = np.where(flat, np.where(inside, -np.inf, np.inf), near)
    far = np.where(flat, np.where(inside, np.inf, -np.inf), far)
    return near.max(axis=1), far.min(axis=1)


def medium_march(core, origin, direction, t_max: float = np.inf, step_size: float = 0.5,
                 optical_step: float = 2.0, jitter: float = 0.5, max_steps: int = 4096) -> dict:
    """The march of a ray through the media of core scene ``core`` up to ``t_max`` (its first
    surface), laid out step by step: the steps the renderer's camera march takes (pcb, pcbex and
    direct run the same ``march_camera_ray``), as ``core.camera_march`` reports them.

    The renderer steps each piece of constant majorant (``core.majorant_pieces``; empty space
    skipped) in equal steps no longer than ``step_size`` voxels of the scene's smallest voxel and
    no thicker than ``optical_step`` of that piece's majorant, and samples every step once at
    ``t_start + jitter dt`` (one jitter per ray; the renderer draws it, this uses ``jitter``, the
    middle by default). A step where that sample has no extinction does nothing; the others are
    listed here: ``sigma_t`` and ``albedo`` (N, 3) at the sample, ``weight = T (1 - exp(-sigma_t
    dt))`` (N, 3) with T the camera's transmittance to the step's start (the renderer's per-step
    weight: the share of the pixel's light the step can scatter, times its albedo), ``wmax`` (N,)
    ``max(weight * albedo)`` (what the renderer's Russian roulette and gather weigh) and
    ``transmittance`` (N, 3) the camera's transmittance to the sample point.

    Returns ``{"origin", "direction", "segments", "pieces", "t", "t_start", "dt", "positions",
    "sigma_t", "albedo", "transmittance", "weight", "wmax", "steps_taken", "depth", "truncated"}``:
    ``segments`` the pieces' (t0, t1), ``pieces`` (K, 3) with their majorant, ``t`` the samples,
    ``steps_taken`` all the steps the march took (lit or not), ``depth`` where the largest channel of
    the transmittance first fell under 1/2 (the renderer's depth AOV; None: never) and
    ``truncated`` whether more than ``max_steps`` steps were lit (only the first are listed).

    Examples
    --------
    >>> from lvox._assemble import assemble
    >>> from lvox.scene import Scene
    >>> box = {"kind": "generator", "name": "homogeneous_box", "params": {"size": [4, 4, 4], "hu": 100}}
    >>> tf = {"opacity": [[-1000, 0], [0, 1]], "color": [[0, 1, 1, 1]], "density_scale": 0.5}
    >>> a = assemble(Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 10], "look_at": [0, 0, 0]},
    ...                               "volumes": [{"source": box, "transfer_function": tf}]}))
    >>> m = medium_march(a.core, [0, 0, 10], [0, 0, -1])
    >>> m["segments"], len(m["t"]), m["t"][:2].tolist(), m["truncated"]
    ([(8.0, 12.0)], 8, [8.25, 8.75], False)
    >>> bool(np.allclose(m["transmittance"][:, 0], np.exp(-0.5 * (m["t"] - 8.0)), rtol=1e-4))
    True
    """
    o, d = np.asarray(origin, float), np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    c = core.camera_march(o.tolist(), d.tolist(), float(t_max), float(step_size), float(optical_step), float(jitter))
    n = len(c["t"])
    keep = slice(0, min(n, int(max_steps)))
    t_start, t, dt = (np.asarray(c[k], float)[keep] for k in ("t_start", "t", "dt"))
    sigma_t, albedo = np.asarray(c["sigma_t"], float)[keep], np.asarray(c["albedo"], float)[keep]
    T_before = np.asarray(c["T_before"], float)[keep]
    pieces = np.asarray(c["pieces"], float).reshape(-1, 3)
    return {"origin": o, "direction": d, "segments": [(float(a), float(b)) for a, b, _ in pieces], "pieces": pieces,
            "t": t, "t_start": t_start, "dt": dt, "positions": o + d * t[:, None], "sigma_t": sigma_t,
            "albedo": albedo,
            # exact at the sample for a step of constant sigma_t
            "transmittance": T_before * np.exp(-sigma_t * ((t - t_start)[:, None])),
            "weight": np.asarray(c["weight"], float)[keep], "wmax": np.asarray(c["wmax"], float)[keep],
            "steps_taken": int(c["steps_taken"]), "depth": c["depth"], "truncated": n > int(max_steps)}


def march_settings(scene) -> dict:
    """The camera-ray march settings (``step_size`` in voxels, ``optical_step``) that render ``scene``:
    its integrator's when it names them, else the pcbex defaults.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> s = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]},
    ...                      "integrator": {"name": "pcbex", "settings": {"step_size": 1.0}}})
    >>> march_settings(s)
    {'step_size': 1.0, 'optical_step': 2.0}
    """
    from lvox.integrators import integrator_settings

    specs = integrator_settings("pcbex")
    # The scene's own values where its integrator marches the same way (has these settings); else pcbex's.
    marches = all(k in integrator_settings(scene.integrator.name) for k in MARCH_SETTINGS)
    own = dict(scene.integrator.settings) if marches else {}
    return {k: float(own.get(k, specs[k]["default"])) for k in MARCH_SETTINGS}


#: The settings of pcbex's light in media that the gather overlay follows.
GATHER_SETTINGS = ("cluster_cut", "volume_gather_samples", "volume_indirect", "volume_estimator",
                   "lvoxel_max_optical_size")


def gather_settings(scene) -> dict:
    """The settings of :data:`GATHER_SETTINGS` that render ``scene``: each its integrator's where it has
    that setting (named or by default), else pcbex's default; with ``integrator`` the scene's integrator.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> s = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]},
    ...                      "integrator": {"name": "pcbex", "settings": {"cluster_cut": 0.25}}})
    >>> g = gather_settings(s)
    >>> g["cluster_cut"], g["volume_indirect"], g["integrator"]
    (0.25, 'cache', 'pcbex')
    """
    from lvox.integrators import integrator_settings

    pcbex, own_specs = integrator_settings("pcbex"), integrator_settings(scene.integrator.name)
    own = dict(scene.integrator.settings)
    out = {}
    for k in GATHER_SETTINGS:
        if k in own_specs:
            out[k] = own.get(k, own_specs[k]["default"])
        else:
            out[k] = pcbex[k]["default"]
    out["integrator"] = scene.integrator.name
    return out


def camera_medium_march(assembled, scene, x: int, y: int) -> dict:
    """:func:`medium_march` of the camera ray through the centre of film pixel (x, y), up to its
    first triangle, with the scene's march settings. Adds ``t_surface`` (inf: no triangle),
    ``settings`` (:func:`gather_settings`, for :func:`medium_gather_rays`) and ``sees_medium``: true
    when some step has extinction and the medium is what the pixel shows, i.e. there is no triangle
    or the medium takes the largest channel of the transmittance under 1/2 in front of it (the
    renderer's depth rule).

    Examples
    --------
    >>> from lvox._assemble import assemble
    >>> from lvox.scene import Scene
    >>> s = Scene.from_dict({"lvox_scene": 1, "film": {"width": 5, "height": 5}, "camera":
    ...     {"position": [0, 0, 5], "look_at": [0, 0, 0]}, "meshes": [{"source": {"kind": "generator", "name": "quad",
    ...     "params": {"size": [2, 2]}}, "transform": {"rotate": [90, 0, 0]}}]})
    >>> m = camera_medium_march(assemble(s), s, 2, 2)
    >>> round(float(m["t_surface"]), 3), m["sees_medium"]
    (5.0, False)
    """
    origin, d = camera_ray(scene.camera, x + 0.5, y + 0.5, scene.film.width, scene.film.height)
    t_hit, _ = assembled.core.intersect(origin[None].astype(np.float32), d[None].astype(np.float32))
    t_surface = float(t_hit[0])
    march = medium_march(assembled.core, origin, d, t_surface, **march_settings(scene))
    extinct = len(march["t"]) > 0 and float(march["sigma_t"].max()) > 0.0
    march["t_surface"] = t_surface
    march["settings"] = gather_settings(scene)
    march["sees_medium"] = bool(extinct and (not np.isfinite(t_surface) or march["depth"] is not None))
    return march


def brightest_step(march: dict) -> int:
    """The index of the march step that can scatter the most of the pixel's light: the largest
    ``wmax = max(weight * albedo)`` (the renderer's weight of a step's light).

    Examples
    --------
    >>> brightest_step({"wmax": np.array([0.1, 0.3, 0.2])})
    1
    """
    if len(march["wmax"]) == 0:
        raise ValueError("the march has no steps")
    return int(np.argmax(march["wmax"]))


def phase_g_at(scene, assembled, point) -> float:
    """The Henyey-Greenstein ``g`` of the first of the scene's volumes whose box holds ``point`` (0 if none):
    ``Scene.phase_g``, the volume's own or its transfer function's.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> from lvox._assemble import assemble
    >>> s = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 50], "look_at": [0, 0, 0]}, "volumes":
    ...     [{"source": {"kind": "generator", "name": "homogeneous_box"}, "phase_g": 0.3}]})
    >>> phase_g_at(s, assemble(s), [0, 0, 0]), phase_g_at(s, assemble(s), [0, 0, 40])
    (0.3, 0.0)
    """
    from lvox._assemble import volume_transfer_function

    p = np.asarray(point, float)
    for i, (entry, vol) in enumerate(zip(scene.volumes, assembled.volumes)):
        lo, hi = vol.world_bounds()
        if np.all(p >= lo) and np.all(p <= hi):
            # The entry's, else that of the transfer function the renderer classified it by, else 0.
            return scene.phase_g(entry, volume_transfer_function(scene, entry, vol, i))
    return 0.0


def passed_lvoxels(lvoxels: dict, origin, direction, t0: float, t1: float) -> np.ndarray:
    """Indices of the lvoxels whose boxes (``center`` +- ``half_size``) the ray ``origin + t direction``
    crosses for some t in [t0, t1], in the order the ray enters them.

    Examples
    --------
    >>> lv = {"center": np.array([[0.0, 0, 0], [3.0, 0, 0], [0, 5.0, 0]]), "half_size": np.ones(3)}
    >>> passed_lvoxels(lv, [-5, 0, 0], [1, 0, 0], 0, 100).tolist()
    [0, 1]
    >>> passed_lvoxels(lv, [-5, 0, 0], [1, 0, 0], 0, 2).tolist()
    []
    """
    center = np.asarray(lvoxels["center"], float).reshape(-1, 3)
    if len(center) == 0:
        return np.zeros(0, int)
    half = np.asarray(lvoxels["half_size"], float).reshape(-1, 1)
    near, far = _ray_boxes(origin, direction, center - half, center + half)
    near, far = np.maximum(near, t0), np.minimum(far, t1)
    hit = np.flatnonzero(near <= far)
    return hit[np.argsort(near[hit], kind="stable")]


def _sample_hg(forward: np.ndarray, g: float, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Directions about ``forward`` drawn from the Henyey-Greenstein phase function (the core's sample_hg)."""
    if abs(g) < 1e-3:
        cos_theta = 1.0 - 2.0 * u1
    else:
        s = (1.0 - g * g) / (1.0 - g + 2.0 * g * u1)
        cos_theta = (1.0 + g * g - s * s) / (2.0 * g)
    cos_theta = np.clip(cos_theta, -1.0, 1.0)
    sin_theta = np.sqrt(np.maximum(0.0, 1.0 - cos_theta ** 2))
    phi = 2.0 * np.pi * u2
    a, b = _frame(np.asarray(forward, float))
    return ((sin_theta * np.cos(phi))[:, None] * a + (sin_theta * np.sin(phi))[:, None] * b
            + cos_theta[:, None] * forward)


def lvoxel_holding(lvoxels: dict, point) -> int | None:
    """The index of the (smallest) lvoxel whose box holds ``point``, or None.

    Examples
    --------
    >>> lv = {"center": np.array([[0.0, 0, 0], [0.5, 0, 0]]), "half_size": np.array([1.0, 0.25])}
    >>> lvoxel_holding(lv, [0.6, 0, 0]), lvoxel_holding(lv, [0, 0.9, 0]), lvoxel_holding(lv, [3, 0, 0])
    (1, 0, None)
    """
    center = np.asarray(lvoxels["center"], float).reshape(-1, 3)
    half = np.asarray(lvoxels["half_size"], float).reshape(-1)
    inside = np.flatnonzero(np.all(np.abs(center - np.asarray(point, float)) <= half[:, None], axis=1))
    return int(inside[np.argmin(half[inside])]) if len(inside) else None


def medium_gather_rays(cloud, march: dict, step: int | None = None, count: int = 64, phase_g: float = 0.0,
                       cluster_cut: float | None = None, seed: int = 0) -> dict:
    """The in-scattered light of one march step (``step``, default :func:`brightest_step`) as pcbex
    gets it, shown by ``count`` gather rays cast into the cloud (near field on), each coloured by
    what it met first: ``surfel`` or ``cluster`` (a surface ended it), ``lvoxel`` (only media dimmed
    it) or ``nothing``. Rays end at their surface or where they leave the cloud's box.

    The settings are the march's (``march["settings"]``, see :func:`camera_medium_march`; pcbex's
    defaults without them); ``cluster_cut`` overrides that setting (the renderer's, not a solid angle).
    Which gather is shown follows the renderer (``light_in_medium``): with pcbex's indirect cache
    (``volume_indirect`` ``cache``) and an isotropic phase (``|phase_g|`` < 1e-3) it does not gather
    at the step but reads the cached light of the lvoxel there (``mode`` ``cache``; unless that
    lvoxel is optically thicker than ``lvoxel_max_optical_size``), which was gathered over the whole
    sphere from that lvoxel's centre with a cut of ``cluster_cut 4 pi / (8 volume_gather_samples)``
    sr: the rays then start at that centre. Otherwise (``mode`` ``gather``) it casts
    ``volume_gather_samples`` rays a step drawn from the phase function about the camera ray, with
    the cut ``cluster_cut 4 pi / (8 volume_gather_samples)`` sr; the rays start at the step's point.
    Where the cache applies but no lvoxel holds the step (``mode`` ``none``) the renderer adds no
    indirect light there. ``note`` says which, in words.

    Returns ``{"hit" (where the rays start), "step", "mode", "lvoxel" (the cache's lvoxel or None),
    "cut" [sr], "note", "directions", "lengths", "kinds", "radiance" (count, 3), "transmittance"
    (count, 3)}``, the radiance and transmittance being what the cast reports.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> box = {"kind": "generator", "name": "homogeneous_box", "params": {"size": [8, 8, 8], "hu": 100}}
    >>> tf = {"opacity": [[-1000, 0], [0, 1]], "color": [[0, 0.8, 0.8, 0.8]], "density_scale": 0.2}
    >>> s = Scene.from_dict({"lvox_scene": 1, "film": {"width": 8, "height": 6}, "camera": {"position": [0, 0, 20],
    ...     "look_at": [0, 0, 0], "fov_y": 20}, "volumes": [{"source": box, "transfer_function": tf}],
    ...     "lights": [{"type": "point", "position": [0, 0, 15], "intensity": 50}]})
    >>> cloud, a = build_cloud(s)
    >>> m = camera_medium_march(a, s, 4, 3)
    >>> g = medium_gather_rays(cloud, m, count=8)
    >>> g["mode"], g["step"], round(g["cut"], 4), len(g["kinds"])
    ('cache', 0, 0.7854, 8)
    >>> g["note"].startswith(f"the renderer reads lvoxel {g['lvoxel']}'s cached light here")
    True
    >>> medium_gather_rays(cloud, m, count=8, phase_g=0.5)["mode"]  # anisotropic: gathered per step
    'gather'
    """
    from lvox.integrators import integrator_settings

    index = brightest_step(march) if step is None else int(step)
    if not 0 <= index < len(march["t"]):
        raise IndexError(f"step {index} is not one of the march's {len(march['t'])} steps")
    settings = dict(march.get("settings") or {})
    specs = integrator_settings("pcbex")
    for k in GATHER_SETTINGS:
        settings.setdefault(k, specs[k]["default"])
    if cluster_cut is not None:
        settings["cluster_cut"] = float(cluster_cut)
    n = int(settings["volume_gather_samples"])
    point = np.asarray(march["positions"][index], float)
    mode, lvoxel, forward, g = "gather", None, np.asarray(march["direction"], float), float(phase_g)
    cut = float(settings["cluster_cut"]) * 4.0 * np.pi / (8 * n)  # pcb.cpp gather_volume
    note = (f"the renderer gathers {n} ray(s) a camera sample here (phase g={g:.2f}); these rays show what such a "
            "gather meets")
    if settings["volume_indirect"] == "cache" and abs(g) < 1e-3:
        lv = cloud.lvoxels()
        i = lvoxel_holding(lv, point)
        thin = i is None or (float(np.max(lv["sigma_t"][i])) * 2.0 * float(lv["half_size"][i])
                             <= float(settings["lvoxel_max_optical_size"]))
        if i is None:
            mode = "none"
            note = ("no lvoxel holds this step: the renderer adds no indirect light here; these rays show what a "
                    "gather from the step would meet")
        elif not thin:
            note = (f"lvoxel {i} here is optically thicker than lvoxel_max_optical_size: the renderer gathers "
                    f"{n} ray(s) a camera sample at the step rather than read its cache; these rays show what such a "
                    "gather meets")
        else:
            mode, lvoxel = "cache", i
            point = np.asarray(lv["center"][i], float)
            forward = np.array([0.0, 0.0, 1.0])
            # pcb.cpp lvoxel_indirect: nz x nphi of 8 n stratified directions over the sphere.
            nz = max(1, int(np.sqrt(8 * n / 2.0)))
            nphi = max(1, 8 * n // nz)
            cut = float(settings["cluster_cut"]) * 4.0 * np.pi / (nz * nphi)
            note = (f"the renderer reads lvoxel {i}'s cached light here; these rays show what that cache gathered "
                    f"from its centre ({nz * nphi} rays, isotropic)")
    rng = np.random.default_rng(seed)
    dirs = _sample_hg(forward, g if mode == "gather" else 0.0, rng.random(count), rng.random(count))
    nodes = cloud.nodes()
    root = np.asarray(nodes["depth"]).reshape(-1) == 0
    kinds, lengths, radiance, trans = [], [], [], []
    for k in range(count):
        kind, ts, out = _cast_one(cloud, point, dirs[k], cut, True, seed)
        kinds.append(kind)
        radiance.append(out["radiance"][0])
        trans.append(out["transmittance"][0])
        if np.isfinite(ts):
            lengths.append(ts)
            continue
        exit_t = 0.0
        if root.any():
            _, far = _ray_boxes(point, dirs[k], nodes["lower"][root], nodes["upper"][root])
            exit_t = float(far.max())
        lengths.append(exit_t if np.isfinite(exit_t) and exit_t > 0 else 1.0)
    return {"hit": point, "step": index, "mode": mode, "lvoxel": lvoxel, "cut": cut, "note": note,
            "directions": dirs, "lengths": np.array(lengths), "kinds": kinds,
            "radiance": np.array(radiance, float).reshape(-1, 3), "transmittance": np.array(trans, float).reshape(-1, 3)}


def march_colors(march: dict) -> np.ndarray:
    """The colours (uint8 RGB) of the march steps: the share of the camera's light stopped before
    each step, ``1 - T``, on the lvoxel density ramp (blue: nothing stopped yet, orange: all).

    Examples
    --------
    >>> march_colors({"transmittance": np.array([[1.0] * 3, [0.0] * 3])}).tolist()
    [[0, 76, 255], [255, 178, 0]]
    """
    stopped = 1.0 - np.asarray(march["transmittance"], float).reshape(-1, 3).mean(axis=1)
    return _to_bytes(_density_rgb(stopped))


def medium_overlay(march: dict, lvoxels: dict | None = None, passed=(), gather: dict | None = None) -> pv.PolyData:
    """One mesh of a camera ray in a medium: the ray across the medium (a white line), its march
    steps as vertices coloured by :func:`march_colors`, the passed lvoxels' boxes (indices
    ``passed`` into ``lvoxels``) as wireframes coloured by their density, and the gather rays of
    :func:`medium_gather_rays` coloured by kind (:data:`RAY_COLORS`). Colours are the cell array ``rgb``.

    Examples
    --------
    >>> m = {"origin": np.zeros(3), "direction": np.array([0, 0, 1.0]), "segments": [(1.0, 3.0)],
    ...      "positions": np.array([[0, 0, 1.5], [0, 0, 2.5]]), "transmittance": np.array([[0.8] * 3, [0.5] * 3])}
    >>> lv = {"center": np.array([[0, 0, 2.0]]), "half_size": np.ones(1), "sigma_t": np.ones((1, 3))}
    >>> mesh = medium_overlay(m, lv, [0])
    >>> mesh.n_verts, mesh.n_lines, mesh.cell_data["rgb"].shape
    (2, 13, (15, 3))
    """
    parts = []
    o, d = np.asarray(march["origin"], float), np.asarray(march["direction"], float)
    if march["segments"]:
        t0, t1 = march["segments"][0][0], march["segments"][-1][1]
        ray = pv.Line(o + d * t0, o + d * t1)
        ray.cell_data["rgb"] = np.full((ray.n_cells, 3), 255, np.uint8)
        parts.append(ray)
    if len(march["positions"]):
        steps = pv.PolyData(np.asarray(march["positions"], float))
        steps.cell_data["rgb"] = march_colors(march)
        parts.append(steps)
    passed = np.asarray(passed, int)
    if lvoxels is not None and len(passed):
        center = np.asarray(lvoxels["center"], float)[passed]
        half = np.asarray(lvoxels["half_size"], float).reshape(-1)[passed][:, None]
        boxes = _box_lines(center - half, center + half)
        share = lvoxel_values({k: np.asarray(v)[passed] for k, v in lvoxels.items() if k in ("half_size", "sigma_t")})
        boxes.cell_data["rgb"] = np.repeat(_to_bytes(_density_rgb(share)), 12, axis=0)
        parts.append(boxes)
    if gather:
        parts.append(gather_lines(gather))
    if not parts:
        return pv.PolyData()
    return pv.merge(parts) if len(parts) > 1 else parts[0]
