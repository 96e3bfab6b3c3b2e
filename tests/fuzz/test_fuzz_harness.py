"""The fuzz harness itself: what it accepts and refuses, and that it leaves pytest-timeout's SIGALRM
timer, the environment and RLIMIT_AS as it found them."""

from __future__ import annotations

import os
import resource
import signal
import time
import warnings

import numpy as np
import pytest

import harness
from lvox.errors import LoadError, LvoxWarning


def test_returns_lvox_errors_and_lvox_warnings_are_accepted():
    assert harness.guarded(lambda: 1).kind == "ok"
    assert harness.guarded(lambda: (_ for _ in ()).throw(LoadError("bad", path="x.raw"))).kind == "lvox_error"

    def warns():
        warnings.warn("odd", LvoxWarning)

    assert harness.guarded(warns).kind == "warning"


def test_other_exceptions_fail_naming_the_input():
    with pytest.raises(AssertionError, match=r"(?s)exception: ZeroDivisionError.*--- input ---\nthe input"):
        harness.guarded(lambda: 1 / 0, describe="the input")
    assert harness.run_case(lambda: (_ for _ in ()).throw(RecursionError("deep"))).kind == "exception"


def test_a_hang_fails_and_the_outer_timer_and_handler_are_restored():
    fired = []

    def outer(signum, frame):
        fired.append(signum)

    before = signal.signal(signal.SIGALRM, outer)
    prev_timer = signal.getitimer(signal.ITIMER_REAL)
    signal.setitimer(signal.ITIMER_REAL, 30.0)
    try:
        start = time.monotonic()
        out = harness.run_case(lambda: time.sleep(5), seconds=0.2)
        assert out.kind == "hang" and time.monotonic() - start < 2
        assert signal.getsignal(signal.SIGALRM) is outer
        left = signal.getitimer(signal.ITIMER_REAL)[0]
        assert 27.0 < left <= 30.0 - 0.2
        # A deadline caught inside the call (except BaseException) still counts as a hang.

        def swallow():
            try:
                time.sleep(5)
            except BaseException:  # noqa: BLE001
                pass

        assert harness.run_case(swallow, seconds=0.2).kind == "hang"
        assert not fired
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, before)
        if prev_timer[0] > 0:  # pytest-timeout's own timer (signal method)
            signal.setitimer(signal.ITIMER_REAL, max(prev_timer[0] - 1.0, 1.0))


def test_memory_blow_ups_fail_and_limits_are_restored():
    rlimit = resource.getrlimit(resource.RLIMIT_AS)
    env = os.environ.get("LVOX_MEMORY_LIMIT")
    seen = []
    out = harness.run_case(lambda: seen.append(os.environ["LVOX_MEMORY_LIMIT"]) or np.ones(40 * 2**20, np.uint8),
                           peak_bytes=16 * 2**20)
    assert out.kind == "memory" and "traced peak" in out.detail
    assert seen == [str(harness.DEFAULT_LVOX_LIMIT)]
    # Beyond the address-space cap the allocation fails instead of taking the machine's memory.
    out = harness.run_case(lambda: np.ones(8 * 2**30, np.uint8), address_margin=2**30)
    assert out.kind == "memory"

    def wrapped():
        try:
            np.ones(8 * 2**30, np.uint8)
        except MemoryError:
            raise LoadError("ran out of memory") from None

    assert harness.run_case(wrapped, address_margin=2**30).kind == "memory"
    assert resource.getrlimit(resource.RLIMIT_AS) == rlimit
    assert os.environ.get("LVOX_MEMORY_LIMIT") == env


def test_a_crash_in_a_forked_child_is_reported():
    import ctypes

    out = harness.run_isolated(lambda: ctypes.string_at(0), seconds=2)
    assert out.kind == "crash" and "SIGSEGV" in out.detail
    assert harness.run_isolated(lambda: (_ for _ in ()).throw(LoadError("bad"))).kind == "lvox_error"


def test_mutators_are_deterministic_and_bounded():
    import random

    src = harness.RandomSource(random.Random(3))
    ops = harness.draw_byte_ops(src, header=16)
    data = bytes(range(64))
    assert harness.mutate_bytes(data, ops, header=16) == harness.mutate_bytes(data, ops, header=16)
    deep = harness.mutate_json({"a": [1, 2]}, [("nest", 0, 100000), ("duplicate_item", 0, 1000)])
    text = harness.dump_json(deep)
    assert text.startswith(b"[" * 1000) and len(text) < 10 * 2**20
    assert harness.mutate_text(b"v 1 2 3\n", [("number", 1, "1e308")]) == b"v 1 1e308 3\n"
