"""Which Mitsuba 3 CPU variant can render on this machine, found out by rendering, not by asking.

``mitsuba.set_variant("llvm_ad_rgb")`` succeeds whenever Dr.Jit finds *a* libLLVM, but some
versions abort the process on the first kernel they compile (Debian's LLVM 15, which mesa pulls in,
dies with "LLVM ERROR: Cannot select: ... fmaximum"). Such an abort cannot be caught, so the probe
renders a tiny volumetric scene in a child process; the parent only reads how the child ended.
The answer is cached per process and per ``DRJIT_LIBLLVM_PATH``.

Examples
--------
>>> probe_variant("no_such_variant").ok
False
"""

from __future__ import annotations

import functools
import json
import os
import re
import subprocess
import sys
from dataclasses import dataclass

#: The variants tried, fastest first; ``scalar_rgb`` needs no LLVM and is the fallback.
CPU_VARIANTS = ("llvm_ad_rgb", "scalar_rgb")

#: What unlocks the LLVM variants on Debian (LLVM 15 aborts, LLVM 14 is refused by Dr.Jit).
LLVM_PACKAGE_HINT = "apt-get install libllvm19"

PROBE_TIMEOUT_SECONDS = 180.0


@dataclass(frozen=True)
class VariantProbe:
    """The outcome of rendering a tiny scene with one variant in a child process.

    Examples
    --------
    >>> p = VariantProbe("scalar_rgb", True, "rendered a 4x4 test image", None)
    >>> p.ok, p.llvm_library is None
    (True, True)
    """

    variant: str
    ok: bool
    detail: str  # what happened, in words (the error when not ok)
    llvm_library: str | None  # the libLLVM the child had loaded, if any

    @property
    def llvm_version(self) -> int | None:
        """The major version in the libLLVM file name (``libLLVM-15.so.1`` -> 15), or None.

        Examples
        --------
        >>> VariantProbe("llvm_ad_rgb", False, "", "/usr/lib/libLLVM-15.so.1").llvm_version
        15
        """
        if not self.llvm_library:
            return None
        m = re.search(r"libLLVM[-.](?:so\.)?(\d+)", os.path.basename(self.llvm_library))
        return int(m.group(1)) if m else None

    def reason(self) -> str:
        """Why this variant cannot be used here, with the package that would fix it (empty when ok).

        Examples
        --------
        >>> VariantProbe("llvm_ad_rgb", False, "aborted: LLVM ERROR: Cannot select", "/x/libLLVM-15.so.1").reason()
        'Mitsuba llvm_ad_rgb cannot render here (libLLVM 15 at /x/libLLVM-15.so.1; aborted: LLVM ERROR: Cannot select): apt-get install libllvm19'
        """
        if self.ok:
            return ""
        where = ""
        if self.llvm_library:
            version = self.llvm_version
            where = f"libLLVM {version} at {self.llvm_library}; " if version else f"{self.llvm_library}; "
        hint = f": {LLVM_PACKAGE_HINT}" if self.variant.startswith("llvm") else ""
        return f"Mitsuba {self.variant} cannot render here ({where}{self.detail}){hint}"


@dataclass(frozen=True)
class VariantChoice:
    """The variant a Mitsuba run uses, and why (the bench report prints both).

    Examples
    --------
    >>> VariantChoice("scalar_rgb", "llvm_ad_rgb failed").variant
    'scalar_rgb'
    """

    variant: str
    why: str


# A tiny scene that exercises what the bench translates: volpath, a heterogeneous grid medium in a
# cube, a rectangle emitter and a diffuse shape.
_PROBE_SCRIPT = r"""
import json, sys
variant = sys.argv[1]
import mitsuba as mi
mi.set_variant(variant)
libs = sorted({line.split()[-1] for line in open("/proc/self/maps") if "libLLVM" in line})
print(json.dumps({"stage": "variant", "llvm": libs[0] if libs else None}), flush=True)
import numpy as np
grid = mi.VolumeGrid(np.full((2, 2, 2, 1), 0.5, np.float32))
scene = mi.load_dict({
    "type": "scene", "integrator": {"type": "volpath", "max_depth": 3},
    "sensor": {"type": "perspective", "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0],
                                                                                  up=[0, 1, 0]),
               "film": {"type": "hdrfilm", "width": 4, "height": 4, "rfilter": {"type": "box"}},
               "sampler": {"type": "independent", "sample_count": 2}},
    "light": {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 2, 0]),
              "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}},
    "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, -2]),
              "bsdf": {"type": "diffuse"}},
    "box": {"type": "cube", "bsdf": {"type": "null"},
            "interior": {"type": "heterogeneous", "sigma_t": {"type": "gridvolume", "grid": grid},
                         "albedo": {"type": "gridvolume", "grid": grid}, "phase": {"type": "isotropic"}}},
})
image = np.array(mi.render(scene, spp=2))
print(json.dumps({"stage": "rendered", "finite": bool(np.isfinite(image).all())}), flush=True)
"""


