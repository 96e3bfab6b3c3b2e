"""The render panel's lighting box: sun, the built-in sky, overcast, or a scene file's own lights
(view -> model and model -> view), and a render under the sky that shows it."""

from __future__ import annotations

import json

import numpy as np

# First: it skips this module, saying what to install, where Qt cannot open a window.
from qt_fixtures import _own_config, phantom_scene, save_screenshot, window  # noqa: F401, I001

from lvox.model.session import OVERCAST_LIGHT, SKY_LIGHT, lighting_of  # noqa: E402


def _render(qtbot, window):
    panel = window.render_panel
    panel.start()
    qtbot.waitUntil(lambda: panel.task is not None and panel.task.status != "running", timeout=120_000)
    qtbot.wait(100)
    assert panel.task.status == "done", panel.task.error
    return panel.task.image


def test_the_lighting_box_drives_the_scene_and_follows_it(window, qtbot, phantom_scene):
    window.open_path(phantom_scene)
    box = window.render_panel.lighting
    assert box.currentText() == "sun"  # the phantom scene's light is the app's sun
    window.tabs.setCurrentIndex(1)
    window.render_panel.integrator.setCurrentText("direct")
    sun = _render(qtbot, window)
    # View -> model: the sky replaces the sun, and the background goes (the sky is what rays escape to).
    box.setCurrentText("sky")
    scene = window.session.scene
    assert [light.model_dump(mode="json", exclude_none=True) for light in scene.lights] == \
        [dict(SKY_LIGHT, color=[1.0, 1.0, 1.0], intensity=1.0)]
    sky = _render(qtbot, window)
    assert np.abs(sky - sun).mean() > 0.05 * sun.mean()
    # The sky lights the scan but the camera sees the viewer's background past it (the top rows).
    np.testing.assert_allclose(sky[:4].reshape(-1, 3), np.broadcast_to(scene.background, (4 * sky.shape[1], 3)),
                               rtol=1e-5)
    floor = sky[-6:].reshape(-1, 3).mean(axis=0)
    assert floor[2] > floor[0]  # the floor in the sky's blue light, where the sun alone left it neutral
    save_screenshot(window, "lighting-sky")
    # Model -> view.
    window.session.set_lighting("overcast")
    assert box.currentText() == "overcast"
    assert lighting_of(window.session.scene) == "overcast"
    assert window.session.scene.lights[0].power_rgb == (OVERCAST_LIGHT["intensity"],) * 3


def test_a_scene_with_its_own_lights_says_so_until_the_user_picks_one(window, qtbot, tmp_path, phantom_scene):
    data = json.loads(phantom_scene.read_text())
    data["lights"] = [{"type": "quad", "corner": [-50, -50, 200], "edge_u": [100, 0, 0], "edge_v": [0, 100, 0],
                       "intensity": 5.0}]
    path = tmp_path / "own.json"
    path.write_text(json.dumps(data))
    window.open_path(path)
    box = window.render_panel.lighting
    custom = box.findText("the scene's own")
    assert box.currentIndex() == custom and box.model().item(custom).isEnabled()
    box.setCurrentText("overcast")
    assert lighting_of(window.session.scene) == "overcast"
    # The file's own lights can be chosen back, as they were.
    assert box.model().item(custom).isEnabled()
    box.setCurrentIndex(custom)
    assert window.session.scene.lights[0].type == "quad"
    assert window.session.scene.lights[0].power_rgb == (5.0, 5.0, 5.0)
