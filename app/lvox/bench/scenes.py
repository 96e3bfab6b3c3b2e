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

    folder = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "vhf_head_ct"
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
