"""The scene a batch renders each scan with: a scene file whose volume's source path is the
placeholder ``{scan}`` (its transfer function, lights, integrator and settings are the batch's), or,
without one, the scene the app builds around a scan; the camera frames each scan as the app does
unless the template fixes it."""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path

from lvox.errors import SceneError

#: The placeholder a template's volume source path holds.
SCAN_PLACEHOLDER = "{scan}"


def default_template() -> dict:
    """The app's scene around a scan (its framing, sun and background) at the app's final pcbex quality.

    Examples
    --------
    >>> t = default_template(); t["volumes"][0]["source"]["path"], t["integrator"]["name"]
    ('{scan}', 'pcbex')
    """
    from lvox.model.render_settings import RenderSettings
    from lvox.model.session import SUN_LIGHT

    return {"lvox_scene": 1, "film": {"width": 320, "height": 240}, "background": [0.02, 0.02, 0.025],
            "lights": [dict(SUN_LIGHT)],
            "volumes": [{"name": "scan", "source": {"kind": "file", "path": SCAN_PLACEHOLDER},
                         "transfer_function": "skin_and_bone"}],
            "integrator": {"name": "pcbex", "settings": RenderSettings("pcbex", "final").settings()}}


#: Keys :func:`read_template` adds to the template (never scene fields): the template file and the
#: index of the ``{scan}`` volume.
TEMPLATE_PATH_KEY, SLOT_KEY = "_template_path", "_scan_slot"


def read_template(path: str | os.PathLike | None) -> dict:
    """The template as scene data (``None``: :func:`default_template`), checked once, before any
    render: one volume's source path is ``{scan}``, and the scene is valid with a scan put there
    (errors are :class:`SceneError` naming the template); the camera may be left out (then each scan
    is framed). Relative paths in it are the template file's; :func:`template_path` and
    :func:`scan_slot` give the file and the ``{scan}`` volume's index.

    Examples
    --------
    >>> t = read_template(None); t["film"], scan_slot(t), template_path(t)
    ({'width': 320, 'height': 240}, 0, None)
    """
    if path is None:
        data, path = default_template(), None
    else:
        path = Path(path).resolve()
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as e:
            raise SceneError(f"{path}: cannot read the template: {e.strerror}") from None
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise SceneError(f"{path}: the template is not JSON: {e}") from None
        if not isinstance(data, dict):
            raise SceneError(f"{path}: the template must be a JSON object (an lvox scene)")
    slots = [i for i, v in enumerate(data.get("volumes") or []) if isinstance(v, dict) and
             isinstance(v.get("source"), dict) and v["source"].get("path") == SCAN_PLACEHOLDER]
    if len(slots) != 1:
        raise SceneError(f"{path}: a batch template needs exactly one volume whose source path is "
                         f"{SCAN_PLACEHOLDER!r} (found {len(slots)})")
    data = {k: v for k, v in data.items() if not k.startswith("_")}
    data[TEMPLATE_PATH_KEY] = None if path is None else str(path)
    data[SLOT_KEY] = slots[0]
    # Checked here, once: a typo in a light or a setting is the template's error, before any render.
    from lvox.scene import Scene

    Scene.from_dict(scene_for(data, Path("/placeholder-scan"))[0], path=path)
    return data


def template_path(template: dict) -> str | None:
    """The template file (relative paths in the scene are its), None for the default template.

    Examples
    --------
    >>> template_path(default_template()) is None
    True
    """
    return template.get(TEMPLATE_PATH_KEY)


def scan_slot(template: dict) -> int:
    """The index of the template's ``{scan}`` volume.

    Examples
    --------
    >>> scan_slot({"volumes": [{"source": {"path": "a.nrrd"}}, {"source": {"path": "{scan}"}}]})
    1
    """
    if SLOT_KEY in template:
        return template[SLOT_KEY]
    return next(i for i, v in enumerate(template["volumes"]) if v["source"].get("path") == SCAN_PLACEHOLDER)


def scene_for(template: dict, scan: str | os.PathLike, overrides: dict | None = None) -> tuple[dict, bool]:
    """The scene data for one scan, with the manifest's overrides; and whether the camera is still to
    be framed (the template gave none). Relative paths stay the template's: load it with
    ``Scene.from_dict(data, path=template_path(template))``.

    Examples
    --------
    >>> data, frame = scene_for(default_template(), "/data/head", {"width": 64, "transfer_function": "bone"})
    >>> data["volumes"][0]["source"]["path"], data["film"]["width"], data["volumes"][0]["transfer_function"], frame
    ('/data/head', 64, 'bone', True)
    """
    slot = scan_slot(template)
    data = copy.deepcopy({k: v for k, v in template.items() if not k.startswith("_")})
    overrides = overrides or {}
    entry = data["volumes"][slot]
    entry["source"] = {**entry["source"], "path": str(Path(scan).resolve())}
    if "transfer_function" in overrides:
        entry["transfer_function"] = copy.deepcopy(overrides["transfer_function"])
    film = dict(data.get("film") or {})
    for key in ("width", "height"):
        if key in overrides:
            film[key] = overrides[key]
    data["film"] = film
    if "seed" in overrides:
        data["seed"] = overrides["seed"]
    integrator = dict(data.get("integrator") or {})
    if "integrator" in overrides and overrides["integrator"] != integrator.get("name"):
        integrator = {"name": overrides["integrator"], "settings": {}}
    if "settings" in overrides:
        settings = integrator.get("settings")
        integrator["settings"] = {**(settings if isinstance(settings, dict) else {}), **overrides["settings"]}
    data["integrator"] = integrator
    frame = "camera" not in data
    if frame:  # a stand-in until the scan's bounds are known (the scene format needs a camera)
        data["camera"] = {"position": [0.0, -1.0, 0.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0]}
    return data, frame


def framed_camera(volume, fov_y: float = 40.0) -> dict:
    """The app's camera for a scan: in front of the patient (LPS -y), superior up, framing it.

    Examples
    --------
    >>> import numpy as np
    >>> from lvox.volume import Volume
    >>> framed_camera(Volume.from_spacing(np.zeros((4, 4, 4), np.int16)))["up"]
    [0.0, 0.0, 1.0]
    """
    from lvox.model.session import scan_camera

    return scan_camera(volume, fov_y)
