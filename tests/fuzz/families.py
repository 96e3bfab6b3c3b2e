"""The fuzzed families: their seed inputs, how a case mutates them and which public calls a case runs.

Shared by the test suite (hypothesis draws cases) and ``campaign.py`` (a ``random.Random`` draws them),
so both use the same seeds and mutators. A seed is a small set of files (a DICOM series, a raw file and
its sidecar, a scene and the files it names); a case picks a seed, one of its files, a mutation mode
and a list of ops (see :mod:`harness`), writes the seed with that file mutated into a folder and runs
every call of the seed on it.

Seeds are tiny so a case takes milliseconds: the real CT slices are cropped to a small ROI and
re-saved, the real bunny is read as an 8x6x3 crop.
"""

from __future__ import annotations

import base64
import functools
import gzip
import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

import harness

REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO / "../shared/data"
VHF_DIR = SHARED_DATA / "vhf_head_ct"
BUNNY_DIR = SHARED_DATA / "stanford_bunny_ct_half"
BUNNY = BUNNY_DIR / "bunny_256x256x180_int16be.raw"

# Modes a file kind allows, with weights (the first mode is the structured one).
_MODES = {
    "binary": ("bytes",),
    "header": ("bytes", "bytes", "text"),      # binary with a text header: numbers in the header
    "text": ("text", "text", "bytes"),
    "json": ("json", "json", "json", "bytes", "text"),
    "gzip": ("inner", "inner", "bytes"),        # mutate the decompressed stream, then recompress
    "zip": ("inner", "inner", "bytes"),         # mutate a member of the archive, then rezip
}


@dataclass
class Seed:
    """Files (relative path -> bytes) and the calls a case runs on the folder holding them."""

    name: str
    files: dict[str, bytes]
    targets: dict[str, str]  # mutable file -> kind (a key of _MODES)
    calls: list[tuple[str, Callable[[Path], Callable[[], object]]]]
    header: dict[str, int] = field(default_factory=dict)  # file -> bytes of header (byte ops favour it)


@dataclass
class Case:
    family: str
    seed: str
    target: str
    mode: str
    ops: list

    def describe(self, mutated: bytes | None = None, call: str = "") -> str:
        lines = [f"family={self.family} seed={self.seed} file={self.target} mode={self.mode} call={call}",
                 f"ops={harness.finite_repr(self.ops)}"]
        if mutated is not None:
            lines.append(f"mutated {self.target}: {harness.show_bytes(mutated)}")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------- helpers


def _dicom_bytes(ds) -> bytes:
    buf = io.BytesIO()
    ds.save_as(buf, enforce_file_format=True)
    return buf.getvalue()


