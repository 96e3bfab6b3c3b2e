"""The value ranges the GUI's axes and windows start from, on scans with padding and saturated voxels:
robust percentiles, the TF editor's axis, and the slice views' auto window (Qt-free model code)."""

from __future__ import annotations

import numpy as np

from lvox.model.value_range import axis_range, robust_range, subsample
from lvox.model.windowing import auto_window


def _wide(seed=0):
    """Values from -2000 to 63 536, almost all in -1000..2000 (air, tissue, bone)."""
    rng = np.random.default_rng(seed)
    hu = np.concatenate([np.full(6000, -1000.0), rng.uniform(-1000, 2000, 9000), rng.normal(40, 30, 9000)])
    hu = rng.permutation(hu)
    hu[:12], hu[12:24] = -2000.0, 63_536.0  # a few padding / saturated voxels at both ends
    return hu.reshape(24, 25, 40).astype(np.float32)


def test_robust_range_ignores_outliers():
    lo, hi = robust_range(_wide())
    assert -1000.0 <= lo < -900.0 and 1900.0 < hi <= 2000.0, (lo, hi)
    assert axis_range((lo, hi), [-1000.0, 30_000.0])[1] < 2200.0  # a far point does not stretch the axis
    assert axis_range((lo, hi), [-1000.0, 3071.0])[1] > 3071.0    # a near one does
    scan = np.full((234, 512, 512), 40, np.int16)
    scan[::7, ::5, ::3] = 1200
    assert robust_range(scan) == (40.0, 1200.0)


def test_subsampling_does_not_alias_with_the_slice_size():
    # Tissue everywhere except every 64th column: a stride of 64 would see only those columns.
    scan = np.full((245, 512, 512), 40, np.int16)
    scan[:, :, ::64] = -1000
    samples = subsample(scan, 1_000_000)
    assert 0.0 < np.mean(samples == -1000) < 0.05
    window, level = auto_window(scan)
    assert level == 40.0  # the tissue, not the air columns


def test_auto_window_spans_the_tissue_not_the_air_or_the_metal():
    rng = np.random.default_rng(3)
    hu = np.concatenate([np.full(60_000, -1000.0), rng.normal(40, 12, 29_500), np.full(500, 3000.0)])
    window, level = auto_window(rng.permutation(hu).reshape(30, 50, -1))
    assert 30.0 <= level <= 52.0 and 35.0 <= window <= 80.0, (window, level)
