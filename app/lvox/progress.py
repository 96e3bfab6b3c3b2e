"""A text progress bar with ETA for long renders, drawn on stderr only when it is a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Callable progress sink: ``bar(fraction)``; draws after ``delay`` seconds, then at most 10x/s.

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> bar = ProgressBar(stream=out, delay=0.0, force=True)
    >>> bar(0.5)
    True
    >>> bar.close()
    >>> "50%" in out.getvalue()
    True
    """

    def __init__(self, label: str = "render", *, stream: TextIO | None = None, delay: float = 0.5,
                 width: int = 30, force: bool = False):
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.delay = delay
        self.width = width
        self.enabled = force or (hasattr(self.stream, "isatty") and self.stream.isatty())
        self.start = time.monotonic()
        self._last_draw = 0.0
        self._drawn = False

    def __call__(self, fraction: float) -> bool:
        now = time.monotonic()
        elapsed = now - self.start
        if self.enabled and elapsed >= self.delay and (now - self._last_draw >= 0.1 or fraction >= 1.0):
            self._last_draw = now
            filled = int(round(self.width * fraction))
            eta = elapsed * (1.0 - fraction) / fraction if fraction > 0 else float("nan")
            eta_text = f"ETA {eta:5.1f} s" if fraction > 0 else "ETA   ?  "
            self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {fraction:4.0%} "
                              f"{elapsed:6.1f} s {eta_text}")
            self.stream.flush()
            self._drawn = True
        return True

    def close(self) -> None:
        """Ends the bar's line (if it drew anything).

        Examples
        --------
        >>> ProgressBar(force=False).close()
        """
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
