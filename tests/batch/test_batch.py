"""lvox batch on a real Dask LocalCluster (2 worker processes) with tiny DICOM scans written by
datasets_synthetic: the set completes, a bad scan lands in failures.json, sidecars carry the inputs'
hashes, a rerun skips what is complete, a killed worker or client loses nothing, and a turntable's
frames share one point cloud."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="lvox batch's Dask tests need dask[distributed] "
                                                         "(pip install 'lvox[batch]')")

from lvox.batch import batch  # noqa: E402


def _scans(root: Path, n: int = 3) -> list[Path]:
    from datasets_synthetic.dicom_series import write_ct_series

    out = []
    for k in range(n):
        z, y, x = np.mgrid[:12, :24, :24]
        hu = np.where((x - 12) ** 2 + (y - 12) ** 2 + 4 * (z - 6) ** 2 < 60 + 10 * k, 400, -1000).astype(np.int16)
        folder = root / f"scan{k}"
        folder.mkdir(parents=True)
        write_ct_series(folder, hu, spacing=(1.0, 1.0, 2.0))
        out.append(folder)
    return out


def _template(path: Path, integrator: dict, size=(32, 24)) -> Path:
    path.write_text(json.dumps({
        "lvox_scene": 1, "film": {"width": size[0], "height": size[1]},
        "lights": [{"type": "directional", "direction": [0.3, 0.8, -0.5], "intensity": 3.0}],
        "volumes": [{"source": {"kind": "file", "path": "{scan}"}, "transfer_function": "bone"}],
        "integrator": integrator}))
    return path


FAST = {"name": "pcbex", "settings": {"spp": 1, "gather_samples": 16}}


def _no_partials(out: Path) -> None:
    assert not [p for p in out.rglob("*") if ".tmp-" in p.name], "a partial file was left behind"


def test_the_set_completes_on_two_workers_and_a_bad_scan_is_recorded(tmp_path):
    scans = _scans(tmp_path / "scans")
    bad = tmp_path / "scans" / "broken"
    bad.mkdir()
    (bad / "notes.txt").write_text("not a scan")
    out = tmp_path / "out"
    logs = []
    report = batch([str(tmp_path / "scans" / "*")], _template(tmp_path / "t.json", FAST), out, workers=2,
                   progress=False, log=logs.append)
    assert report.counts() == {"done": 3, "skipped": 0, "failed": 1} and not report.ok
    assert any("dashboard http" in line for line in logs)
    failures = json.loads((out / "failures.json").read_text())["failures"]
    assert [f["name"] for f in failures] == ["broken"] and "broken" in failures[0]["error"]
    for scan in scans:
        side = json.loads((out / f"{scan.name}.json").read_text())
        assert side["integrator"] == "pcbex" and side["settings"]["spp"] == 1 and side["seed"] == 0
        assert side["point_cloud"]["lvoxels"] > 0 and side["host"]["cpus"] >= 1
        for record in side["inputs"]:  # the hashes are the files' own
            data = Path(record["path"]).read_bytes()
            assert record["bytes"] == len(data) and record["sha256"] == hashlib.sha256(data).hexdigest()
        assert {o["path"] for o in side["outputs"]} == {f"{scan.name}.exr", f"{scan.name}.png"}
        assert (out / f"{scan.name}.png").stat().st_size > 0
    _no_partials(out)
    # A rerun skips every finished item; a changed input is redone, the others are not.
    again = batch([str(tmp_path / "scans" / "*")], tmp_path / "t.json", out, workers=2, progress=False,
                  log=logs.append)
    assert again.counts() == {"done": 0, "skipped": 3, "failed": 1}
    first = sorted((scans[1]).glob("*.dcm"))[0]
    first.write_bytes(first.read_bytes())  # same bytes: still complete
    (scans[1] / "extra-note.txt").write_text("an added file changes the inputs")
    third = batch([str(tmp_path / "scans" / "*")], tmp_path / "t.json", out, workers=0, progress=False,
                  log=logs.append)
    assert {r["name"]: r["status"] for r in third["results"]} == {
        "broken": "failed", "scan0": "skipped", "scan1": "done", "scan2": "skipped"}


def test_a_manifest_gives_per_scan_overrides(tmp_path):
    scans = _scans(tmp_path / "scans", n=2)
    manifest = tmp_path / "study.csv"
    manifest.write_text("scan,name,transfer_function,width,height\n"
                        f"{scans[0]},first,skin_and_bone,20,10\n"
                        f"{scans[1].relative_to(tmp_path)},,,,\n"
                        "moved-away/scan9,,,,\n")
    report = batch([manifest], _template(tmp_path / "t.json", FAST), tmp_path / "out", workers=0, progress=False,
                   log=lambda *_: None)
    assert [r["name"] for r in report["results"]] == ["first", "scan1", "scan9"]
    statuses = [r["status"] for r in report["results"]]
    assert statuses == ["done", "done", "failed"]  # a listed scan that is gone fails alone
    assert "no such scan" in report["results"][2]["error"]
    side = json.loads((tmp_path / "out" / "first.json").read_text())
    assert side["film"] == {"width": 20, "height": 10}
    from lvox.io.image import read_image

    assert read_image(tmp_path / "out" / "first.exr")[0].shape == (10, 20, 3)
    assert read_image(tmp_path / "out" / "scan1.exr")[0].shape == (24, 32, 3)


def test_a_worker_killed_mid_task_is_survived(tmp_path):
    from distributed import Client, LocalCluster

    from lvox.batch.executor import run_on_dask
    from lvox.batch.template import read_template, scene_for

    scans = _scans(tmp_path / "scans", n=4)
    slow = {"name": "mc", "settings": {"spp": 256, "max_depth": 2}}  # about a second a scan on one thread
    tmpl = read_template(_template(tmp_path / "t.json", slow, size=(64, 48)))
    out = tmp_path / "out"
    out.mkdir()
    specs = []
    for scan in scans:
        scene, frame = scene_for(tmpl, scan)
        specs.append({"name": scan.name, "scan": str(scan), "scene": scene, "frame": frame, "out": str(out)})
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=40) as cluster, Client(cluster) as client:
        pids = client.run(os.getpid)
        killed = []
        import threading

        def kill_a_busy_worker():
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                busy = {w: keys for w, keys in client.processing().items() if keys}
                if busy:
                    worker, keys = next(iter(busy.items()))
                    time.sleep(0.3)  # inside the render, not at its start
                    os.kill(pids[worker], signal.SIGKILL)
                    killed.append(list(keys))
                    return
                time.sleep(0.02)

        threading.Thread(target=kill_a_busy_worker, daemon=True).start()
        results = run_on_dask(specs, scheduler=cluster.scheduler_address, progress=False, log=lambda *_: None)
    assert killed and killed[0], "no worker was killed while it rendered"
    assert [r["status"] for r in results] == ["done"] * 4, results  # its task ran again elsewhere
    for scan in scans:
        assert (out / f"{scan.name}.exr").is_file() and (out / f"{scan.name}.json").is_file()
    _no_partials(out)


def test_a_killed_client_resumes_and_redoes_only_what_is_missing(tmp_path):
    scans = _scans(tmp_path / "scans", n=6)
    template = _template(tmp_path / "t.json", {"name": "mc", "settings": {"spp": 256, "max_depth": 2}}, size=(64, 48))
    out = tmp_path / "out"
    # The client of a 2-worker LocalCluster: its workers die with it, mid-render.
    cmd = [sys.executable, "-m", "lvox", "batch", str(tmp_path / "scans" / "*"), "--template", str(template),
           "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not list(out.glob("*.json")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)  # kill -9 after the first item is complete
    proc.wait()
    done_before = sorted(p.stem for p in out.glob("*.json"))
    assert 1 <= len(done_before) < 6, done_before
    mtimes = {n: (out / f"{n}.exr").stat().st_mtime_ns for n in done_before}
    report = batch([str(tmp_path / "scans" / "*")], template, out, workers=2, progress=False, log=lambda *_: None)
    statuses = {r["name"]: r["status"] for r in report["results"]}
    assert all(statuses[n] == "skipped" for n in done_before)
    assert all(statuses[s.name] == "done" for s in scans if s.name not in done_before)
    assert {n: (out / f"{n}.exr").stat().st_mtime_ns for n in done_before} == mtimes  # not redone
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{s.name}{e}" for s in scans for e in (".exr", ".json",
                                                                                                   ".png"))
    _no_partials(out)


def test_a_turntable_reuses_one_point_cloud_and_writes_a_video(tmp_path):
    av = pytest.importorskip("av", reason="the turntable's video needs PyAV (pip install av)")
    scans = _scans(tmp_path / "scans", n=1)
    report = batch([scans[0]], _template(tmp_path / "t.json", FAST), tmp_path / "out", workers=0, turntable=6,
                   progress=False, log=lambda *_: None)
    assert report.ok
    side = json.loads((tmp_path / "out" / "scan0.json").read_text())
    reused = [f["point_cloud_reused"] for f in side["frame_stats"]]
    assert reused == [False] + [True] * 5  # built once, every other frame reuses it
    frames = sorted((tmp_path / "out" / "scan0").glob("frame_*.png"))
    assert len(frames) == 6
    from lvox.io.image import read_image

    first, second = read_image(frames[0])[0], read_image(frames[1])[0]
    assert not np.array_equal(first, second)  # the camera turned
    with av.open(str(tmp_path / "out" / "scan0.mp4")) as container:
        decoded = list(container.decode(video=0))
    assert len(decoded) == 6 and (decoded[0].width, decoded[0].height) == (32, 24)


def test_the_exit_code_says_whether_anything_failed(tmp_path):
    from lvox.cli import main

    scans = _scans(tmp_path / "scans", n=1)
    template = _template(tmp_path / "t.json", FAST)
    assert main(["batch", str(scans[0]), "--template", str(template), "--out", str(tmp_path / "ok"),
                 "--workers", "0"]) == 0
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "README.txt").write_text("no scan here")
    assert main(["batch", str(scans[0]), str(tmp_path / "empty"), "--template", str(template), "--out",
                 str(tmp_path / "bad"), "--workers", "0"]) == 1
    assert (tmp_path / "bad" / "failures.json").is_file() and (tmp_path / "bad" / "scan0.exr").is_file()
    assert main(["batch", str(tmp_path / "no-such-scan"), "--template", str(template), "--out",
                 str(tmp_path / "x")]) == 1  # bad input: an error naming it, nothing rendered
    assert not (tmp_path / "x").exists()


def test_a_scan_beyond_the_workers_memory_limit_fails_by_the_loaders_guard(tmp_path, monkeypatch):
    from lvox.batch import run_item
    from lvox.batch.template import read_template, scene_for

    scans = _scans(tmp_path / "scans", n=1)
    monkeypatch.setattr(run_item, "_memory_limit_of_worker", lambda: 4096)  # a worker of 4 KiB
    monkeypatch.setenv("LVOX_MEMORY_LIMIT", str(2**40))  # what the worker's limit must override
    scene, frame = scene_for(read_template(_template(tmp_path / "t.json", FAST)), scans[0])
    result = run_item.render_item({"name": "scan0", "scan": str(scans[0]), "scene": scene, "frame": frame,
                                   "out": str(tmp_path / "out")})
    assert result["status"] == "failed" and "above the limit" in result["error"], result
    assert not (tmp_path / "out" / "scan0.json").exists()
