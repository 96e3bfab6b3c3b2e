"""Where Qt cannot open a window (no display, or system libraries missing), the app says so and exits
instead of letting Qt abort the process; the message names the packages that would fix it. These run
anywhere: they need no display, only PySide6."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytest.importorskip("PySide6", reason="the app needs PySide6 (pip install 'lvox[gui]')")

from lvox.gui import display  # noqa: E402


def _headless_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    env.update(extra)
    return env


@pytest.mark.parametrize("command", [["-m", "lvox", "gui"], ["-m", "lvox"], ["-m", "lvox.gui"]])
def test_the_app_without_a_display_exits_with_a_message(command, tmp_path):
    proc = subprocess.run([sys.executable, *command], capture_output=True, text=True, timeout=120,
                          env=_headless_env(LVOX_CONFIG_DIR=str(tmp_path)), cwd=tmp_path)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "lvox gui: no display" in proc.stderr and "xvfb" in proc.stderr
    assert "Aborted" not in proc.stderr and "Traceback" not in proc.stderr


def test_a_display_without_an_x_server_is_reported_not_aborted(tmp_path):
    # A DISPLAY that names no server: Qt's xcb plugin would abort; the child probe finds out instead.
    proc = subprocess.run([sys.executable, "-m", "lvox", "gui"], capture_output=True, text=True, timeout=120,
                          env=_headless_env(DISPLAY=":77", LVOX_CONFIG_DIR=str(tmp_path)), cwd=tmp_path)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "lvox gui: " in proc.stderr and ("display ':77'" in proc.stderr or "apt-get install" in proc.stderr)


def test_debian_package_names_follow_the_soname():
    assert display.debian_package("libxcb-cursor.so.0") == "libxcb-cursor0"
    assert display.debian_package("libxcb-render-util.so.0") == "libxcb-render-util0"
    assert display.debian_package("libxkbcommon-x11.so.0") == "libxkbcommon-x11-0"
    assert display.debian_package("libX11-xcb.so.1") == "libx11-xcb1"
    assert display.debian_package("libfontconfig.so.1") == "libfontconfig1"


def test_headless_platforms_need_no_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("QT_QPA_PLATFORM", "offscreen")
    assert display.display_problem() is None
    monkeypatch.delenv("QT_QPA_PLATFORM")
    problem = display.display_problem()
    assert problem.startswith("no display") and "xvfb-run" in problem
