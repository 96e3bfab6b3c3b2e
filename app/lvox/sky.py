"""The sky lvox ships: a generated HDR latitude-longitude map (no file, no download), so the demo,
the app and scripts have an environment light without one of their own.

A clear day in Mitsuba 3's ``envmap`` layout (top row the +Y zenith, row ``(H - 1) / 2`` the horizon):
a blue zenith fading to a pale horizon, a soft glow around a sun 40 degrees up, a sun disc 2.5 degrees
across (soft-edged, so that a few texels hold it and importance sampling finds it) and a dull ground
below the horizon. Scaled so that a horizontal surface under the open sky receives an irradiance
of 3 (luminance), the same as the app's sun.
"""

from __future__ import annotations

import functools

import numpy as np

#: Where the sun sits in the map's frame: elevation and azimuth (phi, from -Z toward +X), degrees.
SUN_ELEVATION, SUN_AZIMUTH = 40.0, 45.0
#: The irradiance the sky gives a surface facing +Y (luminance), as the app's sun gives.
HORIZONTAL_IRRADIANCE = 3.0

_ZENITH = np.array([0.20, 0.38, 0.85])
_HORIZON = np.array([0.80, 0.85, 0.95])
_GLOW = np.array([1.00, 0.85, 0.60])
_SUN = np.array([1.00, 0.93, 0.80])
_GROUND = np.array([0.30, 0.27, 0.24])
_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def map_directions(width: int, height: int) -> np.ndarray:
    """Unit directions (H x W x 3) of a lat-long map's texel centres in its own frame (Mitsuba's
    ``envmap``: texel-centred in phi, row y at theta = y pi / (H - 1)).

    Examples
    --------
    >>> d = map_directions(8, 5)
    >>> (d[0, 0] + 0.0).round(6).tolist(), (d[2, 4] + 0.0).round(6).tolist()  # the zenith row; the horizon
    ([0.0, 1.0, 0.0], [-0.382683, 0.0, 0.92388])
    """
    theta = np.linspace(0.0, np.pi, height) if height > 1 else np.array([np.pi / 2])
    phi = (np.arange(width) + 0.5) / width * 2.0 * np.pi
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    return np.stack([np.sin(phi)[None, :] * st, np.broadcast_to(ct, (height, width)),
                     -np.cos(phi)[None, :] * st], axis=-1)


def horizontal_irradiance(texels: np.ndarray) -> float:
    """Irradiance (luminance) that a lat-long map gives a surface facing its +Y pole, by quadrature
    over its texels (each row weighted by its band of solid angle).

    Examples
    --------
    >>> round(horizontal_irradiance(np.ones((513, 1024, 3))), 3)  # a uniform sky of radiance 1: pi
    3.142
    """
    h, w = texels.shape[:2]
    theta = np.linspace(0.0, np.pi, h)
    # Solid angle of each row's band (half a row spacing on each side), clipped at the poles.
    edges = np.clip(np.concatenate([[0.0], 0.5 * (theta[1:] + theta[:-1]), [np.pi]]), 0.0, np.pi)
    band = (np.cos(edges[:-1]) - np.cos(edges[1:])) * 2.0 * np.pi / w
    lum = texels[..., :3] @ _LUMINANCE
    cos_up = np.maximum(np.cos(theta), 0.0)
    return float((lum * (band * cos_up)[:, None]).sum())


@functools.lru_cache(maxsize=4)
def _sky(width: int, height: int) -> np.ndarray:
    d = map_directions(width, height)
    up = d[..., 1:2]
    e, a = np.radians(SUN_ELEVATION), np.radians(SUN_AZIMUTH)
    sun = np.array([np.sin(a) * np.cos(e), np.sin(e), -np.cos(a) * np.cos(e)])
    cos_gamma = np.clip(d @ sun, -1.0, 1.0)[..., None]
    sky = _ZENITH + (_HORIZON - _ZENITH) * (1.0 - np.clip(up, 0.0, 1.0)) ** 4
    sky = sky + 0.6 * _GLOW * np.exp((cos_gamma - 1.0) / 0.02)
    # The sun: a disc of 1.25 degrees radius with a soft edge, far brighter than the sky.
    gamma = np.degrees(np.arccos(cos_gamma))
    sky = sky + 400.0 * _SUN * np.clip((1.75 - gamma) / 1.0, 0.0, 1.0)
    # The ground below the horizon, blended over a couple of degrees.
    above = np.clip(up / np.sin(np.radians(2.0)) * 0.5 + 0.5, 0.0, 1.0)
    texels = sky * above + _GROUND * (1.0 - above)
    texels *= HORIZONTAL_IRRADIANCE / horizontal_irradiance(texels)
    out = texels.astype(np.float32)
    out.setflags(write=False)
    return out


def sky_texels(width: int = 256, height: int = 129) -> np.ndarray:
    """The built-in sky as linear RGB radiance, H x W x 3 float32 (read-only; copy to edit).

    Examples
    --------
    >>> t = sky_texels()
    >>> t.shape, round(horizontal_irradiance(t), 3)
    ((129, 256, 3), 3.0)
    >>> bool(t[0].mean() < t.max() / 100)  # the zenith is far dimmer than the sun
    True
    """
    if width < 8 or height < 5:
        raise ValueError(f"the sky needs at least 8 x 5 texels, got {width} x {height}")
    return _sky(int(width), int(height))
