"""A render running on its thread never holds the GIL for long, so the app's UI thread can always run.

Judged by what the ticking thread waited for, not by wall-clock gaps (see tests/thread_clock.py): a busy
machine makes the gaps longer but not the time blocked on the GIL. The detector is shown to catch a real
GIL hold first, so the second test cannot pass by measuring nothing.
"""

from __future__ import annotations

import threading
import time

import pytest

from thread_clock import HAVE_SCHEDSTAT, GapMeter

pytestmark = pytest.mark.skipif(not HAVE_SCHEDSTAT, reason="needs Linux's per-thread schedstat (/proc/self/task)")

TICK = 0.001


def _tick_for(seconds: float, holders, meter: GapMeter | None = None) -> GapMeter:
    meter = meter or GapMeter(holders=holders)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        time.sleep(TICK)  # releases the GIL; taking it back waits for whoever holds it
        meter.tick(TICK)
    return meter


def test_the_meter_sees_a_thread_that_holds_the_gil():
    def hold():
        sum(range(40_000_000))  # one C call over a range: the GIL is never let go meanwhile

    t = threading.Thread(target=hold)
    meter = GapMeter()  # from before the hold starts
    t.start()
    meter.holders = [t.native_id]
    meter = _tick_for(0.3, [], meter)
    t.join()
    assert meter.worst("blocked").blocked > 0.1, meter.worst("blocked")


def test_a_running_render_task_never_holds_the_gil_for_long():
    from lvox.model.render_task import RenderTask
    from lvox.scene import Scene

    scene = Scene.from_dict({
        "lvox_scene": 1, "film": {"width": 64, "height": 48},
        "camera": {"position": [0.0, -400.0, 40.0], "look_at": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0]},
        "lights": [{"type": "directional", "direction": [0.3, 0.8, -0.5], "intensity": 3.0}],
        "volumes": [{"name": "phantom", "source": {"kind": "generator", "name": "shepp_logan_head",
                                                   "params": {"size": [48, 48, 40]}},
                     "transfer_function": "skin_and_bone"}]})
    # The coarse direct image, then mc with a pass per sample: its previews and progress callbacks take
    # the GIL often, for short times.
    task = RenderTask(scene, "mc", {"spp": 200_000, "pass_spp": 1})
    try:
        meter = _tick_for(1.5, [task._thread.native_id])
        assert task.status == "running" and task.passes > 0
    finally:
        task.cancel()
        task.wait(10)
    worst = meter.worst("blocked")
    assert worst.blocked < 0.05, f"the UI would have waited {worst.blocked:.3f} s for the GIL ({worst})"
