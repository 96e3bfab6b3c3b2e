"""Which Mitsuba variant renders here is found out by a test render in a child process: a libLLVM that
aborts the process (Debian's LLVM 15) costs the child, never the test run, and the bench falls back to
scalar_rgb saying why."""

from __future__ import annotations

import glob

import numpy as np
import pytest

pytest.importorskip("mitsuba", reason="Mitsuba 3 (PyPI 'mitsuba') is the external peer")

from lvox.bench import mitsuba_variant  # noqa: E402
from lvox.bench.mitsuba_variant import choose_cpu_variant, probe_variant  # noqa: E402


@pytest.fixture
def fresh_probes():
    mitsuba_variant._probe_cached.cache_clear()
    yield
    mitsuba_variant._probe_cached.cache_clear()


def _libllvm(major: int) -> str | None:
    found = sorted(glob.glob(f"/usr/lib/*/libLLVM-{major}.so*") + glob.glob(f"/usr/lib/llvm-{major}/lib/libLLVM*.so*"))
    return found[0] if found else None


def test_scalar_rgb_renders_everywhere():
    probe = probe_variant("scalar_rgb")
    assert probe.ok, probe.reason()


def test_a_child_that_aborts_is_reported_and_this_process_lives(fresh_probes, monkeypatch):
    # The abort of a bad libLLVM, imitated where no such library is installed: the child prints how far it
    # got and aborts, as Dr.Jit does on LLVM 15's "Cannot select".
    script = ("import json, os, sys\n"
              "print(json.dumps({'stage': 'variant', 'llvm': '/usr/lib/x/libLLVM-15.so.1'}), flush=True)\n"
              "sys.stderr.write('LLVM ERROR: Cannot select: 0x5581: f32 = fminimum 0x5582, 0x5583\\n')\n"
              "sys.stderr.flush(); os.abort()\n")
    monkeypatch.setattr(mitsuba_variant, "_PROBE_SCRIPT", script)
    probe = probe_variant("llvm_ad_rgb")
    assert not probe.ok and probe.llvm_version == 15
    reason = probe.reason()
    assert "aborted" in reason and "Cannot select fminimum" in reason and "apt-get install libllvm19" in reason
    choice = choose_cpu_variant()  # the imitation aborts for every variant here
    assert choice.variant == "" and "llvm_ad_rgb" in choice.why


def test_a_missing_libllvm_falls_back_to_scalar_rgb_saying_why(fresh_probes, monkeypatch, tmp_path):
    fake = tmp_path / "libLLVM-19.so.1"
    fake.write_bytes(b"not a library")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(fake))
    probe = probe_variant("llvm_ad_rgb")
    assert not probe.ok and "apt-get install libllvm19" in probe.reason()
    choice = choose_cpu_variant()
    assert choice.variant == "scalar_rgb"
    assert "llvm_ad_rgb cannot render here" in choice.why and "libllvm19" in choice.why


def test_the_real_llvm_15_abort_is_caught(fresh_probes, monkeypatch):
    lib = _libllvm(15)
    if lib is None:
        pytest.skip("no libLLVM 15 here to reproduce its abort with (apt-get install libllvm15)")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", lib)
    probe = probe_variant("llvm_ad_rgb")
    if probe.ok:
        pytest.skip(f"this Dr.Jit renders with {lib}: LLVM 15's abort does not happen with it")
    assert "apt-get install libllvm19" in probe.reason()
    assert choose_cpu_variant().variant == "scalar_rgb"


def test_llvm_ad_rgb_renders_the_shared_scene_like_scalar_rgb():
    probe = probe_variant("llvm_ad_rgb")
    if not probe.ok:
        pytest.skip(probe.reason())
    from lvox.bench.mitsuba_peer import render_mitsuba
    from lvox.bench.scenes import mitsuba_shared

    scene = mitsuba_shared(16, 12)
    fast = np.mean([render_mitsuba(scene, spp=128, max_depth=2, seed=k, variant="llvm_ad_rgb") for k in range(4)], 0)
    slow = np.mean([render_mitsuba(scene, spp=128, max_depth=2, seed=k + 10, variant="scalar_rgb") for k in range(4)],
                   0)
    mask = (fast < 2) & (slow < 2)  # the light's own pixels aside
    assert fast[mask].mean() == pytest.approx(slow[mask].mean(), rel=0.03)
