"""Judging whether a thread was blocked, in a way a busy machine cannot fake.

A wall-clock gap in a loop that should tick every few milliseconds has four parts: the sleep it asked
for, its own work (CPU time), time it was runnable but the machine gave the CPU to someone else (the
scheduler's run-queue wait), and time it waited on something (a lock, the GIL, another thread). Linux
reports the first two of those per thread in /proc/self/task/TID/schedstat, so ``blocked`` below is
what is left of a gap once the machine's share is taken out: a loaded machine makes gaps longer, not
``blocked``. Time a holder of the GIL spent waiting for a CPU is the machine's too, so the run-queue
waits of the threads named in ``holders`` are taken out as well.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass


def schedstat(tid: int) -> tuple[float, float] | None:
    """(CPU seconds, run-queue wait seconds) of a thread of this process, or None where Linux does not say."""
    try:
        with open(f"/proc/self/task/{tid}/schedstat") as f:
            cpu, wait, _ = f.read().split()
        return int(cpu) / 1e9, int(wait) / 1e9
    except (OSError, ValueError):
        return None


def threads_named(prefix: str) -> list[int]:
    """Native ids of this process's threads whose name starts with ``prefix`` (e.g. Mesa's ``llvmpipe``)."""
    out = []
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                if f.read().startswith(prefix):
                    out.append(int(tid))
        except OSError:
            continue
    return out


HAVE_SCHEDSTAT = schedstat(threading.get_native_id()) is not None


@dataclass
class Gap:
    wall: float  # seconds between two ticks
    work: float  # CPU seconds of the ticking thread and its helpers (``helpers``) in that time
    machine: float  # run-queue waits of the ticking thread and of ``holders``
    blocked: float  # wall - expected sleep - work - machine: time spent waiting on someone


class GapMeter:
    """Ticks of the calling thread, each split into work, the machine's share and time blocked.

    ``holders``: native ids of threads that may hold what the ticker waits for (their run-queue waits
    are the machine's). ``helpers``: a callable returning native ids of threads doing the ticker's own
    work (their CPU time counts as its work), e.g. the OpenGL driver's rasterizer threads.
    """

    def __init__(self, holders=(), helpers=lambda: ()):
        self.me, self.holders, self.helpers = threading.get_native_id(), list(holders), helpers
        self.gaps: list[Gap] = []
        self._last = self._read()

    def _read(self):
        now = time.monotonic()
        mine = schedstat(self.me) or (time.thread_time(), 0.0)
        helper_cpu = sum((schedstat(t) or (0.0, 0.0))[0] for t in self.helpers())
        holder_wait = sum((schedstat(t) or (0.0, 0.0))[1] for t in self.holders)
        return now, mine[0] + helper_cpu, mine[1] + holder_wait

    def tick(self, slept: float) -> Gap:
        """Records the gap since the last tick; ``slept`` is the sleep the loop asked for in it."""
        now = self._read()
        wall, work, machine = now[0] - self._last[0], max(0.0, now[1] - self._last[1]), now[2] - self._last[2]
        gap = Gap(wall, work, machine, wall - slept - work - machine)
        self._last = now
        self.gaps.append(gap)
        return gap

    def worst(self, field: str) -> Gap:
        return max(self.gaps, key=lambda g: getattr(g, field))
