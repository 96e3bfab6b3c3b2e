"""The bench presets: ``smoke`` (tiny, for CI), ``race`` (pcbex against mc and mc+oidn to equal error on
every kind of scene lvox is for), ``atrium`` (every quality ladder on the bunny CT in the
atrium at 640x480, with the thesis' own settings as one more row), ``thesis`` (the thesis' Tables 5.1 and 5.2: the
bunny and the head CT in the atrium at 64^3, 128^3, 256^3) and ``stability`` (scenes where point-based
methods are known to fail, each against ``mc``)."""

from __future__ import annotations

import copy
from pathlib import Path

from lvox.bench import scenes
from lvox.bench.matrix import BenchScene, Preset
from lvox.integrators import point_cloud_integrators
from lvox.scene import Scene

PRESETS = ("smoke", "atrium", "thesis", "stability", "race")

#: The thesis' Tables 5.1 and 5.2 (i5 3 GHz): seconds and pdiff share of differing pixels.
THESIS_TABLE = {
    "bunny": {64: (3229, 348, 5.8, 433, 2.1), 128: (3297, 348, 5.6, 402, 2.4), 256: (3674, 348, 9.6, 417, 3.8)},
    "head": {64: (10150, 348, 14.2, 756, 3.7), 128: (15811, 348, 14.4, 755, 4.2), 256: (31373, 348, 14.2, 864, 4.3)},
}


#: What each stability scene showed about where the methods fail, in the run of 2026-12-14 at 48x36
#: (README, "Where the methods fail"); the report prints it beside that scene's numbers.
STABILITY_LIMITS: dict[str, str] = {
    "room": "The control: pcb and pcbex at 64 gathers and 4 spp sit at FLIP 0.059 here, against mc's 0.030 at "
            "64 spp; their error elsewhere is judged against this.",
    "thin-wall-0.5r": "Exact for every method: surfels keep each side's radiance and the near field traces the "
                      "triangles, so no light leaks through walls down to half a surfel radius thick.",
    "crease-45": "pcb and pcbex leak a few lit pixels along the inside of the edge (FLIP 0.022 against mc's 0.013): "
                 "discs of the lit face that reach past the edge beyond the near-field distance.",
    "grazing-light": "direct misses the bounce light (by design); pcb and pcbex match mc.",
    "light-inside-volume": "pcb leaves the fog out of the point cloud (by design): the fog around the light gets no "
                           "indirect light (FLIP 0.16 against pcbex's 0.06).",
    "camera-inside-volume": "pcb fails here by design (FLIP 0.35): seen from inside the fog, everything lacks the "
                            "fog's in-scattered indirect light, which only pcbex's lvoxels carry (0.053).",
    "dense-medium": "pcb and pcbex are at 1.2x their error in the room, about as much as mc's own error grows here. "
                    "With sigma_t x voxel = 50 every lvoxel is optically thick, and indirect light cached at its "
                    "centre would be self-shadowed (the block's face came out at 0.1x mc's radiance): such lvoxels "
                    "are gathered per step instead, and the face is within a few percent of mc.",
    "crease-15": "Fine at the default surfel radius (FLIP 0.021, mc 0.020). With discs 2.5x larger (1% of the scene "
                 "radius) the narrow wedge leaks a block of lit pixels near its edge (0.063): the reason the default "
                 "stays at 0.4%.",
    "degenerate-triangles": "Zero-area triangles are dropped when the scene is built and slivers render like the "
                            "floor they lie on: every method is at its control error.",
}


#: What the denoised peer lines add to a run's settings (their time includes the denoise).
OIDN = {"denoise": "oidn"}


