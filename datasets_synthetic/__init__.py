"""Synthetic test data for lvox: CT phantoms (HU volumes) and triangle-mesh scenes.

Pure numpy and deterministic; all lengths are in millimetres. Volumes are
dicts with ``hu`` (int16, (nz, ny, nx)), ``spacing`` and ``origin``; meshes
are dicts of named parts with ``vertices``, ``faces``, ``albedo`` and
``emission``.
"""

from .meshes import atrium, cornell_room, ground_plane
from .phantoms import homogeneous_box, shepp_logan_head, sphere_shell, step_wedge
from .scenes import demo_scene_dict

__all__ = [
    "atrium",
    "cornell_room",
    "demo_scene_dict",
    "ground_plane",
    "homogeneous_box",
    "shepp_logan_head",
    "sphere_shell",
    "step_wedge",
]
from .dicom_series import write_ct_series, write_enhanced_ct  # noqa: E402  (imports pydicom only when called)
__all__ += ["write_ct_series", "write_enhanced_ct"]