def _folder_bytes(write: Callable[[Path], object]) -> dict[str, bytes]:
    """Runs a writer into a temporary folder and returns what it wrote (relative path -> bytes)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        write(Path(d))
        return {str(p.relative_to(d)): p.read_bytes() for p in sorted(Path(d).rglob("*")) if p.is_file()}


def _hu(nz=3, ny=5, nx=4) -> np.ndarray:
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return (300 * k + 40 * j + 7 * i - 900).astype(np.int16)


def _affine() -> np.ndarray:
    a = np.radians(20.0)
    m = np.eye(4)
    m[:3, :3] = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]) * [0.7, 0.9, 2.5]
    m[:3, 3] = [-12.5, 30.25, 7.0]
    return m


def _calls_dicom():
    from lvox.io.dicom import list_series, load_dicom

    return [("load_dicom", lambda d: (lambda: load_dicom(d))), ("list_series", lambda d: (lambda: list_series(d)))]


# ------------------------------------------------------------------------------------------ DICOM


def real_dicom_available() -> bool:
    return (VHF_DIR / "vhf.1501.dcm").is_file() and (VHF_DIR / "vhf.1502.dcm").is_file()


@functools.lru_cache(maxsize=None)
def dicom_real_seeds() -> tuple[Seed, ...]:
    """Two real head-CT slices, cropped to a 12x10 ROI and re-saved (real headers, small pixel data)."""
    import pydicom

    if not real_dicom_available():
        return ()
    files = {}
    for name in ("vhf.1501.dcm", "vhf.1502.dcm"):
        ds = pydicom.dcmread(VHF_DIR / name)
        roi = np.ascontiguousarray(ds.pixel_array[250:260, 250:262])
        ds.Rows, ds.Columns = roi.shape
        ds.PixelData = roi.astype(roi.dtype.newbyteorder("<")).tobytes()
        files[name] = _dicom_bytes(ds)
    targets = {n: "binary" for n in files}
    return (Seed("vhf_crop", files, targets, _calls_dicom(), header={n: 2048 for n in files}),)


@functools.lru_cache(maxsize=None)
def dicom_synthetic_seeds(compressed: bool = False) -> tuple[Seed, ...]:
    """Synthetic series from ``datasets_synthetic`` (uncompressed: explicit and implicit VR, and an
    enhanced multi-frame object; compressed: RLE, JPEG-LS, JPEG 2000, decoded by C plugins)."""
    from datasets_synthetic import write_ct_series, write_enhanced_ct

    hu = _hu(3, 5, 4)
    seeds = []
    if not compressed:
        variants = [("explicit_le", dict(transfer_syntax="explicit_le", padding_value=-2000)),
                    ("implicit_le", dict(transfer_syntax="implicit_le", shuffle_names=True, slope=0.5))]
        for name, kw in variants:
            files = _folder_bytes(lambda d, kw=kw: write_ct_series(d, hu, spacing=(0.7, 0.8, 2.0), **kw))
            seeds.append(Seed(f"series_{name}", files, {n: "binary" for n in files}, _calls_dicom(),
                              header={n: 2048 for n in files}))
        files = _folder_bytes(lambda d: write_enhanced_ct(d / "enhanced.dcm", hu, per_frame_rescale=True,
                                                          shuffle_frames=True))
        seeds.append(Seed("enhanced", files, {n: "binary" for n in files}, _calls_dicom(),
                          header={n: 4096 for n in files}))
    else:
        for ts, shape in (("rle", (2, 5, 4)), ("jpeg_ls", (2, 5, 4)), ("jpeg2000", (2, 32, 32))):
            # OpenJPEG refuses to encode images below 32x32.
            files = _folder_bytes(lambda d, ts=ts, shape=shape: write_ct_series(d, _hu(*shape), transfer_syntax=ts))
            seeds.append(Seed(f"series_{ts}", files, {n: "binary" for n in files}, _calls_dicom(),
                              header={n: 2048 for n in files}))
    return tuple(seeds)


# -------------------------------------------------------------------------------------------- raw


def _calls_raw(rel: str, folder: bool = False):
    from lvox.io.load import load
    from lvox.io.raw import load_raw, load_raw_folder

    first = ("load_raw_folder", lambda d: (lambda: load_raw_folder(d / rel))) if folder else \
        ("load_raw", lambda d: (lambda: load_raw(d / rel)))
    return [first, ("io.load", lambda d: (lambda: load(d / rel)))]


def _sidecar(**spec) -> bytes:
    return json.dumps({"lvox_raw": 1, **spec}, indent=1).encode()


def bunny_available() -> bool:
    return BUNNY.is_file()


@functools.lru_cache(maxsize=None)
def raw_real_seeds() -> tuple[Seed, ...]:
    """An 8x6x3 crop of the real bunny CT (big-endian int16, -2000 outside the field of view), as one
    file with a sidecar and as a folder of three slice files with the folder's sidecar."""
    if not bunny_available():
        return ()
    vol = np.memmap(BUNNY, dtype=">i2", mode="r", shape=(180, 256, 256))
    # A corner that holds both the -2000 padding and the bunny's wall.
    crop = np.ascontiguousarray(vol[90:93, 4:10, 60:68])
    crop[0, 0, :2] = -2000
    spec = dict(dims=[8, 6, 3], dtype="int16", endian="big", spacing=[0.675782, 0.675782, 1.0], intercept=-1024,
                outside_value=-2000)
    one = Seed("bunny_crop", {"bunny.raw": crop.tobytes(), "bunny.raw.json": _sidecar(**spec)},
               {"bunny.raw": "binary", "bunny.raw.json": "json"}, _calls_raw("bunny.raw"))
    files = {f"slices/{z + 1}": crop[z].tobytes() for z in range(3)}
    files["slices.json"] = _sidecar(**{**spec, "dims": [8, 6]})
    folder = Seed("bunny_slices", files, {n: ("json" if n.endswith(".json") else "binary") for n in files},
                  _calls_raw("slices", folder=True))
    return one, folder


