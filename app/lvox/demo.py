"""The demo: lvox's embedded default scene (a CT head phantom in a Cornell room under a quad
light), built from ``datasets_synthetic``. This and ``lvox.bench`` are the only modules of lvox
that import that package; the library proper never does."""

from __future__ import annotations

from lvox.scene import Scene


#: The built-in sky over the demo room, its sun in front of the room and high, shining in.
DEMO_SKY = {"type": "environment", "map": "builtin:sky", "rotate": [0.0, 200.0, 0.0]}


def demo_scene(sky: bool = False) -> Scene:
    """The demo scene as an lvox Scene (editable; save it with ``.save(path)``); ``sky``: lit by the
    built-in sky (through the ceiling opening and the open front) instead of the ceiling light.

    Examples
    --------
    >>> s = demo_scene()
    >>> s.film.width, s.film.height, s.volumes[0].source.name
    (320, 240, 'shepp_logan_head')
    >>> demo_scene(sky=True).lights[0].map
    'builtin:sky'
    """
    from datasets_synthetic.scenes import demo_scene_dict

    data = demo_scene_dict()
    if sky:
        data["lights"] = [dict(DEMO_SKY)]
    return Scene.from_dict(data)


def demo_head_close_up() -> Scene:
    """The demo with the camera closer, so that its head phantom fills the view (the presets' contact
    sheet renders it when given no scan).

    Examples
    --------
    >>> demo_head_close_up().camera.position
    (0.0, 175.0, 560.0)
    """
    from lvox.scene import Camera

    return demo_scene().model_copy(update={"camera": Camera(position=(0.0, 175.0, 560.0), look_at=(0.0, 165.0, -40.0),
                                                             up=(0.0, 1.0, 0.0), fov_y=36.0)})