def _ladders(mc_spps, gathers, pcb=True, extra=()):
    """mc over spp and pcb/pcbex over gathers, each of mc and pcbex also denoised (``+oidn``): no method is
    judged against a weaker peer than the one users have."""
    mc = [{"spp": s, "pass_spp": min(s, 16), "max_depth": 2} for s in mc_spps]
    runs = [("mc", "mc", m) for m in mc] + [("mc+oidn", "mc", {**m, **OIDN}) for m in mc]
    if pcb:
        runs += [("pcb", "pcb", {"gather_samples": g}) for g in gathers]
    runs += [("pcbex", "pcbex", {"gather_samples": g}) for g in gathers]
    runs += [("pcbex+oidn", "pcbex", {"gather_samples": g, **OIDN}) for g in gathers]
    return runs + list(extra)


#: The thesis' own pcbex settings: one camera ray per pixel, a gather at every pixel, a fixed lvoxel
#: grid of lvoxel_size (no film footprint), 16 sphere rays per march step, no far-field clusters.
THESIS_SETTINGS = {"spp": 1, "gather_spacing": 1, "volume_gather_samples": 16, "step_size": 1.0,
                   "lvoxel_adaptive": False, "lvoxel_footprint": 0.0, "cluster_cut": 0.0}


def _quality_ladders(surfel_radii, lvoxel_sizes, cuts) -> list:
    """pcbex ladders over surfel density, lvoxel size (a fixed grid without the film footprint, so the size
    is the size) and the cut threshold, and pcb's over surfel density and the cut; every other setting at
    its default."""
    runs = [("pcbex surfel radius", "pcbex", {"surfel_radius": r}) for r in surfel_radii]
    runs += [("pcb surfel radius", "pcb", {"surfel_radius": r}) for r in surfel_radii]
    runs += [("pcbex lvoxel size (fixed grid)", "pcbex", {"lvoxel_size": v, "lvoxel_adaptive": False,
                                                                "lvoxel_footprint": 0.0})
             for v in lvoxel_sizes]
    runs += [("pcbex cluster cut", "pcbex", {"cluster_cut": c}) for c in cuts]
    runs += [("pcb cluster cut", "pcb", {"cluster_cut": c}) for c in cuts]
    return runs


def smoke(width: int = 40, height: int = 30) -> Preset:
    """Tiny sizes and a few runs: the demo scene, an mc ladder, a Mitsuba rung (where installed), and
    short pcb/pcbex ladders over gathers, surfel density, lvoxel size and the cut.

    Examples
    --------
    >>> [bs.name for bs in smoke().scenes]
    ['demo']
    """
    runs = _ladders([4, 16, 64], [16, 64]) + [("mitsuba", "mitsuba", {"spp": 16, "max_depth": 2})]
    runs += _quality_ladders([6.0, 3.0], [4.0, 2.0], [0.0, 1.0])
    return Preset("smoke", [BenchScene("demo", lambda: scenes.demo(width, height), runs, reference_spp=256,
                                       note="The demo scene at a tiny size (CI).")],
                  "CI's smoke test: does every part of the bench run, and are its numbers sane.")


def _stand_in_suffix(relative: str, stand_in: bool) -> str:
    """``-stand-in`` for a bench scene whose scan is missing and replaced on request (so that its
    numbers are never filed under the real scan's name); empty otherwise. Missing without ``stand_in``
    is an error here already, before anything runs."""
    return "" if scenes.find_scan(relative, stand_in=stand_in) is not None else "-stand-in"


