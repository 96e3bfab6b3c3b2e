"""The span of a scan's values that is worth showing: robust percentiles of an evenly strided subsample
(fast on a full CT), and the axis the transfer-function editor opens on. No Qt."""

from __future__ import annotations

import math

import numpy as np

#: Voxels read for a robust range: enough for percentiles to about 0.01 %, and ~10 ms on a 512x512x234 scan.
DEFAULT_SAMPLES = 262_144


def subsample(values, max_samples: int = DEFAULT_SAMPLES) -> np.ndarray:
    """At most ``max_samples`` finite values, evenly strided through the array (no copy of the whole).

    The stride is kept coprime with a slice's size, so that it does not fall on the same few columns
    of every row.

    Examples
    --------
    >>> import numpy as np
    >>> subsample(np.arange(10), 4).tolist()
    [0, 3, 6, 9]
    >>> subsample(np.array([1.0, np.nan, 3.0])).tolist()
    [1.0, 3.0]
    """
    values = np.asarray(values)
    flat = values.reshape(-1)
    step = max(1, -(-flat.size // max(1, max_samples)))  # ceiling: never more than max_samples
    if values.ndim >= 2 and step > 1:
        plane = int(np.prod(values.shape[-2:]))
        while math.gcd(step, plane) != 1:
            step += 1
    samples = flat[::step]
    if samples.dtype.kind == "f":
        samples = samples[np.isfinite(samples)]
    return samples


def robust_range(values, lower: float = 0.5, upper: float = 99.5, *,
                 max_samples: int = DEFAULT_SAMPLES) -> tuple[float, float] | None:
    """The ``lower``-th and ``upper``-th percentiles of ``values`` (from a strided subsample);
    None for an array without a finite value. A constant array gives (v, v).

    Examples
    --------
    >>> import numpy as np
    >>> values = np.concatenate([np.linspace(-1000, 2000, 10_000), [63_536.0] * 10])
    >>> lo, hi = robust_range(values); round(lo), round(hi)  # the 10 outliers do not stretch it
    (-985, 1988)
    >>> robust_range(np.array([np.nan])) is None
    True
    """
    samples = subsample(values, max_samples)
    if samples.size == 0:
        return None
    lo, hi = np.percentile(samples, [lower, upper])
    return float(lo), float(hi)


def axis_range(data_range, points=(), *, pad: float = 0.04, reach: float = 0.5,
               min_width: float = 10.0) -> tuple[float, float]:
    """The HU axis the editor opens on: the data's robust range, stretched to the transfer function's
    ``points`` that lie within ``reach`` data widths of it (farther ones are shown at the edge instead),
    then padded by ``pad`` of its width on each side. Without data, the points' span.

    Examples
    --------
    >>> axis_range((-1000.0, 2000.0), [-1000.0, 300.0, 3000.0], pad=0.0)  # 3000 is near: included
    (-1000.0, 3000.0)
    >>> axis_range((-1000.0, 3000.0), [-1000.0, 30_000.0], pad=0.0)  # 30000 is far: the data rule
    (-1000.0, 3000.0)
    >>> axis_range(None, [-1000.0, 3071.0], pad=0.0)
    (-1000.0, 3071.0)
    >>> axis_range((40.0, 40.0), [])  # a constant scan still gets a usable width
    (34.6, 45.4)
    """
    points = [float(p) for p in points]
    if data_range is None:
        if not points:
            return (-1024.0, 3071.0)
        lo, hi = min(points), max(points)
    else:
        lo, hi = (float(v) for v in data_range)
        width = max(hi - lo, min_width)
        near = [p for p in points if lo - reach * width <= p <= hi + reach * width]
        if near:
            lo, hi = min(lo, *near), max(hi, *near)
    if hi - lo < min_width:
        centre = 0.5 * (lo + hi)
        lo, hi = centre - 0.5 * min_width, centre + 0.5 * min_width
    margin = pad * (hi - lo)
    return (round(lo - margin, 6), round(hi + margin, 6))
