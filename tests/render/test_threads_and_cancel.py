"""Threads, determinism, progress and cancellation of renders."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import lvox
from lvox.demo import demo_scene


@pytest.fixture(scope="module")
def small_demo():
    return demo_scene()


def test_same_seed_same_image_on_one_and_two_threads(small_demo):
    a = lvox.render(small_demo, width=48, height=36, spp=3, threads=1, seed=5)
    b = lvox.render(small_demo, width=48, height=36, spp=3, threads=2, seed=5)
    np.testing.assert_array_equal(a.image, b.image)
    for name in a.aovs:
        np.testing.assert_array_equal(a.aovs[name], b.aovs[name])
    c = lvox.render(small_demo, width=48, height=36, spp=3, threads=2, seed=6)
    assert not np.array_equal(a.image, c.image)
    # Only the noise differs (the light's own pixels are clipped: their edge coverage is pure noise).
    ma, mc = float(np.minimum(a.image, 1).mean()), float(np.minimum(c.image, 1).mean())
    assert abs(ma - mc) < 0.05 * ma


def _slow_render_kwargs():
    # Large enough to take several seconds on two cores.
    return dict(width=320, height=240, spp=256, threads=2)


def test_cancel_event_from_another_thread_stops_promptly(small_demo):
    cancel = threading.Event()
    timer = threading.Timer(0.3, cancel.set)
    timer.start()
    start = time.monotonic()
    with pytest.raises(lvox.RenderCancelled):
        lvox.render(small_demo, cancel=cancel, **_slow_render_kwargs())
    elapsed_after_cancel = time.monotonic() - start - 0.3
    timer.join()
    assert elapsed_after_cancel < 1.5  # cancelled within a tile or so, not at the end


def test_progress_callback_sees_increasing_fractions_and_can_cancel(small_demo):
    seen = []

    def progress(fraction):
        seen.append(fraction)
        return len(seen) < 3  # cancel on the third call

    with pytest.raises(lvox.RenderCancelled):
        lvox.render(small_demo, progress=progress, **_slow_render_kwargs())
    assert len(seen) == 3
    assert all(0.0 <= f <= 1.0 for f in seen)
    assert seen == sorted(seen)


def test_progress_reaches_one_on_a_finished_render(small_demo):
    seen = []
    lvox.render(small_demo, width=32, height=24, spp=1, progress=lambda f: seen.append(f))
    assert seen and seen[-1] == 1.0


def test_render_releases_the_gil(small_demo):
    # While a render runs, another Python thread keeps running (the UI of the app relies on it).
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.01)

    t = threading.Thread(target=ticker)
    t.start()
    try:
        start = time.monotonic()
        lvox.render(small_demo, width=160, height=120, spp=16, threads=1)
        duration = time.monotonic() - start
    finally:
        stop.set()
        t.join()
    during = [x for x in ticks if start <= x <= start + duration]
    assert duration > 0.2
    assert len(during) > 0.3 * duration / 0.01


def test_exception_in_progress_callback_propagates_and_stops(small_demo):
    def progress(fraction):
        raise RuntimeError("from the callback")

    with pytest.raises(RuntimeError, match="from the callback"):
        lvox.render(small_demo, progress=progress, **_slow_render_kwargs())


@pytest.mark.parametrize("integrator", ["pcb", "pcbex"])
def test_point_based_renders_cancel_promptly_even_while_building_their_cloud(small_demo, integrator):
    # A dense cloud takes a while to build: the caller's thread must stay free to poll while it is
    # built (on a render thread), and a cancel must reach the building too.
    cancel = threading.Event()
    polls, started = [], []

    def progress(fraction):
        polls.append(fraction)
        if not started:  # the render (its preprocessing first) is under way: cancel 0.2 s later
            started.append(time.monotonic())
            threading.Timer(0.2, cancel.set).start()

    with pytest.raises(lvox.RenderCancelled):
        lvox.render(small_demo, integrator, cancel=cancel, progress=progress, width=320, height=240, spp=64,
                    surfel_radius=0.6, threads=2)
    assert polls[0] == 0.0 and started
    assert time.monotonic() - started[0] - 0.2 < 2.0