def atrium(width: int = 640, height: int = 480, downsample: int = 1, reference_spp: int = 1024, *,
           stand_in: bool = False) -> Preset:
    """The thesis' Table 5.1 scene (the bunny CT in the atrium) with every ladder: mc over spp; pcb and
    pcbex over gathers, surfel density and the cut; pcbex over lvoxel size; and the thesis' settings.

    Raises :class:`~lvox.errors.MissingDataError` when the bunny CT is missing, unless ``stand_in``
    (then the scene is ``atrium-sphere-stand-in``, a synthetic hollow sphere).

    Examples
    --------
    >>> bs = atrium(16, 12, stand_in=True).scenes[0]
    >>> bs.name in ("atrium-bunny", "atrium-sphere-stand-in"), sorted({label for label, _, _ in bs.runs})[:3]
    (True, ['mc', 'mc+oidn', 'pcb'])
    """
    runs = _ladders([4, 16, 64, 256], [32, 64, 128, 256])
    runs += _quality_ladders([8.0, 4.0, 2.0], [8.0, 4.0, 2.0, 1.0], [0.0, 0.25, 1.0, 2.0])
    runs.append(("pcbex, the thesis' settings", "pcbex", {**THESIS_SETTINGS, "gather_samples": 128}))
    size = 256 // downsample
    if _stand_in_suffix(scenes.BUNNY_CT, stand_in):
        name, note = "atrium-sphere-stand-in", ("A synthetic hollow sphere standing in for the bunny CT, which is not "
                                                "here (asked for with stand_in), in the 59 398-triangle atrium.")
    else:
        name, note = "atrium-bunny", f"The bunny CT ({size} voxels across) standing in the 59 398-triangle atrium " \
                                     "under the sun."
    return Preset("atrium", [BenchScene(
        name, lambda: scenes.atrium_bunny(width, height, downsample=downsample, stand_in=stand_in), runs,
        reference_spp=reference_spp, note=note)],
        "Every quality ladder on the thesis' Table 5.1 scene.")


def atrium_head(width: int = 640, height: int = 480, downsample: int = 2, *, stand_in: bool = False) -> Scene:
    """The real head CT (``vhf_head_ct`` of the shared data) standing in the atrium, lit by the sun.

    Raises :class:`~lvox.errors.MissingDataError` when the scan is missing, unless ``stand_in`` (then a
    synthetic hollow sphere named ``sphere-stand-in`` stands where the head would).

    Examples
    --------
    >>> atrium_head(16, 12, 8, stand_in=True).volumes[0].name in ("head", "sphere-stand-in")
    True
    """
    d = scenes.atrium_bunny(width, height, stand_in=True).to_dict()
    folder = scenes.find_scan(scenes.HEAD_CT, stand_in=stand_in)
    if folder is not None:
        # Patient LPS: +z superior. Stand it up on the floor (z -> +y), centred, facing the camera at -x
        # (anterior -y -> -x): world = (y, z, x) + translate.
        d["volumes"] = [{"name": "head", "source": {"kind": "file", "path": str(folder), "downsample": downsample},
                         "transform": {"rotate": [-90.0, -90.0, 0.0], "translate": [-256.0, -1500.0, -256.0]},
                         "transfer_function": "skin_and_bone"}]
    else:
        d["volumes"] = [{"name": "sphere-stand-in", "source": {"kind": "generator", "name": "sphere_shell",
                                                               "params": {"size": [96, 96, 96], "spacing": [1.5] * 3}},
                         "transform": {"translate": [-72.0, 0.0, -72.0]}, "transfer_function": "skin_and_bone"}]
    d["camera"] = {"position": [-470.0, 170.0, 90.0], "look_at": [0.0, 120.0, 0.0], "up": [0, 1, 0], "fov_y": 40.0}
    return Scene.from_dict(d)


