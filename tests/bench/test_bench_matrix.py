"""`lvox bench --preset smoke`: every part of the bench runs, its numbers are sane, and it resumes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lvox.cli import main


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "smoke"
    assert main(["bench", "--preset", "smoke", "--out", str(out)]) == 0
    return out


def test_smoke_preset_writes_every_output(smoke_run):
    for name in ("results.json", "results.csv", "report.html", "chart-demo.png", "cost-demo.png",
                 "images/demo-reference.png"):
        assert (smoke_run / name).is_file(), name
    res = json.loads((smoke_run / "results.json").read_text())
    for r in res["runs"]:
        assert (smoke_run / r["image"]).is_file() and (smoke_run / r["flip_map"]).is_file()
    html = (smoke_run / "report.html").read_text()
    assert "http://" not in html and "https://" not in html  # no network resources
    assert html.count("<img") >= 2 * len(res["runs"])
    assert len((smoke_run / "results.csv").read_text().splitlines()) == len(res["runs"]) + 1
    # Every row says what data it rendered: the demo's synthetic head phantom, not a stand-in for anything.
    for r in res["runs"]:
        volumes = [d for d in r["data"] if d["role"] == "volume"]
        assert [(d["kind"], d["generator"], d["stand_in"]) for d in volumes] == [("generator", "shepp_logan_head", False)]
    assert res["references"]["demo"]["data"] == res["runs"][0]["data"]
    assert "<b>Data:</b> head: generator shepp_logan_head" in html


def test_smoke_metrics_are_finite_and_ordered(smoke_run):
    res = json.loads((smoke_run / "results.json").read_text())
    ref = res["references"]["demo"]
    assert ref["noise_relmse"] > 0 and math.isfinite(ref["halves_flip"])
    for r in res["runs"]:
        assert r["finite"]
        for k in ("seconds", "flip", "flip_share", "relmse"):
            assert math.isfinite(r[k]) and r[k] >= 0, (k, r)
    mc = sorted((r for r in res["runs"] if r["label"] == "mc"), key=lambda r: r["settings"]["spp"])
    # More mc samples: lower error, by about the 1/N of Monte Carlo between 4 and 64 spp.
    assert [r["relmse"] for r in mc] == sorted((r["relmse"] for r in mc), reverse=True)
    assert [r["flip"] for r in mc] == sorted((r["flip"] for r in mc), reverse=True)
    assert mc[0]["relmse"] / mc[-1]["relmse"] > 4
    # pcbex models the volume pcb leaves out: never worse than it on this scene.
    pcb = next(r for r in res["runs"] if r["label"] == "pcb")
    pcbex = [r for r in res["runs"] if r["label"] == "pcbex"]
    assert min(r["relmse"] for r in pcbex) < pcb["relmse"]
    assert all(np.isfinite([e["speedup_flip"], e["speedup_relmse"]]).all() for e in res["equal_error"])
    pc = pcbex[0]["point_cloud"]
    assert pc["surfels"] > 0 and pc["lvoxels"] > 0 and pc["occupied_voxels"] > 0


def test_an_interrupted_matrix_resumes_keeping_completed_runs(smoke_run, capsys):
    before = json.loads((smoke_run / "results.json").read_text())
    run_files = sorted((smoke_run / "runs").glob("*.json"))
    stamps = {p: p.stat().st_mtime_ns for p in run_files}
    # Lose one run, as if the matrix had been interrupted before it: only that one is rendered again.
    lost = run_files[-1]
    lost.unlink()
    assert main(["bench", "--preset", "smoke", "--out", str(smoke_run)]) == 0
    err = capsys.readouterr().err
    assert err.count("kept from an earlier run") == len(run_files) - 1
    assert lost.is_file()
    assert all(p.stat().st_mtime_ns == stamps[p] for p in run_files if p != lost)
    after = json.loads((smoke_run / "results.json").read_text())
    assert [r["label"] for r in after["runs"]] == [r["label"] for r in before["runs"]]


def test_bench_refuses_an_unknown_preset_and_a_missing_target(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["bench", "--preset", "nope", "--out", str(tmp_path / "x")])
    assert main(["bench", "--out", str(tmp_path / "y")]) == 1
    assert "needs a target" in capsys.readouterr().err
    assert not (tmp_path / "y").exists()


def test_smoke_has_every_quality_ladder_and_hdr_flip(smoke_run):
    res = json.loads((smoke_run / "results.json").read_text())
    labels = {r["label"] for r in res["runs"]}
    assert {"pcbex surfel radius", "pcb surfel radius", "pcbex lvoxel size (fixed grid)", "pcbex cluster cut",
            "pcb cluster cut"} <= labels
    for r in res["runs"]:
        assert math.isfinite(r["hdr_flip"]) and 0 <= r["hdr_flip"] <= 1, r
    mc = sorted((r for r in res["runs"] if r["label"] == "mc"), key=lambda r: r["settings"]["spp"])
    assert mc[0]["hdr_flip"] > mc[-1]["hdr_flip"]
    # The point cloud follows its settings: smaller surfels are more surfels, smaller lvoxels more lvoxels.
    surf = sorted((r for r in res["runs"] if r["label"] == "pcbex surfel radius"),
                  key=lambda r: -r["settings"]["surfel_radius"])
    assert surf[0]["point_cloud"]["surfels"] < surf[-1]["point_cloud"]["surfels"]
    lv = sorted((r for r in res["runs"] if r["label"] == "pcbex lvoxel size (fixed grid)"),
                key=lambda r: -r["settings"]["lvoxel_size"])
    assert lv[0]["point_cloud"]["lvoxels"] < lv[-1]["point_cloud"]["lvoxels"]
    assert (smoke_run / "cloud-demo.png").is_file()
    assert "What the point cloud costs" in (smoke_run / "report.html").read_text()


def test_smoke_mitsuba_line_agrees_with_mc(smoke_run):
    pytest.importorskip("mitsuba")
    res = json.loads((smoke_run / "results.json").read_text())
    mitsuba = [r for r in res["runs"] if r["integrator"] == "mitsuba"]
    skipped = [s for s in res["skipped"] if s["label"] == "mitsuba"]
    assert mitsuba or skipped
    if mitsuba:
        # The row and the report say which variant ran and why (scalar_rgb where libLLVM cannot render).
        assert mitsuba[0]["mitsuba_variant"] in ("llvm_ad_rgb", "scalar_rgb") and mitsuba[0]["mitsuba_variant_why"]
        assert f"Mitsuba ran as {mitsuba[0]['mitsuba_variant']}" in (smoke_run / "report.html").read_text()
        # An independent path tracer at 16 spp: its error against lvox's reference is that of lvox's own
        # 16 spp (within a factor of 2), far below the 4 spp rung; a mistranslated scene would not be.
        mc16 = next(r for r in res["runs"] if r["label"] == "mc" and r["settings"]["spp"] == 16)
        mc4 = next(r for r in res["runs"] if r["label"] == "mc" and r["settings"]["spp"] == 4)
        assert mitsuba[0]["relmse"] < 2 * mc16["relmse"] < mc4["relmse"]


def test_verdicts_use_mc_and_the_control_scene():
    from lvox.bench.report import summary_html, verdicts

    rows = [{"scene": s, "label": l, "integrator": l, "flip": e, "finite": True}
            for s, l, e in [("room", "mc", 0.03), ("room", "pcb", 0.07), ("edge", "mc", 0.03), ("edge", "pcb", 0.08),
                            ("fog", "mc", 0.03), ("fog", "pcb", 0.3), ("black", "mc", 0.0), ("black", "pcb", 0.0),
                            ("crease", "mc", 0.01), ("crease", "pcb", 0.06)]]
    v = verdicts({"runs": rows, "control": "room"})
    assert v["edge"]["pcb"][0] == "as control"  # its usual bias, as in the plain room
    # Nearly black where mc is nearly exact: below the room's error, yet 6x mc's, so a failure.
    assert v["crease"]["pcb"][0] == "fails"
    assert v["fog"]["pcb"][0] == "fails"
    assert v["black"]["pcb"][0] == "exact"
    assert v["room"]["pcb"][0] == "fails"  # the control itself is judged against mc alone
    assert "<b>0.300 fails</b>" in summary_html({"runs": rows, "control": "room"})


def test_hdr_flip_survives_black_and_sparse_references():
    from lvox.bench.metrics import hdr_flip

    black = np.zeros((16, 16, 3), np.float32)
    sparse = black.copy()
    sparse[3, 3] = 5.0
    assert hdr_flip(black, black) == 0.0
    assert 0 < hdr_flip(black + 0.2, black) <= 1
    assert 0 < hdr_flip(black, sparse) <= 1
    assert hdr_flip(sparse, sparse) == 0.0


def test_the_atrium_preset_has_every_ladder_and_the_thesis_row():
    from lvox.bench.presets import THESIS_SETTINGS, atrium

    bs = atrium(16, 12, stand_in=True).scenes[0]  # the ladders, not the scan: runs where the scan is missing too
    labels = [label for label, _, _ in bs.runs]
    for ladder, count in (("mc", 4), ("pcb", 4), ("pcbex", 4), ("pcbex surfel radius", 3),
                          ("pcbex lvoxel size (fixed grid)", 4), ("pcbex cluster cut", 4)):
        assert labels.count(ladder) == count, ladder
    thesis = [s for label, _, s in bs.runs if label == "pcbex, the thesis' settings"]
    assert thesis and all(thesis[0][k] == v for k, v in THESIS_SETTINGS.items())


def test_smoke_has_the_denoised_peer_lines(smoke_run):
    pytest.importorskip("pyoidn", reason="the +oidn lines need Intel Open Image Denoise (pip install pyoidn)")
    res = json.loads((smoke_run / "results.json").read_text())
    runs = res["runs"]
    for label in ("mc+oidn", "pcbex+oidn"):
        assert any(r["label"] == label for r in runs), label
    for r in (r for r in runs if r["label"] == "mc+oidn"):
        noisy = next(n for n in runs if n["label"] == "mc" and n["settings"]["spp"] == r["settings"]["spp"])
        assert r["relmse"] < noisy["relmse"], (r["settings"], r["relmse"], noisy["relmse"])
        # The row's time includes its denoise (structure, not speed: times go to the bench).
        phases = r["phase_seconds"]
        assert phases["denoise"] > 0 and r["seconds"] >= phases["render"] + phases["denoise"] - 1e-9
    eq = [e for e in res["equal_error"] if e["label"] == "pcbex"]
    assert eq and all(math.isfinite(e["speedup_vs_oidn_flip"]) for e in eq)
    assert "against mc+oidn" in (smoke_run / "report.html").read_text()
