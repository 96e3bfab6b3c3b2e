# PyInstaller recipe for the lvox app. From the repository root, in an environment where
# `pip install ".[gui]" pyinstaller` ran:   pyinstaller packaging/lvox.spec
# The app lands in dist/lvox/ (run dist/lvox/lvox [PATH]). See packaging/README.md.
# -*- mode: python -*-
import importlib.util

from PyInstaller.utils.hooks import collect_data_files, copy_metadata

# lvox's presets (JSON) and its entry points (the generators scene files name) travel as data.
datas = collect_data_files("lvox") + copy_metadata("lvox")
# The C++ core, found where Python finds it (an editable install keeps it in the build folder).
binaries = [(importlib.util.find_spec("lvox._core").origin, "lvox")]

a = Analysis(
    ["lvox_app.py"],
    pathex=[],
    binaries=binaries,
    datas=datas,
    # Imported lazily or by name, so PyInstaller's scan of the imports cannot see them.
    hiddenimports=["lvox._core", "lvox.gui.main_window", "lvox.gui.preview_panel", "lvox.viz.preview",
                   "lvox.viz.overlays", "lvox.viz.qt_view", "datasets_synthetic.meshes", "datasets_synthetic.phantoms",
                   "pyvistaqt", "vtkmodules.all", "flip_evaluator"],
    excludes=["mitsuba", "drjit", "tkinter"],  # pyvista's colours need matplotlib: it stays
)
pyz = PYZ(a.pure)
exe = EXE(pyz, a.scripts, [], exclude_binaries=True, name="lvox", console=False)
coll = COLLECT(exe, a.binaries, a.datas, name="lvox")