def thesis(width: int = 640, height: int = 480, *, stand_in: bool = False) -> Preset:
    """The thesis' tables: the bunny (64^3, 128^3, 256^3 from the 256x256x180 scan) and the head CT
    (64^3, 128^3, 256^3 in-plane from 512^2 x 234) in the atrium; mc, pcb and pcbex at 128 gathers.

    Raises :class:`~lvox.errors.MissingDataError` when a scan is missing, unless ``stand_in`` (the scenes
    of a missing scan are then named ``...-stand-in``).

    Examples
    --------
    >>> [bs.name.replace("-stand-in", "") for bs in thesis(16, 12, stand_in=True).scenes][:2]
    ['bunny-64', 'bunny-128']
    """
    runs = _ladders([16, 64, 256], [128])
    bunny_suffix = _stand_in_suffix(scenes.BUNNY_CT, stand_in)
    head_suffix = _stand_in_suffix(scenes.HEAD_CT, stand_in)
    out = []
    for size, ds in ((64, 4), (128, 2), (256, 1)):
        out.append(BenchScene(f"bunny-{size}{bunny_suffix}",
                              (lambda ds=ds: scenes.atrium_bunny(width, height, downsample=ds, stand_in=stand_in)),
                              runs, note=f"The bunny CT downsampled {ds}x ({256 // ds} voxels across) in the atrium."
                              + (" A synthetic stand-in: the scan is not here." if bunny_suffix else "")))
    for size, ds in ((64, 8), (128, 4), (256, 2)):
        out.append(BenchScene(f"head-{size}{head_suffix}", (lambda ds=ds: atrium_head(width, height, ds, stand_in=stand_in)),
                              runs, note=f"The head CT downsampled {ds}x ({512 // ds} voxels across) in the atrium."
                              + (" A synthetic stand-in: the scan is not here." if head_suffix else "")))
    return Preset("thesis", out, "The thesis' Tables 5.1 and 5.2, reproduced on this machine.",
                  {"thesis_numbers": THESIS_TABLE})


def race(width: int = 320, height: int = 240, *, stand_in: bool = False, reference_spp: int = 1024) -> Preset:
    """pcbex against mc, and against mc + OIDN, to equal error on the scenes lvox is judged on: the demo, the
    Cornell box shared with Mitsuba 3, the bunny CT in the atrium (at twice the size: the thesis' 640x480),
    the head CT alone with the bone and the skin preset (the app's everyday case, no meshes), and the
    full-resolution (512^2-slice) head CT in the atrium. mc runs over spp, plain and denoised; pcbex at its
    defaults, plain and denoised, and at 1 and 16 camera samples.

    Raises :class:`~lvox.errors.MissingDataError` when a shared scan is missing, unless ``stand_in``.

    Examples
    --------
    >>> [bs.name.replace("-stand-in", "") for bs in race(16, 12, stand_in=True).scenes][:3]
    ['demo', 'cornell', 'atrium-bunny']
    """
    def runs(mc_spps):
        mc = [{"spp": s, "pass_spp": min(s, 16), "max_depth": 2} for s in mc_spps]
        out = [("mc", "mc", m) for m in mc] + [("mc+oidn", "mc", {**m, **OIDN}) for m in mc]
        out += [("pcbex", "pcbex", {}), ("pcbex+oidn", "pcbex", dict(OIDN))]
        out += [("pcbex spp", "pcbex", {"spp": s}) for s in (1, 16)]
        return out

    bunny = _stand_in_suffix(scenes.BUNNY_CT, stand_in)
    head = _stand_in_suffix(scenes.HEAD_CT, stand_in)
    w2, h2 = 2 * width, 2 * height
    out = [
        BenchScene("demo", lambda: scenes.demo(width, height), runs([4, 16, 64, 256]), reference_spp=reference_spp,
                   note="The demo: a CT head phantom on a pedestal in a Cornell room."),
        BenchScene("cornell", lambda: scenes.mitsuba_shared(width, height), runs([4, 16, 64, 256]),
                   reference_spp=reference_spp,
                   note="The Cornell room with a heterogeneous CT-phantom medium shared with Mitsuba 3."),
        BenchScene(f"atrium-bunny{bunny}", lambda: scenes.atrium_bunny(w2, h2, stand_in=stand_in),
                   runs([4, 16, 64, 256]), reference_spp=reference_spp,
                   note=f"The bunny CT in the 59 398-triangle atrium under the sun, {w2}x{h2}."),
        BenchScene(f"head-bone{head}", lambda: scenes.head_alone(width, height, tf="bone", stand_in=stand_in),
                   runs([4, 16, 64, 256]), reference_spp=reference_spp,
                   note="The head CT alone (256^2 x 117 at 2 mm), framed and lit as the app does, bone preset."),
        BenchScene(f"head-skin{head}", lambda: scenes.head_alone(width, height, tf="skin", stand_in=stand_in),
                   runs([4, 16, 64, 256]), reference_spp=reference_spp,
                   note="The head CT alone, skin preset: an optically thick surface of soft tissue."),
        BenchScene(f"atrium-head-512{head}", lambda: atrium_head(width, height, 1, stand_in=stand_in),
                   runs([4, 16, 64, 256]), reference_spp=reference_spp,
                   note="The full-resolution head CT (512 x 512 x 234 voxels of 1 mm) in the atrium."),
    ]
    return Preset("race", out, "pcbex against mc and mc+oidn to equal error, same run, on every kind of scene.")


