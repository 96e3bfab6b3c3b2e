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


# ------------------------------------------------------------------------------------------------
# Names, manifests, templates and fingerprints (serial: workers=0; tiny films)

TINY = {"name": "pcbex", "settings": {"spp": 1, "gather_samples": 8}}


def _quiet(**kw):
    return {"progress": False, "log": lambda *_: None, **kw}


def test_dotted_names_keep_their_ends(tmp_path):
    # DICOM folders named by series UID: the last dotted part is what tells them apart.
    scans = _scans(tmp_path / "scans", n=2)
    uids = ["1.2.840.113619.2.55.1", "1.2.840.113619.2.55.2"]
    for scan, uid in zip(scans, uids):
        scan.rename(tmp_path / "scans" / uid)
    out = tmp_path / "out"
    report = batch([str(tmp_path / "scans" / "1.2.*")], _template(tmp_path / "t.json", TINY, (16, 12)), out,
                   workers=0, **_quiet())
    assert [r["name"] for r in report["results"]] == uids and report.ok
    for uid in uids:
        side = json.loads((out / f"{uid}.json").read_text())
        assert {o["path"] for o in side["outputs"]} == {f"{uid}.exr", f"{uid}.png"}
        assert (out / f"{uid}.exr").is_file() and (out / f"{uid}.png").is_file()
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{u}{e}" for u in uids for e in (".exr", ".json", ".png"))
    from lvox.batch.inputs import expand_inputs  # a dotted file keeps its dotted stem, less its extension

    for name in ("1.2.840.5.nrrd", "1.2.840.6.nii.gz"):
        (tmp_path / name).write_bytes(b"x")
    assert [i.name for i in expand_inputs([tmp_path / "1.2.840.5.nrrd", tmp_path / "1.2.840.6.nii.gz"])] == [
        "1.2.840.5", "1.2.840.6"]


def test_one_scan_listed_twice_with_other_overrides_is_two_items(tmp_path):
    from lvox.batch.inputs import expand_inputs
    from lvox.errors import LoadError

    (tmp_path / "head").mkdir()
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps([{"scan": "head", "name": "bone", "transfer_function": "bone"},
                                    {"scan": "head", "name": "skin", "transfer_function": "skin"},
                                    {"scan": "head", "name": "skin", "transfer_function": "skin"},  # identical
                                    "head"]))  # bare: adds nothing to the rows that name it
    items = expand_inputs([manifest, tmp_path / "head"])
    assert [(i.name, i.overrides) for i in items] == [("bone", {"transfer_function": "bone"}),
                                                       ("skin", {"transfer_function": "skin"})]
    assert [i.name for i in expand_inputs([tmp_path / "head", tmp_path / "head"])] == ["head"]
    manifest.write_text(json.dumps([{"scan": "head", "width": 20}, {"scan": "head", "width": 30}]))
    with pytest.raises(LoadError, match="same outputs"):  # same name, other settings: not silently one
        expand_inputs([manifest])
    manifest.write_text(json.dumps([{"scan": "head", "name": "a", "width": 20},
                                    {"scan": "head", "name": "a", "width": 30}]))
    with pytest.raises(LoadError, match="same outputs"):
        expand_inputs([manifest])


@pytest.mark.parametrize("name", ["../escape", "a/b", ".hidden", "failures", "FAILURES", "a b", "", "x" * 300])
def test_a_manifest_name_must_be_a_plain_file_stem(tmp_path, name):
    from lvox.batch.inputs import expand_inputs
    from lvox.errors import LoadError

    (tmp_path / "head").mkdir()
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps([{"scan": "head", "name": "ok"}, {"scan": "head", "name": name, "width": 8}]))
    if name == "":  # an empty name is no name: the scan's own
        assert [i.name for i in expand_inputs([manifest])] == ["ok", "head"]
        return
    with pytest.raises(LoadError) as e:
        expand_inputs([manifest])
    assert str(manifest) in str(e.value) and "row 2" in str(e.value) and "name" in str(e.value)


def test_a_folder_named_failures_does_not_take_the_failures_file(tmp_path):
    from lvox.batch.inputs import expand_inputs

    (tmp_path / "failures").mkdir()
    (name,) = [i.name for i in expand_inputs([tmp_path / "failures"])]
    assert name.lower() != "failures" and name.startswith("failures-")


def test_a_rerun_with_another_exposure_fps_or_video_is_redone(tmp_path):
    pytest.importorskip("av", reason="the turntable's video needs PyAV (pip install av)")
    scans = _scans(tmp_path / "scans", n=1)
    template = _template(tmp_path / "t.json", TINY, (16, 12))
    out = tmp_path / "out"

    def status(**kw):
        return batch([scans[0]], template, out, workers=0, **_quiet(**kw))["results"][0]["status"]

    assert status() == "done" and status() == "skipped"
    png = (out / "scan0.png").read_bytes()
    assert status(exposure=1.0) == "done" and (out / "scan0.png").read_bytes() != png
    assert status(exposure=1.0) == "skipped"
    assert status(turntable=2, video=False) == "done" and not (out / "scan0.mp4").exists()
    assert status(turntable=2, video=False, fps=12) == "skipped"  # no video: the fps changes nothing
    assert status(turntable=2) == "done" and (out / "scan0.mp4").is_file()
    assert status(turntable=2, fps=12) == "done"
    assert status(turntable=2, fps=12) == "skipped"


