"""The benchmark's scenes, built from datasets_synthetic (the bench, like the demo, may import it)."""

from __future__ import annotations

import os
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


def ct_head(width: int = 256, height: int = 256, *, stand_in: bool = False) -> Scene:
    """The real head CT (``vhf_head_ct`` of the shared data, downsampled to 2 mm) under a quad light and a
    front light, seen from the front.

    Where the scan is missing this raises :class:`~lvox.errors.MissingDataError`, unless ``stand_in``
    asks for a synthetic 160^3 head phantom in the same light instead (its volume is then named
    ``head-phantom-stand-in``, so no result is taken for the real scan's).

    Examples
    --------
    >>> ct_head(16, 16, stand_in=True).volumes[0].source.kind in ("file", "generator")
    True
    """
    from datasets_synthetic.scenes import demo_scene_dict

    folder = find_scan(HEAD_CT, stand_in=stand_in)
    if folder is not None:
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
    d["volumes"][0]["name"] = "head-phantom-stand-in"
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


def shared_data_candidates() -> list[Path]:
    """Where the shared real scans are looked for, in order: ``$LVOX_SHARED_DATA`` when set (and then
    only there), else ``../shared/data`` beside the source tree (an editable install) and beside the
    working directory (a checkout running an installed lvox).

    Examples
    --------
    >>> all(p.name == "data" for p in shared_data_candidates()) or "LVOX_SHARED_DATA" in os.environ
    True
    """
    if os.environ.get("LVOX_SHARED_DATA"):
        return [Path(os.environ["LVOX_SHARED_DATA"]).expanduser().resolve()]
    roots = (Path(__file__).resolve().parents[3], Path.cwd())
    return list(dict.fromkeys((root / ".." / "shared" / "data").resolve() for root in roots))


def shared_data() -> Path:
    """The folder of the shared real scans: the first of :func:`shared_data_candidates` that exists
    (the first one when none does). Read again at every call, so ``LVOX_SHARED_DATA`` set later counts.

    Examples
    --------
    >>> shared_data().name == "data" or "LVOX_SHARED_DATA" in os.environ
    True
    """
    candidates = shared_data_candidates()
    return next((c for c in candidates if c.is_dir()), candidates[0])


#: The shared scans the bench names, relative to :func:`shared_data`.
HEAD_CT = "vhf_head_ct"
BUNNY_CT = "stanford_bunny_ct_half/bunny_256x256x180_int16be.raw"


def find_scan(relative: str, *, stand_in: bool = False) -> Path | None:
    """The path of a shared scan, or None when it is missing and ``stand_in`` allows a synthetic stand-in.

    A missing scan without ``stand_in`` is a :class:`~lvox.errors.MissingDataError` that says where
    lvox looked and how to point it elsewhere: a benchmark never swaps its data silently.

    Examples
    --------
    >>> find_scan("no/such/scan.raw", stand_in=True) is None
    True
    >>> find_scan("no/such/scan.raw")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    lvox.errors.MissingDataError: the shared scan no/such/scan.raw is not in ...
    """
    from lvox.errors import MissingDataError

    for folder in shared_data_candidates():
        if (folder / relative).exists():
            return folder / relative
    if stand_in:
        return None
    looked = " nor in ".join(str(c) for c in shared_data_candidates())
    raise MissingDataError(
        f"the shared scan {relative} is not in {looked}; set LVOX_SHARED_DATA to the folder that holds "
        f"{relative.split('/')[0]}/ (see ../shared/data/README.md), or ask for a synthetic stand-in "
        "explicitly (lvox bench --stand-in, or stand_in=True), which the results then name as such")


def has_scan(relative: str) -> bool:
    """Whether a shared scan is present (see :func:`find_scan`).

    Examples
    --------
    >>> has_scan("no/such/scan.raw")
    False
    """
    return find_scan(relative, stand_in=True) is not None


