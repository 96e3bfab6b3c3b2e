"""Contact sheet of the transfer-function presets: every built-in preset rendered once on one scan,
the tiles side by side with each preset's name written under its tile.

The scan is a data file or folder lvox reads (a DICOM series, a volume file, a scene file: its first
volume) or, without one, the demo's synthetic head phantom in its Cornell room. The names are drawn
with a tiny built-in bitmap font (3x5 pixels a glyph, scaled with the tile), so the sheet looks the
same on every machine, with or without fonts installed.

Examples
--------
>>> from lvox.scene import Scene
>>> scan = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, -200, 0], "look_at": [0, 0, 0], "up": [0, 0, 1]},
...                         "volumes": [{"source": {"kind": "generator", "name": "homogeneous_box"}}]})
>>> import tempfile, pathlib
>>> with tempfile.TemporaryDirectory() as d:
...     out = contact_sheet(scan, pathlib.Path(d, "sheet.png"), width=16, height=12, spp=1, presets=["bone"])
...     out.name
'sheet.png'
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from lvox.errors import LvoxError
from lvox.scene import Camera, Scene
from lvox.transfer import preset, preset_names

# 3x5 glyphs, rows top to bottom, "#" lit. Lower case is drawn as upper case.
_GLYPHS = {
    "A": (".#.", "#.#", "###", "#.#", "#.#"), "B": ("##.", "#.#", "##.", "#.#", "##."),
    "C": (".##", "#..", "#..", "#..", ".##"), "D": ("##.", "#.#", "#.#", "#.#", "##."),
    "E": ("###", "#..", "##.", "#..", "###"), "F": ("###", "#..", "##.", "#..", "#.."),
    "G": (".##", "#..", "#.#", "#.#", ".##"), "H": ("#.#", "#.#", "###", "#.#", "#.#"),
    "I": ("###", ".#.", ".#.", ".#.", "###"), "J": ("..#", "..#", "..#", "#.#", ".#."),
    "K": ("#.#", "#.#", "##.", "#.#", "#.#"), "L": ("#..", "#..", "#..", "#..", "###"),
    "M": ("#.#", "###", "###", "#.#", "#.#"), "N": ("##.", "#.#", "#.#", "#.#", "#.#"),
    "O": (".#.", "#.#", "#.#", "#.#", ".#."), "P": ("##.", "#.#", "##.", "#..", "#.."),
    "Q": (".#.", "#.#", "#.#", "##.", ".##"), "R": ("##.", "#.#", "##.", "#.#", "#.#"),
    "S": (".##", "#..", ".#.", "..#", "##."), "T": ("###", ".#.", ".#.", ".#.", ".#."),
    "U": ("#.#", "#.#", "#.#", "#.#", "###"), "V": ("#.#", "#.#", "#.#", "#.#", ".#."),
    "W": ("#.#", "#.#", "###", "###", "#.#"), "X": ("#.#", "#.#", ".#.", "#.#", "#.#"),
    "Y": ("#.#", "#.#", ".#.", ".#.", ".#."), "Z": ("###", "..#", ".#.", "#..", "###"),
    "0": ("###", "#.#", "#.#", "#.#", "###"), "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("##.", "..#", ".#.", "#..", "###"), "3": ("##.", "..#", ".#.", "..#", "##."),
    "4": ("#.#", "#.#", "###", "..#", "..#"), "5": ("###", "#..", "##.", "..#", "##."),
    "6": (".##", "#..", "###", "#.#", "###"), "7": ("###", "..#", ".#.", ".#.", ".#."),
    "8": ("###", "#.#", "###", "#.#", "###"), "9": ("###", "#.#", "###", "..#", "##."),
    "_": ("...", "...", "...", "...", "###"), "-": ("...", "...", "###", "...", "..."),
    ".": ("...", "...", "...", "...", ".#."), " ": ("...", "...", "...", "...", "..."),
    "?": ("##.", "..#", ".#.", "...", ".#."),
}
_GLYPH_W, _GLYPH_H = 3, 5


def text_scale(width: int) -> int:
    """The pixel size of the label font under a tile ``width`` pixels wide (1 up to 95 px, then one
    more per 96).

    Examples
    --------
    >>> text_scale(32), text_scale(192)
    (1, 2)
    """
    return max(1, int(width) // 96)


def label_height(width: int) -> int:
    """Height in pixels of the label strip under a tile ``width`` pixels wide.

    Examples
    --------
    >>> label_height(32), label_height(192)
    (7, 14)
    """
    return (_GLYPH_H + 2) * text_scale(width)


def draw_text(image: np.ndarray, x: int, y: int, text: str, *, scale: int = 1, color=(1.0, 1.0, 1.0)) -> int:
    """Draws ``text`` into an H x W x 3 float image in place with the built-in 3x5 font, its top-left
    corner at pixel (x, y), clipped at the image's edges; returns the x just past the text.

    Examples
    --------
    >>> import numpy as np
    >>> im = np.zeros((5, 8, 3), np.float32)
    >>> draw_text(im, 0, 0, "l1")
    8
    >>> int(im[..., 0].sum())  # lit pixels: L has 7, 1 has 8
    15
    """
    h, w = image.shape[:2]
    for ch in text:
        glyph = _GLYPHS.get(ch.upper(), _GLYPHS["?"])
        for gy, row in enumerate(glyph):
            for gx, c in enumerate(row):
                if c == "#":
                    y0, x0 = y + gy * scale, x + gx * scale
                    if y0 < h and x0 < w and y0 + scale > 0 and x0 + scale > 0:
                        image[max(y0, 0):y0 + scale, max(x0, 0):x0 + scale] = color
        x += (_GLYPH_W + 1) * scale
    return x


def tile_layout(count: int, columns: int | None = None) -> tuple[int, int]:
    """(columns, rows) of a sheet of ``count`` tiles: ``columns`` when given, else the square root,
    rounded up.

    Examples
    --------
    >>> tile_layout(6), tile_layout(6, 2), tile_layout(1)
    ((3, 2), (2, 3), (1, 1))
    """
    if count < 1:
        raise LvoxError("a contact sheet needs at least one preset")
    cols = int(columns) if columns else math.ceil(math.sqrt(count))
    if cols < 1:
        raise LvoxError(f"columns must be >= 1, got {columns}")
    cols = min(cols, count)
    return cols, math.ceil(count / cols)


def _framed_camera(volume, fov_y: float = 30.0) -> dict:
    """The app's camera for a scan (in front, superior up), framing what is denser than air in it
    rather than the whole field of view (a head in a 512 mm square of air fills the tile)."""
    from lvox.model.session import scan_camera
    from lvox.volume import Volume

    mask = volume.hu > -400
    if not mask.any():
        return scan_camera(volume, fov_y)
    k, j, i = (np.flatnonzero(mask.any(axis=a)) for a in ((1, 2), (0, 2), (0, 1)))
    sub = volume.hu[k[0]:k[-1] + 1, j[0]:j[-1] + 1, i[0]:i[-1] + 1]
    shift = np.eye(4)
    shift[:3, 3] = [i[0], j[0], k[0]]
    return scan_camera(Volume(np.ascontiguousarray(sub), volume.world_from_voxel @ shift), fov_y)


def _scan_scene(scan, downsample: int | None) -> Scene:
    """The scene a contact sheet renders: one around a scan, the scene file itself, or the demo."""
    if scan is None:  # the library never reaches for the synthetic data itself (the CLI passes the demo)
        raise LvoxError("no scan to render the presets on: give a scan's path, a scene file or a Scene "
                        "(lvox.demo.demo_head_close_up() is the demo's head phantom)")
    if isinstance(scan, Scene):
        if not scan.volumes:
            raise LvoxError("the scene has no volume to render the presets on", path=scan.source_path)
        return scan
    from lvox.model.session import read_data

    path = Path(scan)
    scene, volume = read_data(path)
    if volume is None:
        raise LvoxError("not a scan: it holds no volume to render the presets on", path=path)
    if scene.volumes[0].source.kind == "file" and scene.source_path is None:  # a scan, not a scene file
        ds = downsample or max(1, math.ceil(max(volume.dims) / 256))
        update = {"camera": Camera(**_framed_camera(volume))}
        if ds > 1:
            entry = scene.volumes[0]
            source = entry.source.model_copy(update={"downsample": ds})
            update["volumes"] = [entry.model_copy(update={"source": source}), *scene.volumes[1:]]
        scene = scene.model_copy(update=update)
    return scene


def _check_out(out: Path) -> None:
    if out.is_dir():
        raise LvoxError("output is an existing folder; give a file name", path=out)
    if not out.parent.resolve().is_dir():
        raise LvoxError(f"output folder {str(out.parent)!r} does not exist", path=out)
    if not os.access(out.parent.resolve(), os.W_OK | os.X_OK):
        raise LvoxError(f"output folder {str(out.parent)!r} is not writable", path=out)


def render_tiles(scan, *, width: int = 192, height: int = 144, integrator: str = "pcbex", spp: int = 4,
                 presets: Sequence[str] | None = None, downsample: int | None = None, seed: int | None = None,
                 threads: int | None = None, progress: Callable[[str, float], None] | None = None
                 ) -> list[tuple[str, np.ndarray, float]]:
    """Renders each preset once on the scan: a list of (name, H x W x 3 linear image, seconds).

    ``scan`` is a path (a scan or a scene file), a :class:`~lvox.scene.Scene` (its first volume's
    transfer function is replaced) or None (the demo's head phantom). A preset's ``phase_g`` is used
    for the volume when the preset has one; ``progress`` is called with each name and its seconds.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> scan = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, -200, 0], "look_at": [0, 0, 0], "up": [0, 0, 1]},
    ...                         "volumes": [{"source": {"kind": "generator", "name": "homogeneous_box"}}]})
    >>> [(name, image.shape) for name, image, _ in render_tiles(scan, width=8, height=6, spp=1, presets=["lung"])]
    [('lung', (6, 8, 3))]
    """
    import lvox

    names = list(presets) if presets is not None else preset_names()
    for name in names:
        preset(name)  # an unknown name fails before anything renders
    base = _scan_scene(scan, downsample)
    tiles = []
    for name in names:
        tf = preset(name)
        entry = base.volumes[0]
        update = {"transfer_function": name}
        if tf.phase_g is not None:
            update["phase_g"] = tf.phase_g
        scene = base.model_copy(update={"volumes": [entry.model_copy(update=update), *base.volumes[1:]]})
        r = lvox.render(scene, integrator, width=width, height=height, seed=seed, threads=threads, spp=spp)
        seconds = r.total_seconds
        tiles.append((name, np.asarray(r.image, dtype=np.float32), seconds))
        if progress is not None:
            progress(name, seconds)
    return tiles


def assemble(tiles: Sequence[tuple[str, np.ndarray]], *, columns: int | None = None,
             exposure: float = 0.0) -> np.ndarray:
    """Tiles images (name, H x W x 3 linear) row by row, each with its name in a strip under it;
    returns the sheet (linear RGB; the labels are white, scaled by ``2**-exposure`` so that an
    exposure applied when the sheet is written leaves them white).

    Examples
    --------
    >>> import numpy as np
    >>> sheet = assemble([("a", np.zeros((6, 8, 3), np.float32))] * 3)
    >>> sheet.shape  # 2 x 2 tiles of 6 + 7 rows
    (26, 16, 3)
    """
    h, w = tiles[0][1].shape[:2]
    cols, rows = tile_layout(len(tiles), columns)
    scale = text_scale(w)
    lh = label_height(w)
    sheet = np.zeros((rows * (h + lh), cols * w, 3), np.float32)
    white = 2.0 ** -exposure
    for n, (name, image) in enumerate((t[0], t[1]) for t in tiles):
        if image.shape[:2] != (h, w):
            raise LvoxError(f"tile {name!r} is {image.shape[1]}x{image.shape[0]}, not {w}x{h} like the first")
        y, x = (n // cols) * (h + lh), (n % cols) * w
        sheet[y:y + h, x:x + w] = image[..., :3]
        strip = sheet[y + h:y + h + lh, x:x + w]
        strip[:] = 0.02 * white
        text_w = len(name) * (_GLYPH_W + 1) * scale - scale
        draw_text(strip, max(scale, (w - text_w) // 2), scale, name, scale=scale, color=(white, white, white))
    return sheet


def contact_sheet(scan, out_png: str | os.PathLike, *, width: int = 192, height: int = 144,
                  integrator: str = "pcbex", spp: int = 4, presets: Sequence[str] | None = None,
                  columns: int | None = None, exposure: float = 0.0, downsample: int | None = None,
                  seed: int | None = None, threads: int | None = None,
                  progress: Callable[[str, float], None] | None = None) -> Path:
    """Renders every preset (or ``presets``) once on one scan and writes them as one image, tiled
    ``columns`` wide (default: the square root of their number, rounded up), each preset's name under
    its tile. Returns the path written (atomically).

    Parameters
    ----------
    scan : path, Scene or None
        A scan lvox reads (DICOM folder, volume file; framed from the front, downsampled to at most
        256 voxels an axis unless ``downsample`` is given), or a scene file or Scene (its first
        volume; ``lvox.demo.demo_head_close_up()`` is the demo's head phantom, what the CLI uses
        without ``--scan``).
    out_png : path
        The sheet (.png; .tif or .exr work too). Its folder must exist.
    width, height : int
        Size of each tile in pixels; the label strip adds ``label_height(width)`` rows under each.
    integrator, spp
        How each tile is rendered.

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> scan = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, -200, 0], "look_at": [0, 0, 0], "up": [0, 0, 1]},
    ...                         "volumes": [{"source": {"kind": "generator", "name": "homogeneous_box"}}]})
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = contact_sheet(scan, pathlib.Path(d, "s.png"), width=8, height=6, spp=1, presets=["bone", "lung"])
    ...     p.suffix
    '.png'
    """
    from lvox.io.image import write_image

    out = Path(out_png)
    _check_out(out)
    if width < 1 or height < 1:
        raise LvoxError(f"tile size must be at least 1x1, got {width}x{height}")
    tiles = render_tiles(scan, width=width, height=height, integrator=integrator, spp=spp, presets=presets,
                         downsample=downsample, seed=seed, threads=threads, progress=progress)
    sheet = assemble([(n, im) for n, im, _ in tiles], columns=columns, exposure=exposure)
    return Path(write_image(out, sheet, exposure=exposure))
