"""The benchmark's scenes, built from datasets_synthetic (the bench, like the demo, may import it)."""

from __future__ import annotations

from pathlib import Path

from lvox.scene import Scene


def demo(width: int = 320, height: int = 240) -> Scene:
    """The demo scene (CT head phantom in a Cornell room).

    Examples
    --------
    >>> demo(32, 24).film.width
    32
    """
    from datasets_synthetic.scenes import demo_scene_dict

    return Scene.from_dict(demo_scene_dict(width, height))


def ct_head(width: int = 256, height: int = 256) -> Scene:
    """The real head CT (``../shared/data/vhf_head_ct``, downsampled to 2 mm) under a quad light and a
    front light, seen from the front; a synthetic 160^3 head in the same light where the data is absent.

    Examples
    --------
    >>> ct_head(16, 16).volumes[0].source.kind in ("file", "generator")
    True
    """
    from datasets_synthetic.scenes import demo_scene_dict

    folder = SHARED_DATA / "vhf_head_ct"
    if folder.is_dir():
        # Patient LPS coordinates of that series: x 0..512 mm, y 0..512 mm, z 1500..1734 mm, face toward -y.
        return Scene.from_dict({
            "lvox_scene": 1, "film": {"width": width, "height": height},
            "camera": {"position": [406.0, -345.0, 1676.0], "look_at": [255.5, 255.5, 1616.5], "up": [0, 0, 1],
                       "fov_y": 32.0},
            "lights": [{"type": "quad", "corner": [105.0, -245.0, 1916.0], "edge_u": [0.0, 300.0, 0.0],
                        "edge_v": [300.0, 0.0, 0.0], "intensity": 60.0},
                       {"type": "point", "position": [255.0, -500.0, 1650.0], "intensity": 3.0e5}],
            "volumes": [{"name": "vhf_head", "source": {"kind": "file", "path": str(folder), "downsample": 2},
                         "transfer_function": "skin_and_bone"}],
        })
    d = demo_scene_dict(width, height)
    d["meshes"] = []
    d["volumes"][0]["source"]["params"] = {"size": [160, 160, 160], "spacing": [1.5, 1.5, 1.5], "supersample": 2}
    d["camera"] = {"position": [0.0, 200.0, 520.0], "look_at": [0.0, 160.0, -40.0], "up": [0, 1, 0], "fov_y": 34.0}
    return Scene.from_dict(d)


def mitsuba_shared(width: int = 64, height: int = 48) -> Scene:
    """The scene shared with Mitsuba 3: the Cornell room with a heterogeneous phantom medium whose
    transfer function is linear in HU (so both renderers see the same sigma_t and albedo field).

    Examples
    --------
    >>> mitsuba_shared(8, 6).volumes[0].transfer_function.name
    'linear'
    """
    from datasets_synthetic.scenes import demo_scene_dict

    d = demo_scene_dict(width, height)
    d["meshes"] = d["meshes"][:1]
    d["volumes"][0]["source"]["params"] = {"size": [40, 40, 40], "spacing": [5.0, 5.0, 5.0], "supersample": 2}
    d["volumes"][0]["transform"]["translate"] = [0.0, 120.0, -40.0]
    d["volumes"][0]["transfer_function"] = {
        "name": "linear", "opacity": [[-1000, 0], [1100, 1]],
        "color": [[-1000, 0.9, 0.7, 0.6], [1100, 0.95, 0.95, 0.9]], "density_scale": 0.05}
    return Scene.from_dict(d)


def _shared_data() -> Path:
    """The project's shared real scans: ``$LVOX_SHARED_DATA``, else ``../shared/data`` beside the source
    tree (an editable install) or beside the working directory (a checkout running an installed lvox)."""
    import os

    if os.environ.get("LVOX_SHARED_DATA"):
        return Path(os.environ["LVOX_SHARED_DATA"])
    for root in (Path(__file__).resolve().parents[3], Path.cwd()):
        candidate = (root / ".." / "shared" / "data").resolve()
        if candidate.is_dir():
            return candidate
    return (Path.cwd() / ".." / "shared" / "data").resolve()


SHARED_DATA = _shared_data()
BUNNY_RAW = SHARED_DATA / "stanford_bunny_ct_half" / "bunny_256x256x180_int16be.raw"

#: The terracotta of the bunny CT (HU 1100-1400) made a translucent orange shell; the scanner table
#: (HU below 400) and the padding (-2000 stored) stay empty.
TERRACOTTA = {"name": "terracotta", "opacity": [[500, 0.0], [900, 0.0], [1150, 1.0], [3000, 1.0]],
              "color": [[900, 0.85, 0.42, 0.25], [1400, 0.9, 0.55, 0.35]], "density_scale": 0.35}


def atrium_bunny(width: int = 640, height: int = 480, downsample: int = 1) -> Scene:
    """The thesis' Table 5.1 scene: the real bunny CT (``../shared/data/stanford_bunny_ct_half``)
    standing in the middle of the Sponza-like atrium (about 60 000 triangles, red banners), lit by
    the sun through the open roof. ``downsample`` 2 or 4 gives the 128- and 64-voxel bunnies.

    Examples
    --------
    >>> s = atrium_bunny(32, 24)
    >>> s.meshes[0].source.name, s.lights[0].type
    ('atrium', 'directional')
    """
    if BUNNY_RAW.is_file():
        source = {"kind": "raw", "path": str(BUNNY_RAW), "dims": [256, 256, 180], "dtype": "int16",
                  "endian": "big", "spacing": [0.675782, 0.675782, 1.0], "intercept": -1024.0,
                  "downsample": downsample}
        # The scan's -z is the bunny's up (its base at z = 176 mm): turn +z to -y, stand it on the
        # floor and centre it.
        transform = {"rotate": [90.0, 0.0, 0.0], "translate": [-82.5, 176.5, -86.5]}
    else:  # no shared data: a synthetic hollow sphere in the same place, so the bench still runs
        source = {"kind": "generator", "name": "sphere_shell",
                  "params": {"size": [96, 96, 96], "spacing": [1.5, 1.5, 1.5]}}
        transform = {"translate": [-72.0, 0.0, -72.0]}
    return Scene.from_dict({
        "lvox_scene": 1, "film": {"width": width, "height": height},
        "camera": {"position": [-400.0, 150.0, 40.0], "look_at": [0.0, 75.0, 0.0], "up": [0, 1, 0], "fov_y": 40.0},
        "lights": [{"type": "directional", "direction": [0.35, -1.0, -0.25], "intensity": 3.0,
                    "color": [1.0, 0.95, 0.88]}],
        "meshes": [{"name": "atrium", "source": {"kind": "generator", "name": "atrium"}}],
        "volumes": [{"name": "bunny", "source": source, "transform": transform, "transfer_function": TERRACOTTA}],
        "integrator": {"name": "pcbex", "settings": {"gather_samples": 128}},
        "seed": 5,
    })