def test_the_inputs_are_every_file_the_scene_reads(tmp_path):
    from lvox.batch.outputs import input_files
    from lvox.io.raw import save_sidecar
    from lvox.scene import Scene
    from lvox.transfer import preset

    d = tmp_path
    (d / "a.mhd").write_text("NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = a.raw\n")
    (d / "a.raw").write_bytes(bytes(8))
    (d / "b.nhdr").write_text("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n"
                              "data file: data/b.bin\n\n")
    (d / "data").mkdir()
    (d / "data" / "b.bin").write_bytes(bytes(8))
    (d / "c.hdr").write_bytes(bytes(348))
    (d / "c.img").write_bytes(bytes(8))
    (d / "v.raw").write_bytes(bytes(8))
    save_sidecar(d / "v.raw", dims=(2, 2, 2), dtype="uint8")
    (d / "slices").mkdir()
    for k in range(2):
        (d / "slices" / f"s{k}.raw").write_bytes(bytes(4))
    save_sidecar(d / "slices", dims=(2, 2, 2), dtype="uint8")
    preset("bone").save(d / "tf.json")
    (d / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    vol = [{"source": {"kind": "file", "path": "a.mhd"}, "transfer_function": {"file": "tf.json"}},
           {"source": {"kind": "file", "path": "b.nhdr"}}, {"source": {"kind": "file", "path": "c.hdr"}},
           {"source": {"kind": "raw", "path": "v.raw"}}, {"source": {"kind": "raw", "path": "slices"}}]
    scene = Scene.from_dict({"lvox_scene": 1, "camera": {"position": [0, 0, 1], "look_at": [0, 0, 0]},
                             "volumes": vol, "meshes": [{"source": {"kind": "file", "path": "m.obj"}}]},
                            path=d / "scene.json")
    got = {p.relative_to(d).as_posix() for p in input_files(scene)}
    assert got == {"a.mhd", "a.raw", "tf.json", "b.nhdr", "data/b.bin", "c.hdr", "c.img", "v.raw", "v.raw.json",
                   "slices/s0.raw", "slices/s1.raw", "slices.json", "m.obj"}, got


def test_relative_paths_resolve_against_the_template_and_the_manifest(tmp_path, monkeypatch):
    from lvox.transfer import preset

    scans = _scans(tmp_path / "scans", n=2)
    tdir, mdir, elsewhere = tmp_path / "templates", tmp_path / "manifests", tmp_path / "elsewhere"
    for folder in (tdir, mdir, elsewhere):
        folder.mkdir()
    preset("bone").save(tdir / "tf.json")
    preset("skin").save(mdir / "tf2.json")
    template = _template(tdir / "t.json", TINY, (16, 12))
    data = json.loads(template.read_text())
    data["volumes"][0]["transfer_function"] = {"file": "tf.json"}
    template.write_text(json.dumps(data))
    manifest = mdir / "m.json"
    manifest.write_text(json.dumps([{"scan": str(scans[0])},
                                    {"scan": str(scans[1]), "transfer_function": {"file": "tf2.json"}}]))
    monkeypatch.chdir(elsewhere)
    out = tmp_path / "out"
    report = batch([manifest], template, out, workers=0, **_quiet())
    assert [r["status"] for r in report["results"]] == ["done", "done"], report["results"]
    inputs = {Path(i["path"]).name for i in json.loads((out / "scan0.json").read_text())["inputs"]}
    assert "tf.json" in inputs
    inputs = {Path(i["path"]).name for i in json.loads((out / "scan1.json").read_text())["inputs"]}
    assert "tf2.json" in inputs and "tf.json" not in inputs
    # The template's own inputs are in the fingerprint: a changed transfer function is redone.
    preset("lung").save(tdir / "tf.json")
    again = batch([manifest], template, out, workers=0, **_quiet())
    assert [r["status"] for r in again["results"]] == ["done", "skipped"]


def test_a_bad_template_fails_before_any_render_naming_it(tmp_path):
    from lvox.batch.template import read_template
    from lvox.errors import SceneError

    scans = _scans(tmp_path / "scans", n=1)
    template = _template(tmp_path / "t.json", TINY, (16, 12))
    data = json.loads(template.read_text())
    data["lights"][0]["intensty"] = data["lights"][0].pop("intensity")
    template.write_text(json.dumps(data))
    with pytest.raises(SceneError) as e:
        read_template(template)
    assert str(template) in str(e.value) and "intensty" in str(e.value)
    with pytest.raises(SceneError):
        batch([scans[0]], template, tmp_path / "out", workers=0, **_quiet())
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("row, what", [
    ({"settings": [1, 2]}, "settings"), ({"settings": 5}, "settings"), ({"name": 5}, "name"),
    ({"transfer_function": 5}, "transfer_function"), ({"width": 3.7}, "width"), ({"width": True}, "width"),
    ({"seed": "x"}, "seed")])
def test_manifest_values_are_type_checked(tmp_path, row, what):
    from lvox.batch.inputs import expand_inputs
    from lvox.errors import LoadError

    (tmp_path / "head").mkdir()
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps([{"scan": "head", "name": "x"}, {"scan": "head", **row}]))
    with pytest.raises(LoadError) as e:
        expand_inputs([manifest])
    assert str(manifest) in str(e.value) and "row 2" in str(e.value) and what in str(e.value)


