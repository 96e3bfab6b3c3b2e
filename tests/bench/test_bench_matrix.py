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
