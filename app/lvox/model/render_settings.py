"""What the render panel chooses: integrator, quality preset, resolution, and settings on top."""

from __future__ import annotations

from dataclasses import dataclass, field

from lvox.errors import SettingsError
from lvox.integrators import check_integrator, MAX_FILM_SIZE

#: The settings behind each quality preset, per integrator (everything else at its default; an
#: integrator not named here renders a quality at its defaults).
QUALITY: dict[str, dict[str, dict]] = {
    "preview": {"pcbex": {"spp": 1, "gather_samples": 32, "volume_gather_samples": 1, "lvoxel_min_size": 2.0},
                "pcb": {"spp": 1, "gather_samples": 32},
                "mc": {"spp": 8, "pass_spp": 1, "max_depth": 2},
                "direct": {"spp": 2}},
    # Final pcbex: its defaults (among them no lvoxel finer than 2 pixels: a 512²-slice head CT at 320x240
    # in 2.1 s against 3.8 s at 1 pixel, FLIP 0.0091 both).
    "final": {"pcbex": {}, "pcb": {}, "mc": {"spp": 256, "pass_spp": 8, "max_depth": 2},
              "direct": {"spp": 16}},
}


#: What a quality preset set before and no longer does: a scene saved then still carries it, and it is
#: read as the preset's, not as the user's override (final pcbex set lvoxel_footprint 1 until 2026-12-22,
#: when the core's default became 2).
FORMER_QUALITY: dict[str, dict[str, dict]] = {"final": {"pcbex": {"lvoxel_footprint": 1.0}}}


def denoise_settings(quality: str) -> dict:
    """What the panel's "denoise" box adds at a quality: OIDN, with prefiltered guides for final renders
    (the better image when the time of three filter runs is small beside the render's).

    Examples
    --------
    >>> denoise_settings("preview")
    {'denoise': 'oidn', 'denoise_guides': 'raw'}
    """
    return {"denoise": "oidn", "denoise_guides": "prefilter" if quality == "final" else "raw"}


@dataclass
class RenderSettings:
    """The render panel's choice; :meth:`settings` is what goes to :func:`lvox.render`.

    Examples
    --------
    >>> RenderSettings("mc", "preview", overrides={"spp": 4}).settings()
    {'spp': 4, 'pass_spp': 1, 'max_depth': 2}
    >>> RenderSettings("mc", "preview", denoise=True).settings()["denoise"]
    'oidn'
    >>> RenderSettings("nope")
    Traceback (most recent call last):
    ...
    lvox.errors.SettingsError: unknown integrator 'nope'; available: direct, mc, pcb, pcbex
    """

    integrator: str = "pcbex"
    quality: str = "preview"
    width: int = 320
    height: int = 240
    overrides: dict = field(default_factory=dict)
    denoise: bool = False

    @classmethod
    def from_scene_settings(cls, integrator: str, quality: str, width: int, height: int,
                            settings: dict) -> "RenderSettings":
        """The panel's choice for a scene's integrator settings: ``denoise: oidn`` becomes the box, the
        guides stay an override only where they differ from what the box implies, and so does every
        setting that the quality preset already gives (a saved "final" render opens as "final").

        Examples
        --------
        >>> r = RenderSettings.from_scene_settings("mc", "preview", 64, 48, {"spp": 4, "denoise": "oidn"})
        >>> r.denoise, r.overrides
        (True, {'spp': 4})
        >>> RenderSettings.from_scene_settings("mc", "final", 64, 48, {"spp": 256, "max_depth": 2}).overrides
        {}
        >>> RenderSettings.from_scene_settings("pcbex", "final", 64, 48, {"lvoxel_footprint": 1.0}).overrides
        {}
        """
        overrides = dict(settings)
        denoise = overrides.pop("denoise", "none") == "oidn"
        if denoise and overrides.get("denoise_guides") == denoise_settings(quality)["denoise_guides"]:
            overrides.pop("denoise_guides")
        preset = QUALITY.get(quality, {}).get(integrator, {})
        former = FORMER_QUALITY.get(quality, {}).get(integrator, {})
        overrides = {k: v for k, v in overrides.items()
                     if (k not in preset or preset[k] != v) and not (k not in preset and former.get(k) == v)}
        return cls(integrator, quality, width, height, overrides, denoise)

    def __post_init__(self) -> None:
        check_integrator(self.integrator)
        if self.quality not in QUALITY:
            raise SettingsError(f"unknown quality {self.quality!r}; qualities: {', '.join(QUALITY)}")
        if not (1 <= self.width <= MAX_FILM_SIZE and 1 <= self.height <= MAX_FILM_SIZE):
            raise SettingsError(f"width and height must be in [1, {MAX_FILM_SIZE}], got {self.width}x{self.height}")

    def settings(self) -> dict:
        """The quality preset's settings with the overrides on top.

        Examples
        --------
        >>> RenderSettings("mc", "final").settings()
        {'spp': 256, 'pass_spp': 8, 'max_depth': 2}
        """
        return {**QUALITY[self.quality].get(self.integrator, {}), **(denoise_settings(self.quality) if self.denoise else {}),
                **self.overrides}
