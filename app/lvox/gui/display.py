"""Can Qt open a window here? Found out without letting Qt abort this process.

Qt's xcb platform plugin ends the process (SIGABRT) when there is no X server or when one of the
system libraries it loads is missing, so nothing can catch that in-process. :func:`display_problem`
checks the libraries first (``ldd`` of the plugin, the dlopen'ed xcb-cursor), then starts a
QGuiApplication in a child process; the answer names the Debian packages that would fix it. This
module imports no Qt itself, so tests and the command line can ask before touching Qt.

Examples
--------
>>> debian_package("libxcb-icccm.so.4"), debian_package("libxkbcommon-x11.so.0"), debian_package("libEGL.so.1")
('libxcb-icccm4', 'libxkbcommon-x11-0', 'libegl1')
"""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

#: Platforms that need no display server.
HEADLESS_PLATFORMS = ("offscreen", "minimal", "vnc", "linuxfb", "eglfs", "minimalegl")

PROBE_TIMEOUT_SECONDS = 60.0

# Libraries Qt's xcb plugin dlopen()s at start (ldd cannot see them), by Debian package.
_DLOPENED = {"libxcb-cursor.so.0": "libxcb-cursor0"}


def debian_package(soname: str) -> str:
    """The Debian package that ships a shared library, by Debian's naming rule (name + soversion,
    with a dash when the name ends in a digit).

    Examples
    --------
    >>> debian_package("libxcb-keysyms.so.1"), debian_package("libdbus-1.so.3")
    ('libxcb-keysyms1', 'libdbus-1-3')
    """
    m = re.match(r"(lib[\w+.-]*?)\.so\.(\d+)", soname)
    if not m:
        return soname
    name, version = m.group(1).lower(), m.group(2)
    return f"{name}-{version}" if name[-1].isdigit() else f"{name}{version}"


def _xcb_plugin() -> Path | None:
    spec = importlib.util.find_spec("PySide6")
    if spec is None or not spec.submodule_search_locations:
        return None
    for root in spec.submodule_search_locations:
        plugin = Path(root) / "Qt" / "plugins" / "platforms" / "libqxcb.so"
        if plugin.is_file():
            return plugin
    return None


def missing_xcb_packages() -> list[str]:
    """Debian packages of the libraries that Qt's xcb plugin needs and cannot find here (empty where
    there is nothing to check: no PySide6, no ``ldd``, not Linux).

    Examples
    --------
    >>> all(p.startswith("lib") for p in missing_xcb_packages())
    True
    """
    plugin = _xcb_plugin()
    if plugin is None or not sys.platform.startswith("linux") or shutil.which("ldd") is None:
        return []
    missing: list[str] = []
    for lib in (plugin, plugin.parents[2] / "lib" / "libQt6XcbQpa.so.6"):
        if not lib.is_file():
            continue
        try:
            out = subprocess.run(["ldd", str(lib)], capture_output=True, text=True, timeout=30).stdout
        except (OSError, subprocess.TimeoutExpired):
            continue
        missing += [debian_package(line.split()[0]) for line in out.splitlines() if "not found" in line]
    for soname, package in _DLOPENED.items():
        try:
            ctypes.CDLL(soname)
        except OSError:
            missing.append(package)
    return list(dict.fromkeys(missing))


def _platform() -> str:
    return os.environ.get("QT_QPA_PLATFORM", "").split(":")[0].strip()


@functools.lru_cache(maxsize=None)
def _problem(platform: str, display: str, wayland: str, executable: str) -> str | None:
    if platform in HEADLESS_PLATFORMS:
        return None
    wants_x = platform in ("", "xcb") and not (platform == "" and wayland and not display)
    missing = missing_xcb_packages() if wants_x else []
    if not display and not wayland and platform in ("", "xcb"):
        packages = ([] if shutil.which("Xvfb") else ["xvfb"]) + missing
        install = f"apt-get install {' '.join(packages)}, then " if packages else ""
        return ("no display: DISPLAY is not set and no X server runs here; run it on a desktop or over ssh -X, "
                f"or under a virtual X server ({install}xvfb-run ...)")
    if missing:
        return (f"Qt's xcb platform plugin cannot load here: missing system libraries "
                f"(apt-get install {' '.join(missing)})")
    probe = ("from PySide6.QtGui import QGuiApplication\n"
             "app = QGuiApplication(['lvox-display-probe'])\n"
             "print(app.platformName(), flush=True)\n")
    try:
        proc = subprocess.run([executable, "-c", probe], capture_output=True, text=True,
                              timeout=PROBE_TIMEOUT_SECONDS)
    except subprocess.TimeoutExpired:
        return f"Qt did not start on display {display or wayland!r} within {PROBE_TIMEOUT_SECONDS:.0f} s"
    except OSError as e:
        return f"could not start a child Python to try the display: {e}"
    if proc.returncode == 0:
        return None
    lines = [line.strip() for line in proc.stderr.splitlines() if line.strip()]
    said = next((line for line in lines if "could not connect to display" in line.lower()), None)
    said = said or next((line for line in lines if line.startswith("qt.qpa")), lines[-1] if lines else "no message")
    return f"Qt cannot open a window on display {display or wayland!r}: {said}"


def display_problem() -> str | None:
    """Why Qt cannot open a window in this process's environment, naming what would fix it; None when it can.

    Looks at ``QT_QPA_PLATFORM``, ``DISPLAY`` and ``WAYLAND_DISPLAY`` (cached per combination and
    process). A headless platform such as ``offscreen`` always can.

    Examples
    --------
    >>> import os
    >>> os.environ.get("QT_QPA_PLATFORM") != "offscreen" or display_problem() is None
    True
    """
    return _problem(_platform(), os.environ.get("DISPLAY", ""), os.environ.get("WAYLAND_DISPLAY", ""),
                    sys.executable)
