"""The texels of a scene's environment light, ready for the core: a constant, a map file (EXR, HDR,
float TIFF or PFM; read from its file each time the scene is assembled) or the built-in sky."""

from __future__ import annotations

import numpy as np

from lvox.io.image import read_environment_map
from lvox.scene import EnvironmentLight, Scene
from lvox.sky import sky_texels


def environment_texels(scene: Scene, light: EnvironmentLight) -> np.ndarray:
    """The light's lat-long map before its color x intensity: ones (1 x 1) for a constant light.

    Raises :class:`lvox.errors.LoadError` naming the map file when it cannot be used.

    Examples
    --------
    >>> from lvox.scene import Camera
    >>> s = Scene(camera=Camera(position=(0, 0, 1), look_at=(0, 0, 0)))
    >>> environment_texels(s, EnvironmentLight()).shape, environment_texels(s, EnvironmentLight(map="builtin:sky")).shape
    ((1, 1, 3), (129, 256, 3))
    """
    if light.constant:
        return np.ones((1, 1, 3), np.float32)
    if light.builtin:
        return sky_texels()
    # A LoadError names the map file and what is wrong with it.
    return read_environment_map(scene.resolve(light.map))