def head_alone(width: int = 320, height: int = 240, *, tf: str = "bone", downsample: int = 2,
               stand_in: bool = False) -> Scene:
    """The head CT alone, as the app frames a scan it opens (camera in front, the app's sun and dark
    background, no meshes): the everyday case of a CT viewer. ``tf`` is a preset name (bone, skin, ...).

    Raises :class:`~lvox.errors.MissingDataError` when the scan is missing, unless ``stand_in`` (then the
    synthetic head phantom, named ``head-phantom-stand-in``).

    Examples
    --------
    >>> head_alone(16, 12, tf="skin", stand_in=True).volumes[0].transfer_function
    'skin'
    """
    from lvox.io.load import load
    from lvox.model.session import scene_around_volume

    folder = find_scan(HEAD_CT, stand_in=stand_in)
    if folder is not None:
        source = {"kind": "file", "path": str(folder), "downsample": downsample}
        volume, name = load(folder, downsample=downsample), "head"
    else:
        from lvox.generators import generate

        params = {"size": [128, 128, 112], "spacing": [1.5, 1.5, 1.5]}
        source = {"kind": "generator", "name": "shepp_logan_head", "params": params}
        volume, name = generate("shepp_logan_head", params), "head-phantom-stand-in"
    d = scene_around_volume(source, volume, name=name, tf=tf).to_dict()
    d["film"] = {"width": width, "height": height}
    return Scene.from_dict(d)


#: The terracotta of the bunny CT (HU 1100-1400) made a translucent orange shell; the scanner table
#: (HU below 400) and the padding (-2000 stored) stay empty.
TERRACOTTA = {"name": "terracotta", "opacity": [[500, 0.0], [900, 0.0], [1150, 1.0], [3000, 1.0]],
              "color": [[900, 0.85, 0.42, 0.25], [1400, 0.9, 0.55, 0.35]], "density_scale": 0.35}


def atrium_bunny(width: int = 640, height: int = 480, downsample: int = 1, *, stand_in: bool = False) -> Scene:
    """The thesis' Table 5.1 scene: the real bunny CT (``stanford_bunny_ct_half`` of the shared data)
    standing in the middle of the Sponza-like atrium (about 60 000 triangles, red banners), lit by
    the sun through the open roof. ``downsample`` 2 or 4 gives the 128- and 64-voxel bunnies.

    Where the scan is missing this raises :class:`~lvox.errors.MissingDataError`, unless ``stand_in``
    asks for a synthetic hollow sphere in its place (its volume is then named ``sphere-stand-in``).

    Examples
    --------
    >>> s = atrium_bunny(32, 24, stand_in=True)
    >>> s.meshes[0].source.name, s.lights[0].type
    ('atrium', 'directional')
    """
    bunny = find_scan(BUNNY_CT, stand_in=stand_in)
    name = "bunny"
    if bunny is not None:
        source = {"kind": "raw", "path": str(bunny), "dims": [256, 256, 180], "dtype": "int16",
                  "endian": "big", "spacing": [0.675782, 0.675782, 1.0], "intercept": -1024.0,
                  "downsample": downsample}
        # The scan's -z is the bunny's up (its base at z = 176 mm): turn +z to -y, stand it on the
        # floor and centre it.
        transform = {"rotate": [90.0, 0.0, 0.0], "translate": [-82.5, 176.5, -86.5]}
    else:  # asked for: a synthetic hollow sphere in the same place, named as what it is
        name = "sphere-stand-in"
        source = {"kind": "generator", "name": "sphere_shell",
                  "params": {"size": [96, 96, 96], "spacing": [1.5, 1.5, 1.5]}}
        transform = {"translate": [-72.0, 0.0, -72.0]}
    return Scene.from_dict({
        "lvox_scene": 1, "film": {"width": width, "height": height},
        "camera": {"position": [-400.0, 150.0, 40.0], "look_at": [0.0, 75.0, 0.0], "up": [0, 1, 0], "fov_y": 40.0},
        "lights": [{"type": "directional", "direction": [0.35, -1.0, -0.25], "intensity": 3.0,
                    "color": [1.0, 0.95, 0.88]}],
        "meshes": [{"name": "atrium", "source": {"kind": "generator", "name": "atrium"}}],
        "volumes": [{"name": name, "source": source, "transform": transform, "transfer_function": TERRACOTTA}],
        "integrator": {"name": "pcbex", "settings": {"gather_samples": 128}},
        "seed": 5,
    })
