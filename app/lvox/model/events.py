"""A minimal observer: the model emits, the GUI (or a test) listens. No Qt, no threads."""

from __future__ import annotations

from typing import Callable


class Event:
    """A list of callbacks called in order with the emitted arguments.

    Examples
    --------
    >>> changed = Event()
    >>> seen = []
    >>> changed.connect(seen.append)
    >>> changed.emit(3)
    >>> seen
    [3]
    """

    def __init__(self) -> None:
        self._callbacks: list[Callable] = []

    def connect(self, callback: Callable) -> None:
        """Calls ``callback`` on every emit (once, however often it is connected).

        Examples
        --------
        >>> e = Event(); e.connect(print); e.connect(print); e.emit("once")
        once
        """
        if callback not in self._callbacks:
            self._callbacks.append(callback)

    def disconnect(self, callback: Callable) -> None:
        """Stops calling ``callback`` (no error if it was not connected).

        Examples
        --------
        >>> e = Event(); e.connect(print); e.disconnect(print); e.emit("never")
        """
        if callback in self._callbacks:
            self._callbacks.remove(callback)

    def emit(self, *args) -> None:
        """Calls every callback with ``args``.

        Examples
        --------
        >>> e = Event(); e.connect(lambda a, b: print(a + b)); e.emit(1, 2)
        3
        """
        for callback in list(self._callbacks):
            callback(*args)
