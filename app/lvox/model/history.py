"""Undo and redo of a value that is replaced whole on every edit (e.g. a transfer function)."""

from __future__ import annotations

from typing import Generic, TypeVar

T = TypeVar("T")


class History(Generic[T]):
    """A linear undo history: ``push`` records the new value (and drops the redo branch).

    Examples
    --------
    >>> h = History(1)
    >>> h.push(2); h.push(3)
    >>> h.undo(), h.undo(), h.can_undo
    (2, 1, False)
    >>> h.redo()
    2
    """

    def __init__(self, initial: T, limit: int = 200) -> None:
        self._past: list[T] = []
        self._future: list[T] = []
        self.current = initial
        self.limit = limit

    def push(self, value: T) -> None:
        """Makes ``value`` current; the old one can be undone back to.

        Examples
        --------
        >>> h = History("a"); h.push("b"); h.current
        'b'
        """
        self._past.append(self.current)
        del self._past[:-self.limit]
        self._future.clear()
        self.current = value

    def reset(self, value: T) -> None:
        """Starts a new history at ``value`` (nothing to undo).

        Examples
        --------
        >>> h = History(1); h.push(2); h.reset(5); h.can_undo, h.current
        (False, 5)
        """
        self._past.clear()
        self._future.clear()
        self.current = value

    @property
    def can_undo(self) -> bool:
        """Whether there is an earlier value.

        Examples
        --------
        >>> History(0).can_undo
        False
        """
        return bool(self._past)

    @property
    def can_redo(self) -> bool:
        """Whether an undone value can be restored.

        Examples
        --------
        >>> h = History(0); h.push(1); _ = h.undo(); h.can_redo
        True
        """
        return bool(self._future)

    def undo(self) -> T:
        """Goes back one value and returns it (the current one when there is none).

        Examples
        --------
        >>> History(7).undo()
        7
        """
        if self._past:
            self._future.append(self.current)
            self.current = self._past.pop()
        return self.current

    def redo(self) -> T:
        """Restores the last undone value and returns it.

        Examples
        --------
        >>> History(7).redo()
        7
        """
        if self._future:
            self._past.append(self.current)
            self.current = self._future.pop()
        return self.current
