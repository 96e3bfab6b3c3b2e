"""The bench presets' scenes: each stability scene renders finite images with every integrator, and the
thesis preset builds its six scenes (the bunny and the head CT at three sizes)."""

from __future__ import annotations

import numpy as np
import pytest

import lvox
from lvox.bench.presets import preset, stability
from lvox.bench.report import thesis_table

STABILITY = [bs for bs in stability(12, 9).scenes if not bs.frames]


@pytest.mark.parametrize("bench_scene", STABILITY, ids=[bs.name for bs in STABILITY])
def test_every_stability_scene_renders_finite_with_every_integrator(bench_scene, tmp_path):
    bs = stability(12, 9, folder=tmp_path).scenes[[b.name for b in STABILITY].index(bench_scene.name)]
    scene = bs.build()
    for name, settings in (("mc", {"spp": 2, "max_depth": 2}), ("direct", {"spp": 2}),
                           ("pcb", {"gather_samples": 4}), ("pcbex", {"gather_samples": 4})):
        if bs.name == "degenerate-triangles":  # loading it, lvox says what it dropped
            with pytest.warns(lvox.errors.LvoxWarning, match="degenerate"):
                r = lvox.render(scene, name, seed=1, **settings)
        else:
            r = lvox.render(scene, name, seed=1, **settings)
        assert np.isfinite(r.image).all(), (bs.name, name)
        assert r.image.min() >= 0.0


def test_the_thesis_preset_has_the_six_volumes_and_sizes():
    from lvox.bench.scenes import BUNNY_CT, HEAD_CT, has_scan, shared_data

    if not (has_scan(BUNNY_CT) and has_scan(HEAD_CT)):
        pytest.skip(f"the shared bunny and head CT are not in {shared_data()} (set LVOX_SHARED_DATA)")
    p = preset("thesis", width=8, height=6)
    assert [bs.name for bs in p.scenes] == ["bunny-64", "bunny-128", "bunny-256", "head-64", "head-128", "head-256"]
    bunny = p.scenes[0].build()
    assert bunny.volumes[0].source.downsample == 4
    assert {"mc", "mc+oidn", "pcb", "pcbex", "pcbex+oidn"} == {label for label, _, _ in p.scenes[0].runs}


def test_the_thesis_table_puts_our_numbers_beside_the_thesis_ones():
    runs = [{"scene": "bunny-64", "label": label, "integrator": label, "settings": {"spp": 256} if label == "mc" else {},
             "seconds": t, "flip": 0.05, "flip_share": 0.03, "point_cloud": {"bytes_point_cloud": 2**20}}
            for label, t in (("mc", 20.0), ("pcb", 2.0), ("pcbex", 3.0))]
    md, page = thesis_table({"runs": runs, "equal_error": [], "thesis_numbers": {"bunny": {64: (3229, 348, 5.8, 433, 2.1)}}})
    lines = md.splitlines()
    assert len(lines) == 5 and "3229" in lines[2] and "5.8%" in lines[3] and "2.1%" in lines[4]
    assert "<table" in page and "extended PCB" in page