@functools.lru_cache(maxsize=None)
def raw_synthetic_seeds() -> tuple[Seed, ...]:
    """Synthetic raw files: float32 with slope/intercept, uint8 z-fastest behind a 16-byte header,
    and a uint16 slice folder whose sidecar leaves dims' nz out."""
    f = (np.linspace(-1, 1, 4 * 3 * 2, dtype="<f4") * 1000).reshape(2, 3, 4)
    u8 = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(4, 3, 2)  # z_fastest: (nx, ny, nz) in C order
    seeds = [
        Seed("float32", {"v.raw": f.tobytes(), "v.raw.json": _sidecar(dims=[4, 3, 2], dtype="float32", slope=2.0,
                                                                        intercept=-50.0, origin=[1, 2, 3])},
             {"v.raw": "binary", "v.raw.json": "json"}, _calls_raw("v.raw")),
        Seed("uint8_offset", {"u.bin": b"HDR" + bytes(13) + u8.tobytes(),
                              "u.bin.json": _sidecar(dims=[4, 3, 2], dtype="uint8", offset=16, order="z_fastest")},
             {"u.bin": "binary", "u.bin.json": "json"}, _calls_raw("u.bin")),
    ]
    slices = {f"s/{z:02d}.img": np.full((3, 4), 100 * z, "<u2").tobytes() for z in range(3)}
    slices["s.json"] = _sidecar(dims=[4, 3], dtype="uint16", intercept=-1024)
    seeds.append(Seed("uint16_slices", slices, {n: ("json" if n.endswith(".json") else "binary") for n in slices},
                      _calls_raw("s", folder=True)))
    return tuple(seeds)


# ------------------------------------------------------------------------------------ volume files


def _calls_volume(rel: str):
    from lvox.io.formats import load_volume_file
    from lvox.io.load import load

    return [("load_volume_file", lambda d: (lambda: load_volume_file(d / rel))),
            ("io.load", lambda d: (lambda: load(d / rel)))]


def _text_header_length(data: bytes, end: bytes) -> int:
    i = data.find(end)
    return len(data) if i < 0 else i + len(end)


