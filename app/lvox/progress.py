"""Progress bars, all through one library (tqdm): a render's fraction with its ETA, and a count of
items (a batch's scans); drawn on stderr only when it is a terminal."""

from __future__ import annotations

import contextlib
import sys
from typing import Iterator, TextIO

from tqdm import tqdm

# Steps of a render's bar (its fraction is shown in thousandths).
_STEPS = 1000
# A terminal whose size is unknown (a pty that was never sized reports 0 x 0) would hide every bar:
# tqdm keeps only bars above the screen's last row. One bar needs one row; 80 columns are enough.
_ROWS, _COLUMNS = 50, 80


class ProgressBar:
    """Callable progress sink for a render: ``bar(fraction)``; appears after ``delay`` seconds, with
    the elapsed time and the ETA, at most 10 times a second.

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
        stream = stream if stream is not None else sys.stderr
        enabled = force or (hasattr(stream, "isatty") and stream.isatty())
        self._bar = tqdm(total=_STEPS, desc=label, file=stream, delay=delay, mininterval=0.1, disable=not enabled,
                         ncols=width + 50, nrows=_ROWS, bar_format="{desc} [{bar}] {percentage:3.0f}% {elapsed} ETA {remaining}",
                         leave=True)
        self._done = 0

    def __call__(self, fraction: float) -> bool:
        step = min(_STEPS, max(0, int(round(_STEPS * float(fraction)))))
        if step > self._done:
            self._bar.update(step - self._done)
            self._done = step
        return True

    def close(self) -> None:
        """Ends the bar's line (if it drew anything).

        Examples
        --------
        >>> ProgressBar(force=False).close()
        """
        self._bar.close()


@contextlib.contextmanager
def progress_bar(total: int, label: str = "batch", unit: str = "item", enabled: bool = True,
                 stream: TextIO | None = None) -> Iterator[tqdm]:
    """A bar counting ``total`` items (``bar.update(1)`` per item), on a terminal only.

    Examples
    --------
    >>> with progress_bar(3, enabled=False) as bar:
    ...     bar.update(3)
    """
    stream = stream if stream is not None else sys.stderr
    show = enabled and hasattr(stream, "isatty") and stream.isatty()
    bar = tqdm(total=total, desc=label, unit=unit, file=stream, disable=not show, ncols=_COLUMNS, nrows=_ROWS)
    try:
        yield bar
    finally:
        bar.close()