# ----------------------------------------------------------------------------- stability scenes

def _room(width, height, **over) -> dict:
    from datasets_synthetic.scenes import demo_scene_dict

    d = demo_scene_dict(width, height)
    d["volumes"] = []
    d["meshes"] = d["meshes"][:1]
    d.update(over)
    return d


def _slab_room(width, height, thickness: float) -> dict:
    """A closed room of six slabs of the given thickness, lit from outside, seen from inside."""
    h, t = 100.0, thickness
    slabs = []
    for axis in range(3):
        for sign in (-1, 1):
            size = [2 * h + 2 * t] * 3
            size[axis] = t
            center = [0.0, 0.0, 0.0]
            center[axis] = sign * (h + t / 2)
            slabs.append({"name": f"slab{axis}{sign}", "source": {"kind": "generator", "name": "box",
                                                                   "params": {"size": size, "center": center}}})
    return {"lvox_scene": 1, "film": {"width": width, "height": height},
            "camera": {"position": [0.0, 0.0, 60.0], "look_at": [20.0, 10.0, -100.0], "fov_y": 90.0},
            "lights": [{"type": "point", "position": [40.0, 260.0, 30.0], "intensity": 4e6}],
            "meshes": slabs}


def _crease(width, height, angle: float) -> dict:
    import math

    a = math.radians(angle)
    eye = [180 * math.cos(a / 2), 180 * math.sin(a / 2), 0.0]
    return {"lvox_scene": 1, "film": {"width": width, "height": height},
            "camera": {"position": eye, "look_at": [0.0, 0.0, 0.0], "up": [0, 0, 1], "fov_y": 20.0},
            "lights": [{"type": "point", "position": [100.0, -150.0, 0.0], "intensity": 5e6}],
            "meshes": [{"name": "a", "source": {"kind": "generator", "name": "quad", "params": {"size": [410.0, 200.0]}},
                        "transform": {"translate": [200.0, 0.0, 0.0]}},
                       {"name": "b", "source": {"kind": "generator", "name": "quad", "params": {"size": [400.0, 200.0]}},
                        "transform": {"rotate": [0.0, 0.0, angle], "translate": [0.0, 0.0, 0.0]}}]}


def _medium(name, params, tf, translate, generator="homogeneous_box"):
    return {"name": name, "source": {"kind": "generator", "name": generator, "params": params},
            "transform": {"translate": translate}, "transfer_function": tf}


def _fog(scale):
    return {"name": "fog", "opacity": [[-2000, 1.0], [4000, 1.0]], "color": [[0, 0.9, 0.9, 0.9]],
            "density_scale": scale}


