"""lvox: global-illumination rendering of CT scans.

The scripting API: build or load a :class:`Scene`, :func:`render` it, save the result.
This package never imports Qt or VTK (those live in ``lvox.gui`` and ``lvox.viz``).

Examples
--------
>>> import lvox
>>> scene = lvox.Scene.from_dict({"lvox_scene": 1, "film": {"width": 4, "height": 3},
...                               "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]}})
>>> lvox.render(scene, spp=1).image.shape
(3, 4, 3)
"""

from lvox._core import __version__
from lvox.errors import (
    ImageWriteError,
    LoadError,
    LvoxError,
    LvoxWarning,
    RenderCancelled,
    SceneError,
    SettingsError,
    TransferFunctionError,
)
from lvox.mesh import Mesh
from lvox.integrators import available_integrators, integrator_settings
from lvox.render import render, RenderResult
from lvox.scene import Camera, Film, Scene
from lvox.transfer import preset, preset_names, TransferFunction
from lvox.volume import Volume

__all__ = [
    "__version__", "available_integrators", "Camera", "Film", "ImageWriteError", "integrator_settings",
    "LoadError", "LvoxError", "LvoxWarning", "Mesh", "preset", "preset_names", "render", "RenderCancelled",
    "RenderResult", "Scene", "SceneError", "SettingsError", "TransferFunction", "TransferFunctionError", "Volume",
]
