"""Argument checks shared by the phantom and mesh generators.

Scene files hand these generators JSON values, so every check names the
argument, shows the value it got and says what it wanted.
"""

from __future__ import annotations

import numbers

INT16_MIN = -32768
INT16_MAX = 32767


def _fail(name, value, expected):
    raise ValueError(f"{name} must be {expected}; got {value!r}")


def _is_int(value):
    # bool is an int subclass, but True as a size is always a mistake.
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_real(value):
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _items(name, value, count, expected):
    try:
        items = list(value)
    except TypeError:
        _fail(name, value, expected)
    if len(items) != count:
        _fail(name, value, expected)
    return items


def positive_int(name, value, maximum=None):
    """Return ``value`` as an int, requiring 1 <= value (<= maximum)."""
    expected = "a positive int" if maximum is None else f"an int in [1, {maximum}]"
    if not _is_int(value) or value < 1 or (maximum is not None and value > maximum):
        _fail(name, value, expected)
    return int(value)


def _is_positive_real(value):
    return _is_real(value) and 0.0 < float(value) < float("inf")


def positive_float(name, value):
    """Return ``value`` as a float, requiring a finite number > 0."""
    if not _is_positive_real(value):
        _fail(name, value, "a finite number > 0")
    return float(value)


def positive_ints(name, value, count=3, maximum=None):
    """Return ``count`` positive ints as a tuple."""
    limit = "" if maximum is None else f" (each <= {maximum})"
    expected = f"a list of {count} positive ints{limit}"
    items = _items(name, value, count, expected)
    for item in items:
        if not _is_int(item) or item < 1 or (maximum is not None and item > maximum):
            _fail(name, value, expected)
    return tuple(int(item) for item in items)


def positive_floats(name, value, count=3):
    """Return ``count`` finite numbers > 0 as a tuple of floats."""
    expected = f"a list of {count} finite numbers > 0"
    items = _items(name, value, count, expected)
    if not all(_is_positive_real(item) for item in items):
        _fail(name, value, expected)
    return tuple(float(item) for item in items)


def hu(name, value):
    """Return a Hounsfield value that fits in int16, as an int."""
    expected = f"a number in [{INT16_MIN}, {INT16_MAX}] (int16 HU)"
    if not _is_real(value) or not (INT16_MIN <= float(value) <= INT16_MAX):
        _fail(name, value, expected)
    return int(round(float(value)))


def colour(name, value):
    """Return an (r, g, b) tuple of floats, each in [0, 1]."""
    expected = "a list of 3 numbers in [0, 1]"
    items = _items(name, value, 3, expected)
    if not all(_is_real(item) and 0.0 <= float(item) <= 1.0 for item in items):
        _fail(name, value, expected)
    return tuple(float(item) for item in items)