def _degenerate_mesh(folder: Path) -> str:
    """An OBJ with a degenerate (zero-area) triangle, a repeated vertex and long slivers."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "degenerate.obj"
    lines = ["v -100 0 -100", "v 100 0 -100", "v 100 0 100", "v -100 0 100",  # a floor
             "v 0 50 0", "v 0 50 0", "v 1 50 0",                            # zero-area triangle
             "v -80 1 -60", "v 80 1.001 -60", "v 80 1 -59.999",                # slivers
             "v -80 40 0", "v 80 40 0.0001", "v -80 40.0001 0.0002",
             "f 1 3 2", "f 1 4 3", "f 5 6 7", "f 8 9 10", "f 11 12 13"]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def stability(width: int = 48, height: int = 36, folder: str | Path = ".") -> Preset:
    """Scenes where point-based methods are known to fail, each rendered by direct, pcb and pcbex and
    measured against mc (and a short mc ladder for scale); a dolly for flicker.

    Examples
    --------
    >>> len(stability(8, 6).scenes) > 10
    True
    """
    w, h = width, height
    runs = [("mc", "mc", {"spp": 8, "max_depth": 2}), ("mc", "mc", {"spp": 64, "pass_spp": 16, "max_depth": 2}),
            ("mc+oidn", "mc", {"spp": 8, "max_depth": 2, **OIDN}),
            ("direct", "direct", {"spp": 16}), ("pcb", "pcb", {"gather_samples": 64}),
            ("pcbex", "pcbex", {"gather_samples": 64}), ("pcbex+oidn", "pcbex", {"gather_samples": 64, **OIDN})]
    room = _room(w, h)
    defs = [("room", room, "The room alone, lit by its quad light: each method's usual error (the control).", {})]
    for t in (0.5, 1.0, 2.0, 4.0):  # in surfel radii of 2 mm
        defs.append((f"thin-wall-{t:g}r", _slab_room(w, h, 2.0 * t), "A closed room of slabs lit from outside: "
                     "everything inside must stay black (surfel radius 2 mm).", {"surfel_radius": 2.0}))
    for angle in (90, 45, 15):
        defs.append((f"crease-{angle}", _crease(w, h, angle), "Two planes meeting at an edge, lit from outside: "
                     "the inside must stay dark.", {}))
    grazing = copy.deepcopy(room)
    grazing["lights"] = [{"type": "directional", "direction": [1.0, -0.08, -0.2], "intensity": 3.0}]
    defs.append(("grazing-light", grazing, "The sun at 85 degrees from the vertical.", {}))
    inside = _room(w, h, volumes=[_medium("fog", {"size": [20, 20, 20], "spacing": [10, 10, 10]}, _fog(0.004),
                                          [0.0, 200.0, -40.0])])
    inside["lights"] = [{"type": "point", "position": [0.0, 300.0, -40.0], "intensity": 3e5}]
    defs.append(("light-inside-volume", inside, "A point light inside a fog.", {}))
    cam_in = _room(w, h, volumes=[_medium("fog", {"size": [30, 30, 30], "spacing": [20, 20, 20]}, _fog(0.002),
                                          [0.0, 275.0, 0.0])])
    cam_in["camera"] = {"position": [0.0, 275.0, 200.0], "look_at": [0.0, 240.0, -200.0], "fov_y": 60.0}
    defs.append(("camera-inside-volume", cam_in, "The camera inside a fog filling the room.", {}))
    for name, scale, note in (("dense-medium", 5.0, "sigma_t x voxel = 50: nearly opaque."),
                              ("thin-medium", 0.0002, "sigma_t x voxel = 0.002: nearly clear.")):
        defs.append((name, _room(w, h, volumes=[_medium("m", {"size": [16, 16, 16], "spacing": [10, 10, 10]},
                                                        _fog(scale), [0.0, 180.0, -40.0])]), note, {}))
    hf = {"name": "comb", "opacity": [[k * 100.0 + d, v] for k in range(-10, 21) for d, v in ((0, 0), (20, 1), (40, 0))],
          "color": [[0, 0.9, 0.6, 0.5]], "density_scale": 0.05}
    defs.append(("high-frequency-tf", _room(w, h, volumes=[_medium(
        "wedge", {"steps": [-500, 0, 200, 500, 1000, 2000], "step_size": [8, 32, 32], "spacing": [4, 4, 4]}, hf,
        [0.0, 150.0, -40.0], "step_wedge")]), "A comb-shaped transfer function on a step wedge.", {}))
    defs.append(("one-voxel-volume", _room(w, h, volumes=[_medium("v", {"size": [1, 1, 1], "spacing": [60, 60, 60]},
                                                                  _fog(0.02), [0.0, 200.0, -40.0])]),
                 "A volume of a single voxel.", {}))
    empty = {"name": "empty", "opacity": [[-2000, 0.0], [4000, 0.0]], "color": [[0, 1, 1, 1]], "density_scale": 1.0}
    defs.append(("empty-volume", _room(w, h, volumes=[_medium("v", {"size": [16, 16, 16], "spacing": [10, 10, 10]},
                                                              empty, [0.0, 200.0, -40.0])]),
                 "A transfer function of zero opacity: the image must equal the empty room's.", {}))
    defs.append(("anisotropic-spacing", _room(w, h, volumes=[_medium(
        "shell", {"size": [200, 200, 20], "spacing": [0.6, 0.6, 10.0], "outer_radius": 55.0, "thickness": 8.0},
        "skin_and_bone", [0.0, 150.0, -100.0], "sphere_shell")]), "Voxels of 0.6 x 0.6 x 10 mm.", {}))
    degenerate = _room(w, h)
    degenerate["meshes"] = degenerate["meshes"] + [{"name": "bad", "source": {
        "kind": "file", "path": str(Path(folder) / "inputs" / "degenerate.obj")}, "transform": {"translate": [0, 1, 0]}}]
    defs.append(("degenerate-triangles", degenerate, "Zero-area and sliver triangles on the floor.", {}))
    out = []
    for name, d, note, extra in defs:
        scene_runs = [(label, integ, {**s, **extra} if integ in point_cloud_integrators() else s)
                      for label, integ, s in runs]

        def build(d=d, name=name):
            if name == "degenerate-triangles":  # its mesh file is written when the scene is first built
                _degenerate_mesh(Path(folder) / "inputs")
            return Scene.from_dict(d)

        out.append(BenchScene(name, build, scene_runs, reference_spp=512, note=note))

    # Flicker: a slow dolly of 100 frames (0.2 mm each) through the demo room.
    demo = scenes.demo(w, h).to_dict()

    def dolly(k, demo=demo):
        d = copy.deepcopy(demo)
        d["camera"]["position"][2] -= 0.2 * k
        return Scene.from_dict(d)

    out.append(BenchScene("dolly", lambda: dolly(0), [
        ("mc 16 spp", "mc", {"spp": 16, "max_depth": 2}),
        ("pcbex uniform surfels", "pcbex", {"gather_samples": 64}),
        ("pcbex view surfels (thesis)", "pcbex", {"gather_samples": 64, "surfel_sampler": "view"})],
        frames=100, dolly=dolly, note="Per-pixel temporal std over a 100-frame dolly of 20 mm."))
    return Preset("stability", out, "Where point-based methods are known to fail, against mc; every output "
                  "must be finite.", {"control": "room", "limits": STABILITY_LIMITS})


def preset(name: str, *, width: int | None = None, height: int | None = None, folder: str | Path = ".",
           stand_in: bool = False) -> Preset:
    """A preset by name (``smoke``, ``atrium``, ``thesis``, ``stability``), optionally at another film size.

    ``stand_in`` lets the presets that name shared real scans (atrium, thesis) replace a missing scan by a
    synthetic stand-in, named as such; without it a missing scan is a :class:`~lvox.errors.MissingDataError`.

    Examples
    --------
    >>> preset("smoke", width=8, height=6).name
    'smoke'
    """
    from lvox.errors import SettingsError

    size = {k: v for k, v in (("width", width), ("height", height)) if v is not None}
    if name == "smoke":
        return smoke(**size)
    if name == "atrium":
        return atrium(**size, stand_in=stand_in)
    if name == "thesis":
        return thesis(**size, stand_in=stand_in)
    if name == "stability":
        return stability(**size, folder=folder)
    if name == "race":
        return race(**size, stand_in=stand_in)
    raise SettingsError(f"unknown bench preset {name!r}; presets: {', '.join(PRESETS)}")
