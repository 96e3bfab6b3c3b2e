"""`lvox bench reuse` on a small scan: the re-render after an orbit reuses the scan read and the point cloud,
the one after a colour edit recolours the cloud, and each equals a fresh render of its scene bit for bit (what the bench reports; its times go to the note)."""

from __future__ import annotations

import json

import numpy as np


def test_reuse_bench_reports_a_reused_bit_identical_re_render(tmp_path):
    from lvox.bench import reuse
    from lvox.io.raw import save_sidecar

    scan = tmp_path / "ct.raw"
    z, y, x = np.mgrid[:24, :24, :24]
    hu = np.where((x - 12) ** 2 + (y - 12) ** 2 + (z - 12) ** 2 < 64, 1200, -1000).astype(np.int16)
    hu.tofile(scan)
    save_sidecar(scan, dims=(24, 24, 24), dtype="int16", endian="little", spacing=(2.0, 2.0, 2.0))
    res = reuse.run(scan, tmp_path / "out", quality="preview", size=(48, 36), repeats=1)
    assert res["reused_cloud"] and res["bit_identical_to_fresh"]
    assert res["phases"]["after_orbit"]["point_cloud_reused"] == 0.0 and "lvoxel_sampling" not in res["phases"]["after_orbit"]
    assert json.loads((tmp_path / "out" / "reuse.json").read_text())["scan"] == str(scan)
    # A colour-only edit re-derives the lvoxels' sigma_s and nothing else of the cloud.
    assert res["recoloured_cloud"] and res["recolour_bit_identical_to_fresh"]
    assert "lvoxel_recolour" in res["phases"]["after_recolour"]
    assert "lvoxel_sampling" not in res["phases"]["after_recolour"]
    assert "bit-identical to fresh renders: True" in reuse.summary(res)