def _last_error_line(stderr: str) -> str:
    """The most telling line of a child's stderr, shortened (LLVM's own abort message first)."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    for line in lines:
        if line.startswith("LLVM ERROR"):  # "LLVM ERROR: Cannot select: 0x55..: f32 = fminimum 0x55.., 0x55.."
            m = re.match(r"(LLVM ERROR: Cannot select):.*?= (\w+)", line)
            return f"{m.group(1)} {m.group(2)}" if m else re.sub(r"\s*0x[0-9a-f]+:?,?", "", line)[:120]
    if not lines:
        return "no message"
    return lines[-1] if len(lines[-1]) <= 200 else lines[-1][:200] + "..."


@functools.lru_cache(maxsize=None)
def _probe_cached(variant: str, libllvm_path: str | None, executable: str) -> VariantProbe:
    env = dict(os.environ)
    try:
        proc = subprocess.run([executable, "-c", _PROBE_SCRIPT, variant], capture_output=True, text=True,
                              timeout=PROBE_TIMEOUT_SECONDS, env=env)
    except subprocess.TimeoutExpired:
        return VariantProbe(variant, False, f"a 4x4 test render did not finish in {PROBE_TIMEOUT_SECONDS:.0f} s",
                            None)
    except OSError as e:
        return VariantProbe(variant, False, f"could not start a child Python: {e}", None)
    stages = {}
    for line in proc.stdout.splitlines():
        try:
            msg = json.loads(line)
        except ValueError:
            continue
        if isinstance(msg, dict) and "stage" in msg:
            stages[msg["stage"]] = msg
    llvm = stages.get("variant", {}).get("llvm")
    if proc.returncode == 0 and stages.get("rendered", {}).get("finite"):
        return VariantProbe(variant, True, "rendered a 4x4 test image", llvm)
    if proc.returncode == 0 and "rendered" in stages:
        return VariantProbe(variant, False, "its 4x4 test image is not finite", llvm)
    if proc.returncode < 0 or proc.returncode == 134:
        how = f"its test render aborted the process: {_last_error_line(proc.stderr)}"
    elif "variant" not in stages:
        how = f"set_variant failed: {_last_error_line(proc.stderr)}"
    else:
        how = f"the test render failed: {_last_error_line(proc.stderr)}"
    return VariantProbe(variant, False, how, llvm)


def probe_variant(variant: str) -> VariantProbe:
    """Renders a tiny scene with ``variant`` in a child process and says whether that worked.

    Cached per process and per ``DRJIT_LIBLLVM_PATH`` (which selects the libLLVM Dr.Jit loads).

    Examples
    --------
    >>> probe_variant("scalar_rgb").ok  # doctest: +SKIP
    True
    >>> "no_such_variant" in probe_variant("no_such_variant").reason()
    True
    """
    return _probe_cached(variant, os.environ.get("DRJIT_LIBLLVM_PATH"), sys.executable)


def choose_cpu_variant() -> VariantChoice:
    """The fastest CPU variant whose test render works here, and why the faster ones were passed over.

    Examples
    --------
    >>> choose_cpu_variant().variant in CPU_VARIANTS  # doctest: +SKIP
    True
    """
    passed_over = []
    for variant in CPU_VARIANTS:
        probe = probe_variant(variant)
        if probe.ok:
            why = "; ".join(passed_over) or "the fastest CPU variant; its test render worked"
            return VariantChoice(variant, why)
        passed_over.append(probe.reason())
    return VariantChoice("", "; ".join(passed_over))


def best_cpu_variant() -> str:
    """Sets and returns the fastest Mitsuba CPU variant that renders here (see :func:`choose_cpu_variant`).

    Raises ``RuntimeError`` when no CPU variant can render, naming why each failed.

    Examples
    --------
    >>> best_cpu_variant() in CPU_VARIANTS  # doctest: +SKIP
    True
    """
    import mitsuba as mi

    choice = choose_cpu_variant()
    if not choice.variant:
        raise RuntimeError(f"no Mitsuba CPU variant can render here: {choice.why}")
    mi.set_variant(choice.variant)
    return choice.variant