def test_a_csv_manifest_is_read_as_excel_writes_it(tmp_path):
    from lvox.batch.inputs import expand_inputs
    from lvox.errors import LoadError

    (tmp_path / "head").mkdir()
    manifest = tmp_path / "m.csv"
    # A byte-order mark, CRLF line ends and a quoted field over two lines.
    manifest.write_bytes("\ufeffscan,name,settings\r\nhead,first,\"{\"\"spp\"\": 2,\n \"\"max_depth\"\": 3}\"\r\n"
                         .encode("utf-8"))
    (item,) = expand_inputs([manifest])
    assert (item.name, item.overrides) == ("first", {"settings": {"spp": 2, "max_depth": 3}})
    manifest.write_text('scan,settings\nhead,"[1, 2]"\n')
    with pytest.raises(LoadError, match=r"row 1: settings"):
        expand_inputs([manifest])


def test_the_camera_frames_the_scan_not_the_first_volume(tmp_path):
    from datasets_synthetic.dicom_series import write_ct_series

    scans = _scans(tmp_path / "scans", n=1)
    other = tmp_path / "other"
    other.mkdir()
    write_ct_series(other, np.full((6, 8, 8), 300, np.int16), spacing=(6.0, 6.0, 9.0), origin=(100.0, 50.0, 0.0))
    one = _template(tmp_path / "one.json", TINY, (16, 12))
    data = json.loads(one.read_text())
    data["volumes"].insert(0, {"source": {"kind": "file", "path": str(other)}, "transfer_function": "bone"})
    two = tmp_path / "two.json"
    two.write_text(json.dumps(data))
    batch([scans[0]], one, tmp_path / "a", workers=0, **_quiet())
    report = batch([scans[0]], two, tmp_path / "b", workers=0, **_quiet())
    assert report.ok, report["results"]
    cam_a = json.loads((tmp_path / "a" / "scan0.json").read_text())["camera"]
    cam_b = json.loads((tmp_path / "b" / "scan0.json").read_text())["camera"]
    assert cam_a == cam_b


def test_an_item_leaves_no_scan_or_point_cloud_cached(tmp_path):
    from lvox import _core
    from lvox.batch import run_item
    from lvox.batch.template import read_template, scene_for
    from lvox.volume_cache import VOLUMES

    scans = _scans(tmp_path / "scans", n=1)
    scene, frame = scene_for(read_template(_template(tmp_path / "t.json", TINY, (16, 12))), scans[0])
    result = run_item.render_item({"name": "scan0", "scan": str(scans[0]), "scene": scene, "frame": frame,
                                   "out": str(tmp_path / "out")})
    assert result["status"] == "done", result
    assert len(VOLUMES._items) == 0 and _core.point_cloud_cache_bytes() == 0


def test_a_glob_does_not_take_raw_sidecars_for_scans(tmp_path):
    from lvox.batch.inputs import expand_inputs
    from lvox.io.raw import save_sidecar

    (tmp_path / "v.raw").write_bytes(bytes(8))
    save_sidecar(tmp_path / "v.raw", dims=(2, 2, 2), dtype="uint8")
    (tmp_path / "slices").mkdir()
    (tmp_path / "slices" / "s0.raw").write_bytes(bytes(8))
    save_sidecar(tmp_path / "slices", dims=(2, 2, 2), dtype="uint8")
    assert [(i.scan.name, i.name) for i in expand_inputs([str(tmp_path / "*")])] == [("slices", "slices"),
                                                                                    ("v.raw", "v")]


@pytest.mark.parametrize("sidecar", ['{"fingerprint": "%s", "outputs": [{"path": 3}]}',
                                     '{"fingerprint": "%s", "outputs": 7}', '{"fingerprint": "%s", "outputs": [5]}',
                                     '[1, 2]', '{"fingerprint": "%s", "outputs": [{"path": "../../x", "bytes": "a"}]}'])
def test_a_malformed_sidecar_means_redo(tmp_path, sidecar):
    from lvox.batch.outputs import finished

    (tmp_path / "x.json").write_text(sidecar.replace("%s", "abc"))
    assert finished(tmp_path, "x", "abc") is None
