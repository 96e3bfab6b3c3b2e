"""Procedural scenes as plain scene-file data (the JSON form lvox reads), numpy-free.

The mesh and volume generators they name (``cornell_room``, ``shepp_logan_head``, ...) are this
package's functions, registered with lvox through the ``lvox.generators`` entry points.
"""

from __future__ import annotations


def demo_scene_dict(width: int = 320, height: int = 240) -> dict:
    """The demo: a CT head phantom on a pedestal in a Cornell room, under the ceiling's quad light.

    Rendered with global illumination (pcbex). The head (Shepp-Logan-style, 112^3 voxels of 2 mm)
    stands upright and faces the camera; its
    translucent skin and opaque skull come from the ``skin_and_bone`` transfer-function preset.

    Examples
    --------
    >>> d = demo_scene_dict()
    >>> d["lvox_scene"], d["lights"][0]["type"], d["volumes"][0]["source"]["name"]
    (1, 'quad', 'shepp_logan_head')
    """
    room = 550.0
    light_x, light_z = 130.0, 105.0
    return {
        "lvox_scene": 1,
        "film": {"width": width, "height": height},
        "camera": {"position": [0.0, 275.0, 1080.0], "look_at": [0.0, 240.0, 0.0], "up": [0.0, 1.0, 0.0],
                   "fov_y": 37.0},
        "background": [0.0, 0.0, 0.0],
        "lights": [
            {
                "type": "quad",
                # Just below the ceiling opening, emitting downward (edge_u x edge_v = -y).
                "corner": [-light_x / 2, room - 0.5, -light_z / 2],
                "edge_u": [light_x, 0.0, 0.0],
                "edge_v": [0.0, 0.0, light_z],
                "color": [1.0, 0.87, 0.72],
                "intensity": 45.0,
            }
        ],
        "meshes": [
            {"name": "room", "source": {"kind": "generator", "name": "cornell_room",
                                        "params": {"width": room, "height": room, "depth": room}}},
            {"name": "pedestal", "source": {"kind": "generator", "name": "box",
                                            "params": {"size": [200.0, 50.0, 200.0], "center": [0.0, 25.0, -40.0]}},
             "albedo": [0.6, 0.6, 0.62]},
        ],
        "volumes": [
            {
                "name": "head",
                "source": {"kind": "generator", "name": "shepp_logan_head",
                           "params": {"size": [112, 112, 112], "spacing": [2.0, 2.0, 2.0], "supersample": 3}},
                # Phantom axes: +x patient left, +y anterior, +z superior. Stand it up (superior -> +y)
                # with the face toward the camera (+z), on the pedestal.
                "transform": {"rotate": [-90.0, 180.0, 0.0], "translate": [0.0, 50.0 + 112.0, -40.0]},
                "transfer_function": "skin_and_bone",
            }
        ],
        "integrator": {"name": "pcbex", "settings": {}},
        "seed": 7,
    }