@functools.lru_cache(maxsize=None)
def volume_seeds(kind: str = "python") -> tuple[Seed, ...]:
    """``python``: formats read by Python code (npy, npz, NRRD raw/gzip/detached, NIfTI .nii/.nii.gz/
    .hdr+.img); ``native``: formats read through C++ libraries (MetaImage via SimpleITK, VTI and legacy
    VTK via VTK), which the tests run in a forked child."""
    hu = _hu(3, 5, 4)
    m = _affine()
    seeds = []

    def add(name, files, targets, rel, header=None):
        seeds.append(Seed(name, files, targets, _calls_volume(rel), header=header or {}))

    if kind == "python":
        import nibabel as nib
        import nrrd

        def npy_bytes(a):
            b = io.BytesIO()
            np.save(b, a)
            return b.getvalue()

        add("npy", {"v.npy": npy_bytes(hu)}, {"v.npy": "binary"}, "v.npy", {"v.npy": 128})
        npz = io.BytesIO()
        np.savez(npz, hu=hu, world_from_voxel=m)
        add("npz", {"v.npz": npz.getvalue()}, {"v.npz": "zip"}, "v.npz", {"v.npz": 128})
        header = {"space": "left-posterior-superior", "space directions": m[:3, :3].T.copy(),
                  "space origin": m[:3, 3].copy(), "endian": "big"}
        for enc in ("raw", "gzip"):
            files = _folder_bytes(lambda d, enc=enc: nrrd.write(str(d / "v.nrrd"), hu, {**header, "encoding": enc},
                                                                index_order="C"))
            add(f"nrrd_{enc}", files, {"v.nrrd": "header"}, "v.nrrd",
                {"v.nrrd": _text_header_length(files["v.nrrd"], b"\n\n")})
        files = _folder_bytes(lambda d: nrrd.write(str(d / "v.nhdr"), hu, {**header, "encoding": "raw"},
                                                   detached_header=True, index_order="C"))
        add("nrrd_detached", files, {n: ("text" if n.endswith(".nhdr") else "binary") for n in files}, "v.nhdr")
        img = nib.Nifti1Image(np.asfortranarray(hu.transpose(2, 1, 0)), m)
        img.header.set_slope_inter(1.0, -1024.0)
        files = _folder_bytes(lambda d: nib.save(img, d / "v.nii"))
        add("nifti", files, {"v.nii": "binary"}, "v.nii", {"v.nii": 352})
        files = _folder_bytes(lambda d: nib.save(img, d / "v.nii.gz"))
        add("nifti_gz", files, {"v.nii.gz": "gzip"}, "v.nii.gz", {"v.nii.gz": 352})
        pair = nib.Nifti1Pair(np.asfortranarray(hu.transpose(2, 1, 0)), m)
        files = _folder_bytes(lambda d: nib.save(pair, d / "p.hdr"))
        add("nifti_pair", files, {"p.hdr": "binary", "p.img": "binary"}, "p.hdr", {"p.hdr": 348})
    else:
        import pyvista as pv
        import SimpleITK as sitk

        def itk(d: Path, name: str, compress: bool):
            image = sitk.GetImageFromArray(hu)
            image.SetSpacing([0.7, 0.9, 2.5])
            image.SetOrigin([-12.5, 30.25, 7.0])
            image.SetDirection((m[:3, :3] / [0.7, 0.9, 2.5]).ravel().tolist())
            sitk.WriteImage(image, str(d / name), compress)

        for name, compress in (("v.mha", False), ("z.mha", True)):
            files = _folder_bytes(lambda d, name=name, compress=compress: itk(d, name, compress))
            add(f"metaimage_{name}", files, {name: "header"}, name,
                {name: _text_header_length(files[name], b"ElementDataFile = LOCAL\n")})
        files = _folder_bytes(lambda d: itk(d, "v.mhd", False))
        add("metaimage_mhd", files, {n: ("text" if n.endswith(".mhd") else "binary") for n in files}, "v.mhd")

        def vti(d: Path, binary: bool):
            grid = pv.ImageData(dimensions=(4, 5, 3), spacing=(0.7, 0.9, 2.5), origin=(1, 2, 3))
            grid.point_data["hu"] = hu.ravel()
            grid.save(d / "v.vti", binary=binary)

        for binary in (True, False):
            files = _folder_bytes(lambda d, binary=binary: vti(d, binary))
            add(f"vti_{'binary' if binary else 'ascii'}", files, {"v.vti": "header" if binary else "text"}, "v.vti",
                {"v.vti": _text_header_length(files["v.vti"], b"<AppendedData")} if binary else None)
        legacy = ("# vtk DataFile Version 3.0\nlvox fuzz seed\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 4 5 3\n"
                  "SPACING 0.7 0.9 2.5\nORIGIN 1 2 3\nPOINT_DATA 60\nSCALARS hu short 1\nLOOKUP_TABLE default\n"
                  + " ".join(str(int(v)) for v in hu.ravel()) + "\n").encode()
        add("vtk_legacy", {"v.vtk": legacy}, {"v.vtk": "text"}, "v.vtk")
    return tuple(seeds)


# ----------------------------------------------------------------------------------------- meshes


def _calls_mesh(rel: str):
    from lvox.io.load import load
    from lvox.io.mesh import load_mesh

    return [("load_mesh", lambda d: (lambda: load_mesh(d / rel))), ("io.load", lambda d: (lambda: load(d / rel)))]


def _seed_mesh():
    """The Cornell room of datasets_synthetic (one subdivision: 32 triangles) merged into one mesh."""
    from datasets_synthetic import cornell_room

    verts, faces = [], []
    for part in cornell_room(subdivisions=1).values():
        faces.append(np.asarray(part["faces"], np.int64) + sum(len(v) for v in verts))
        verts.append(np.asarray(part["vertices"], np.float32))
    v, f = np.concatenate(verts), np.concatenate(faces)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return v, f, n.astype(np.float32)


