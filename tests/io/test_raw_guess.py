"""Guessing the layout of raw voxels nobody described: dims from sizes, byte order and signedness from
how smoothly the values read (Qt-free: the raw dialog proposes what these functions find)."""

from __future__ import annotations

import numpy as np

from lvox.io.raw_guess import guess_raw_layout, slice_planes


def test_unsigned_little_endian_data_is_guessed_so(tmp_path):
    from lvox.io.raw_guess import guess_raw_layout

    path = tmp_path / "scan.raw"
    z, y, x = np.mgrid[:32, :32, :32]
    path.write_bytes((30000 + 400 * x + 100 * y + z).astype("<u2").tobytes())  # values beyond int16's range
    guess = guess_raw_layout(path)
    assert (guess.dims, guess.dtype, guess.endian) == ((32, 32, 32), "uint16", "little")
    path.write_bytes((30000 + 400 * x + 100 * y + z).astype(">u2").tobytes())
    assert guess_raw_layout(path)[1:3] == ("uint16", "big")


def test_odd_voxel_counts_are_read_on_value_boundaries(tmp_path):
    # 101^3 int16 values: the middle of the file is an odd byte offset, where a sample read from
    # there would see every value byte-swapped.
    z, y, x = np.mgrid[:101, :101, :101]
    data = (-1000 + 12 * x + 5 * y + z).astype("<i2")
    path = tmp_path / "odd.raw"
    path.write_bytes(data.tobytes())
    guess = guess_raw_layout(path)
    assert (guess.dims, guess.dtype, guess.endian) == ((101, 101, 101), "int16", "little")
    path.write_bytes(data.astype(">i2").tobytes())
    assert guess_raw_layout(path).endian == "big"


def test_slice_folders_of_non_square_slices_propose_both_orientations(tmp_path):
    assert slice_planes(512 * 256)[:2] == [(512, 256), (256, 512)]
    folder = tmp_path / "slices"
    folder.mkdir()
    for k in range(4):
        (folder / f"img{k:03d}.raw").write_bytes(np.zeros((256, 512), "<i2").tobytes())
    assert guess_raw_layout(folder).dims == (512, 256, 4)
