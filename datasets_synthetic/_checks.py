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


def _triple(name, value, expected):
    try:
        items = list(value)
    except TypeError:
        _fail(name, value, expected)
    if len(items) != 3:
        _fail(name, value, expected)
    return items


def positive_int(name, value, maximum=None):
    """Return ``value`` as an int, requiring 1 <= value (<= maximum)."""
    expected = "a positive int" if maximum is None else f"an int in [1, {maximum}]"
    if not _is_int(value) or value < 1 or (maximum is not None and value > maximum):
        _fail(name, value, expected)
    return int(value)


def positive_float(name, value):
    """Return ``value`` as a float, requiring a finite number > 0."""
    if not _is_real(value) or not (0.0 < float(value) < float("inf")):
        _fail(name, value, "a finite number > 0")
    return float(value)


def positive_int_triple(name, value, maximum=None):
    """Return three positive ints as a tuple."""
    limit = "" if maximum is None else f" (each <= {maximum})"
    expected = f"a list of 3 positive ints{limit}"
    items = _triple(name, value, expected)
    for item in items:
        if not _is_int(item) or item < 1 or (maximum is not None and item > maximum):
            _fail(name, value, expected)
    return tuple(int(item) for item in items)


def positive_float_triple(name, value):
    """Return three finite numbers > 0 as a tuple of floats."""
    expected = "a list of 3 finite numbers > 0"
    items = _triple(name, value, expected)
    for item in items:
        if not _is_real(item) or not (0.0 < float(item) < float("inf")):
            _fail(name, value, expected)
    return tuple(float(item) for item in items)


def hu(name, value):
    """Return a Hounsfield value that fits in int16, as an int."""
    expected = f"a number in [{INT16_MIN}, {INT16_MAX}] (int16 HU)"
    if not _is_real(value) or not (INT16_MIN <= float(value) <= INT16_MAX):
        _fail(name, value, expected)
    return int(round(float(value)))


def colour(name, value, upper=1.0):
    """Return an (r, g, b) tuple of floats in [0, upper] (upper=None: no cap)."""
    span = "[0, 1]" if upper == 1.0 else ">= 0" if upper is None else f"[0, {upper}]"
    expected = f"a list of 3 numbers {span}"
    items = _triple(name, value, expected)
    for item in items:
        if not _is_real(item) or not float(item) >= 0.0:
            _fail(name, value, expected)
        if upper is not None and float(item) > upper:
            _fail(name, value, expected)
    return tuple(float(item) for item in items)