def _ply(v, f, binary: bool) -> bytes:
    head = (f"ply\nformat {'binary_little_endian' if binary else 'ascii'} 1.0\ncomment lvox fuzz seed\n"
            f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    if not binary:
        body = "".join(f"{a:.6g} {b:.6g} {c:.6g}\n" for a, b, c in v) + "".join(f"3 {a} {b} {c}\n" for a, b, c in f)
        return head + body.encode()
    faces = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", 3)])
    faces["n"], faces["i"] = 3, f
    return head + v.astype("<f4").tobytes() + faces.tobytes()


def _stl(v, f, n, binary: bool) -> bytes:
    if binary:
        rec = np.zeros(len(f), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
        rec["n"], rec["v"] = n, v[f]
        return b"lvox fuzz seed".ljust(80, b" ") + np.uint32(len(f)).tobytes() + rec.tobytes()
    out = ["solid room"]
    for tri, nn in zip(f, n):
        out.append(f" facet normal {nn[0]:.6g} {nn[1]:.6g} {nn[2]:.6g}\n  outer loop")
        out += [f"   vertex {a:.6g} {b:.6g} {c:.6g}" for a, b, c in v[tri]]
        out.append("  endloop\n endfacet")
    out.append("endsolid room\n")
    return "\n".join(out).encode()


def _obj(v, f, n) -> bytes:
    lines = ["# lvox fuzz seed", "o room"] + [f"v {a:.6g} {b:.6g} {c:.6g}" for a, b, c in v]
    lines += [f"vn {a:.6g} {b:.6g} {c:.6g}" for a, b, c in n]
    lines += [f"f {a + 1}//{k + 1} {b + 1}//{k + 1} {c + 1}//{k + 1}" for k, (a, b, c) in enumerate(f)]
    return ("\n".join(lines) + "\n").encode()


@functools.lru_cache(maxsize=None)
def mesh_seeds() -> tuple[Seed, ...]:
    """The room as OBJ (with normals), PLY ascii/binary, STL ascii/binary and legacy VTK polydata."""
    v, f, n = _seed_mesh()
    seeds = []

    def add(name, rel, data, kind, header=None):
        seeds.append(Seed(name, {rel: data}, {rel: kind}, _calls_mesh(rel), header={rel: header} if header else {}))

    add("obj", "room.obj", _obj(v, f, n), "text")
    add("ply_ascii", "room.ply", _ply(v, f, False), "text")
    ply = _ply(v, f, True)
    add("ply_binary", "room.ply", ply, "header", _text_header_length(ply, b"end_header\n"))
    add("stl_ascii", "room.stl", _stl(v, f, n, False), "text")
    add("stl_binary", "room.stl", _stl(v, f, n, True), "binary", 84)
    vtk = ("# vtk DataFile Version 3.0\nlvox fuzz seed\nASCII\nDATASET POLYDATA\n"
           f"POINTS {len(v)} float\n" + "\n".join(f"{a:.6g} {b:.6g} {c:.6g}" for a, b, c in v) +
           f"\nPOLYGONS {len(f)} {4 * len(f)}\n" + "\n".join(f"3 {a} {b} {c}" for a, b, c in f) + "\n").encode()
    add("vtk_polydata", "room.vtk", vtk, "text")
    return tuple(seeds)


# ---------------------------------------------------------------------------- scenes and TF files


def _render_tiny(d: Path, rel: str):
    from lvox.render import render
    from lvox.scene import Scene

    def call():
        scene = Scene.load(d / rel)
        return render(scene, "direct", width=8, height=6, spp=1, threads=1)

    return call


def _validate_scene(d: Path, rel: str):
    """What precedes a render, without building anything big: load, every transfer function to core,
    the integrator's settings."""
    from lvox.integrators import validate_settings
    from lvox.scene import Scene

    def call():
        scene = Scene.load(d / rel)
        for v in scene.volumes:
            scene.transfer_function(v).to_core()
        validate_settings(scene.integrator.name, dict(scene.integrator.settings))
        return scene.input_paths()

    return call


def _small_scene_files() -> dict[str, bytes]:
    """A scene that touches every part of the schema: four light types, generator and file meshes,
    npz / raw (with sidecar) / generator volumes, preset / inline / file transfer functions."""
    from lvox.transfer import preset

    v, f, n = _seed_mesh()
    hu = _hu(3, 5, 4)
    npz = io.BytesIO()
    np.savez(npz, hu=hu, spacing=[4.0, 4.0, 4.0], origin=[-6.0, -8.0, -4.0])
    inline = preset("bone").to_json_dict()
    inline.pop("lvox_transfer_function", None)
    scene = {
        "lvox_scene": 1,
        "film": {"width": 8, "height": 6},
        "camera": {"position": [0.0, 275.0, 1080.0], "look_at": [0.0, 240.0, 0.0], "up": [0.0, 1.0, 0.0],
                   "fov_y": 37.0},
        "background": [0.05, 0.05, 0.05],
        "lights": [
            {"type": "point", "position": [0, 400, 300], "intensity": 2e5, "color": [1, 0.9, 0.8]},
            {"type": "spot", "position": [0, 500, 0], "direction": [0, -1, 0], "cone_angle": 30.0, "intensity": 1e5},
            {"type": "directional", "direction": [0.3, -1, -0.2], "intensity": 1.0},
            {"type": "quad", "corner": [-65, 549.5, -52], "edge_u": [130, 0, 0], "edge_v": [0, 0, 105],
             "intensity": 45.0},
        ],
        "meshes": [
            {"name": "room", "source": {"kind": "file", "path": "room.obj"}, "albedo": [0.7, 0.7, 0.7]},
            {"name": "pedestal", "source": {"kind": "generator", "name": "box",
                                            "params": {"size": [200.0, 50.0, 200.0], "center": [0.0, 25.0, -40.0]}},
             "transform": {"translate": [0, 1, 0], "rotate": [0, 15, 0], "scale": 1.0}},
        ],
        "volumes": [
            {"name": "npz", "source": {"kind": "file", "path": "vol.npz"}, "transfer_function": "skin_and_bone",
             "transform": {"translate": [0.0, 150.0, 0.0]}},
            {"name": "raw", "source": {"kind": "raw", "path": "vol.raw", "dims": [4, 5, 3], "dtype": "int16",
                                       "spacing": [3, 3, 3], "intercept": 0},
             "transfer_function": {"file": "tf.json"}, "phase_g": 0.3},
            {"name": "head", "source": {"kind": "generator", "name": "shepp_logan_head",
                                        "params": {"size": [8, 8, 8], "spacing": [4.0, 4.0, 4.0], "supersample": 1}},
             "transfer_function": inline, "transform": {"translate": [100.0, 150.0, 0.0]}},
        ],
        "integrator": {"name": "direct", "settings": {"spp": 1}},
        "seed": 3,
    }
    return {"scene.json": json.dumps(scene, indent=1).encode(), "room.obj": _obj(v, f, n), "vol.npz": npz.getvalue(),
            "vol.raw": hu.astype("<i2").tobytes(), "tf.json": json.dumps(preset("lung").to_json_dict()).encode()}


@functools.lru_cache(maxsize=None)
def scene_seeds() -> tuple[Seed, ...]:
    """The small scene (validated and rendered at 8x6, 1 spp, direct) and the demo scene as ``lvox demo
    --save-scene`` writes it (``Scene.save`` of ``lvox.demo.demo_scene()``; validated, not rendered:
    its 112^3 supersampled head takes seconds to generate)."""
    from lvox.demo import demo_scene

    small = _small_scene_files()
    demo = _folder_bytes(lambda d: demo_scene().save(d / "demo.json"))
    return (
        Seed("small", small, {"scene.json": "json", "tf.json": "json"},
             [("Scene.load+validate", lambda d: _validate_scene(d, "scene.json")),
              ("render_8x6_direct", lambda d: _render_tiny(d, "scene.json"))]),
        Seed("demo", demo, {"demo.json": "json"}, [("Scene.load+validate", lambda d: _validate_scene(d, "demo.json"))]),
    )


def _tf_call(d: Path, rel: str):
    from lvox.transfer import TransferFunction

    def call():
        tf = TransferFunction.load(d / rel)
        tf.to_core()
        return tf.evaluate(np.linspace(-3000.0, 5000.0, 33))

    return call


@functools.lru_cache(maxsize=None)
def transfer_function_seeds() -> tuple[Seed, ...]:
    """Every built-in preset file, as saved by TransferFunction.save."""
    from lvox.transfer import preset, preset_names

    seeds = []
    for name in preset_names():
        files = {f"{name}.json": json.dumps(preset(name).to_json_dict(), indent=2).encode()}
        seeds.append(Seed(f"preset_{name}", files, {f"{name}.json": "json"},
                          [("TransferFunction.load+to_core+evaluate", lambda d, r=f"{name}.json": _tf_call(d, r))]))
    return tuple(seeds)


# --------------------------------------------------------------------------------- drawing cases

#: Family name -> (seed builder, run in a forked child, per-case seconds).
FAMILIES: dict[str, tuple[Callable[[], tuple[Seed, ...]], bool, float]] = {
    "dicom_real": (dicom_real_seeds, False, 10.0),
    "dicom_synthetic": (lambda: dicom_synthetic_seeds(False), False, 10.0),
    "dicom_compressed": (lambda: dicom_synthetic_seeds(True), True, 10.0),
    "raw_real": (raw_real_seeds, False, 10.0),
    "raw_synthetic": (raw_synthetic_seeds, False, 10.0),
    "volume_python": (lambda: volume_seeds("python"), False, 5.0),
    "volume_native": (lambda: volume_seeds("native"), True, 5.0),
    "mesh": (mesh_seeds, True, 5.0),
    "scene": (scene_seeds, False, 10.0),
    "transfer_function": (transfer_function_seeds, False, 10.0),
}


def seeds_of(family: str) -> tuple[Seed, ...]:
    return FAMILIES[family][0]()


def draw_case(family: str, src, *, max_ops: int = 4) -> Case:
    """A case of ``family`` from a harness source (hypothesis or random)."""
    seeds = seeds_of(family)
    seed = seeds[src.integer(0, len(seeds) - 1)]
    target = src.choice(sorted(seed.targets))
    mode = src.choice(_MODES[seed.targets[target]])
    header = seed.header.get(target)
    if mode == "json":
        ops = harness.draw_json_ops(src, max_ops=max_ops)
    elif mode == "text":
        ops = harness.draw_text_ops(src, max_ops=max_ops)
    else:  # bytes, inner
        ops = harness.draw_byte_ops(src, max_ops=max_ops, header=header)
    return Case(family, seed.name, target, mode, ops)


def hypothesis_cases(family: str, *, max_ops: int = 4):
    """A hypothesis strategy of cases of ``family``."""
    from hypothesis import strategies as st

    @st.composite
    def cases(draw):
        return draw_case(family, harness.HypothesisSource(draw), max_ops=max_ops)

    return cases()


def _seed(family: str, name: str) -> Seed:
    return next(s for s in seeds_of(family) if s.name == name)


def mutated(case: Case) -> dict[str, bytes]:
    """The seed's files with the case's target mutated."""
    seed = _seed(case.family, case.seed)
    files = dict(seed.files)
    data = files[case.target]
    header = seed.header.get(case.target)
    if case.mode == "bytes":
        data = harness.mutate_bytes(data, case.ops, header=header)
    elif case.mode == "text":
        limit = header if seed.targets[case.target] == "header" else None
        data = harness.mutate_text(data, case.ops, limit=limit)
    elif case.mode == "json":
        data = harness.dump_json(harness.mutate_json(json.loads(data), case.ops))
    elif case.mode == "inner" and seed.targets[case.target] == "gzip":
        data = gzip.compress(harness.mutate_bytes(gzip.decompress(data), case.ops, header=header), mtime=0)
    elif case.mode == "inner":  # zip: mutate the first member (hu.npy), keep the others
        src = zipfile.ZipFile(io.BytesIO(data))
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w") as z:
            for i, info in enumerate(src.infolist()):
                member = src.read(info)
                z.writestr(info.filename, harness.mutate_bytes(member, case.ops, header=header) if i == 0 else member)
        data = out.getvalue()
    files[case.target] = data
    return files


def write_case(case: Case, folder: Path) -> bytes:
    """Writes the case's files into ``folder``; returns the mutated target's bytes."""
    files = mutated(case)
    for rel, data in files.items():
        p = folder / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    return files[case.target]


def calls(case: Case, folder: Path) -> list[tuple[str, Callable[[], object]]]:
    return [(label, make(folder)) for label, make in _seed(case.family, case.seed).calls]


_WARM: set[str] = set()


def warm(family: str) -> None:
    """Runs every seed of ``family`` once, unmutated, in this process: lazily imported readers (VTK,
    SimpleITK, decoders) are then loaded before a forked child starts, so a case does not pay for them."""
    import tempfile

    if family in _WARM:
        return
    _WARM.add(family)
    for seed in seeds_of(family):
        with tempfile.TemporaryDirectory() as d:
            case = Case(family, seed.name, sorted(seed.targets)[0], "bytes", [])
            write_case(case, Path(d))
            for _label, call in calls(case, Path(d)):
                try:
                    call()
                except Exception:  # noqa: BLE001 -- a seed that fails unmutated fails in the cases too
                    pass


def check(case: Case, **kw) -> None:
    """Runs a case in a fresh temporary folder; AssertionError on any unacceptable outcome."""
    import tempfile

    warm(case.family)
    with tempfile.TemporaryDirectory() as d:
        run(case, Path(d), **kw)


def fuzz_settings(max_examples: int):
    """Hypothesis settings of the fuzz tests: reproducible (derandomized, no database), no deadline
    (the harness has its own), no shrinking unless LVOX_FUZZ_SHRINK=1 (a hang would be re-run dozens of
    times), and LVOX_FUZZ_SCALE multiplies the example count."""
    import os

    from hypothesis import HealthCheck, Phase, settings

    phases = [Phase.explicit, Phase.generate]
    if os.environ.get("LVOX_FUZZ_SHRINK") == "1":
        phases.append(Phase.shrink)
    scale = float(os.environ.get("LVOX_FUZZ_SCALE", "1"))
    return settings(max_examples=max(1, int(max_examples * scale)), deadline=None, derandomize=True, database=None,
                    phases=phases, print_blob=False,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much, HealthCheck.large_base_example])


def run(case: Case, folder: Path, *, isolate: bool | None = None, seconds: float | None = None,
        check: bool = True, **kw) -> list[tuple[str, harness.Outcome, bytes]]:
    """Writes the case into ``folder`` and runs each of its calls; with ``check`` a failing call raises
    AssertionError (harness.guarded), else every outcome is returned."""
    _, iso, secs = FAMILIES[case.family]
    iso = iso if isolate is None else isolate
    secs = secs if seconds is None else seconds
    data = write_case(case, folder)
    results = []
    for label, call in calls(case, folder):
        if check:
            out = harness.guarded(call, seconds=secs, isolate=iso, describe=lambda l=label: case.describe(data, l),
                                  **kw)
        else:
            out = (harness.run_isolated if iso else harness.run_case)(call, seconds=secs, **kw)
        results.append((label, out, data))
    return results


def reproducer(case: Case, data: bytes, label: str) -> str:
    """A Python snippet that rebuilds the case's folder (seed files from this module, the mutated file
    from its bytes) and runs the call."""
    return (
        "import base64, pathlib, sys, tempfile\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "import families\n"
        f"case = families.Case({case.family!r}, {case.seed!r}, {case.target!r}, \"bytes\", [])\n"
        "d = pathlib.Path(tempfile.mkdtemp())\n"
        "families.write_case(case, d)  # the seed, unmutated\n"
        f"(d / {case.target!r}).write_bytes(base64.b64decode({base64.b64encode(data).decode()!r}))\n"
        f"call = dict(families.calls(case, d))[{label!r}]\n"
        "call()\n"
    )
