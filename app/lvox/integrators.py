"""The integrators and their settings, as the core's registry declares them (the one list of names).

Every integrator declares each setting once, beside its settings struct in the C++ core: its type,
default, a one-line doc with the reason for the default, and its range or allowed values. This module
is the Python door to that registry: the CLI types ``--set`` values from it, the app builds its
settings form from it, the bench and README print its tables. The denoise settings, which every
integrator takes and which run in Python, are declared in :mod:`lvox.denoise` and added here.

Examples
--------
>>> available_integrators()
['direct', 'mc', 'pcb', 'pcbex']
>>> spec = integrator_settings("pcbex")["gather_spacing"]
>>> spec["type"], spec["default"], spec["range"]
('int', 0, (0, 64))
>>> validate_settings("pcb", {"lvoxel_size": 2})
Traceback (most recent call last):
...
lvox.errors.SettingsError: integrator 'pcb' has no setting 'lvoxel_size'; its settings are: spp, pass_spp, ...
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from lvox import _core
from lvox.denoise import DENOISE_SETTINGS, split_settings
from lvox.errors import SettingsError

#: Largest film side in pixels and most render threads: the core's limits, defined there once.
MAX_FILM_SIZE: int = _core.MAX_FILM_SIZE
MAX_THREADS: int = _core.MAX_THREADS


def available_integrators() -> list[str]:
    """The integrators this build provides, in the registry's order.

    Examples
    --------
    >>> "pcbex" in available_integrators()
    True
    """
    return list(_core.available_integrators())


def point_cloud_integrators() -> list[str]:
    """The integrators whose preprocessing builds a point cloud (surfels, lvoxels, an octree).

    Examples
    --------
    >>> point_cloud_integrators()
    ['pcb', 'pcbex']
    """
    return list(_core.point_cloud_integrators())


def check_integrator(name: str) -> None:
    """Raises SettingsError for a name the registry does not have, listing those it has.

    Examples
    --------
    >>> check_integrator("nope")
    Traceback (most recent call last):
    ...
    lvox.errors.SettingsError: unknown integrator 'nope'; available: direct, mc, pcb, pcbex
    """
    if name not in available_integrators():
        raise SettingsError(f"unknown integrator {name!r}; available: {', '.join(available_integrators())}")


def integrator_doc(name: str) -> str:
    """One line on what an integrator computes.

    Examples
    --------
    >>> integrator_doc("mc").split(":")[0]
    'the reference'
    """
    check_integrator(name)
    return _core.integrator_doc(name)


@lru_cache(maxsize=None)
def _specs(name: str) -> dict[str, dict[str, Any]]:
    out = dict(_core.integrator_settings(name))
    out.update({k: dict(spec) for k, spec in DENOISE_SETTINGS.items()})
    return out


def _spec(name: str, key: str) -> dict[str, Any]:
    """The spec of one setting; SettingsError naming the integrator and its settings when it has none."""
    check_integrator(name)
    specs = _specs(name)
    if key not in specs:
        raise SettingsError(f"integrator {name!r} has no setting {key!r}; its settings are: {', '.join(specs)}")
    return specs[key]


def integrator_settings(name: str) -> dict[str, dict[str, Any]]:
    """The settings of an integrator: ``{setting: spec}``, in the order the core declares them.

    Each spec has ``default``, ``doc``, ``type`` (``"int"``, ``"float"``, ``"bool"`` or ``"str"``),
    ``choices`` (a list, or None) and ``range`` (``(min, max)``, or None; ``range_open`` says which
    ends are excluded). Every integrator also takes ``denoise`` and ``denoise_guides``.

    Examples
    --------
    >>> spec = integrator_settings("mc")["max_depth"]
    >>> spec["default"], spec["range"], spec["range_open"]
    (-1, (-1, 1024), (False, False))
    >>> integrator_settings("direct")["shadow_estimator"]["choices"]
    ['march', 'ratio']
    >>> integrator_settings("mc")["denoise"]["choices"]
    ['none', 'oidn']
    """
    check_integrator(name)
    return {k: dict(spec) for k, spec in _specs(name).items()}


def format_range(spec: dict[str, Any]) -> str:
    """A spec's allowed values as people write them: ``[1, 1024]``, ``(0, 1]``, ``march | ratio``.

    Examples
    --------
    >>> format_range(integrator_settings("pcbex")["volume_light_threshold"])
    '(0, 1]'
    >>> format_range(integrator_settings("pcbex")["lvoxel_adaptive"])
    'true | false'
    """
    if spec.get("choices"):
        return " | ".join(spec["choices"])
    if spec["type"] == "bool":
        return "true | false"
    if spec.get("range") is None:
        return ""
    lo, hi = spec["range"]
    lo_open, hi_open = spec.get("range_open") or (False, False)

    def num(v):
        if isinstance(v, int):
            return str(v)
        return "inf" if v == float("inf") else "-inf" if v == float("-inf") else f"{v:.9g}"

    return f"{'(' if lo_open else '['}{num(lo)}, {num(hi)}{')' if hi_open else ']'}"


def validate_settings(name: str, settings: dict[str, Any]) -> dict[str, Any]:
    """Checks setting names, types, ranges and choices against the registry (the integrator is not
    built); returns them coerced to their types: a whole float becomes an int for an integer setting
    (JSON writes ``4.0`` as readily as ``4``).

    Examples
    --------
    >>> validate_settings("direct", {"spp": 4.0})
    {'spp': 4}
    >>> validate_settings("direct", {"spp": 0})
    Traceback (most recent call last):
    ...
    lvox.errors.SettingsError: integrator 'direct': spp must be in [1, 1048576], got 0
    """
    check_integrator(name)
    for key in settings:
        _spec(name, key)
    _, own = split_settings(settings)  # the denoise settings are checked there, the integrator's own by the core
    try:
        core = _core.validate_settings(name, own)
    except ValueError as e:
        raise SettingsError(str(e)) from None
    return {k: (core[k] if k in core else v) for k, v in settings.items()}


def parse_setting(name: str, key: str, text: str) -> Any:
    """A setting's value from text (``--set key=text``), typed by its spec and then validated.

    Examples
    --------
    >>> parse_setting("pcbex", "gather_spacing", "2"), parse_setting("pcbex", "cluster_cut", "1")
    (2, 1.0)
    >>> parse_setting("pcbex", "lvoxel_adaptive", "false"), parse_setting("mc", "denoise", "oidn")
    (False, 'oidn')
    >>> parse_setting("pcbex", "gather_spacing", "two")
    Traceback (most recent call last):
    ...
    lvox.errors.SettingsError: setting 'gather_spacing' of integrator 'pcbex' is an int, got 'two'
    """
    kind = _spec(name, key)["type"]
    value: Any = text
    try:
        if kind == "bool":
            if text.lower() not in ("true", "false", "1", "0", "yes", "no", "on", "off"):
                raise ValueError(text)
            value = text.lower() in ("true", "1", "yes", "on")
        elif kind == "int":
            value = int(text)
        elif kind == "float":
            value = float(text)
    except ValueError:
        raise SettingsError(f"setting {key!r} of integrator {name!r} is {'an' if kind == 'int' else 'a'} {kind}, "
                            f"got {text!r}") from None
    return validate_settings(name, {key: value})[key]


def _default_text(spec: dict[str, Any]) -> str:
    v = spec["default"]
    return str(v).lower() if isinstance(v, bool) else str(v)


def settings_table(integrator: str, markdown: bool = False) -> str:
    """An integrator's settings as a table: name, type, default, allowed values, what each does
    (``lvox render --list-settings NAME`` prints it; the README holds the Markdown form).

    Examples
    --------
    >>> print(settings_table("mc").splitlines()[0])
    mc: the reference: unbiased volumetric path tracing (delta and ratio tracking, NEE with MIS)
    >>> "| `max_depth` | int | -1 | [-1, 1024] |" in settings_table("mc", markdown=True)
    True
    """
    specs = integrator_settings(integrator)
    if markdown:
        lines = ["| setting | type | default | allowed | what it does, and why the default |", "|---|---|---|---|---|"]
        lines += [f"| `{k}` | {s['type']} | {_default_text(s)} | {format_range(s).replace('|', chr(92) + '|')} | {s['doc']} |"
                  for k, s in specs.items()]
        return "\n".join(lines)
    width = max(len(k) for k in specs)
    lines = [f"{integrator}: {integrator_doc(integrator)}", ""]
    for k, s in specs.items():
        lines.append(f"  {k:<{width}}  {s['type']:<5}  default {_default_text(s)}  {format_range(s)}")
        lines.append(f"  {'':<{width}}  {s['doc']}")
    return "\n".join(lines)
