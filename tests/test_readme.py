"""README.md gives exactly two set-up commands, and CI runs the test one."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commands():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return [block.strip() for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S)]


def test_exactly_two_setup_commands_demo_and_tests():
    commands = _commands()
    assert len(commands) == 2, commands
    assert "lvox demo" in commands[0]
    assert "pytest" in commands[1]


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert _commands()[1] in ci.splitlines()


def test_the_packages_readme_lists_for_skipped_tests_are_what_ci_installs():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if "unlock them all" in line]
    assert len(lines) == 1, "README: one line lists the Debian packages of the skipped tests"
    packages = re.search(r"`apt-get install ([^`]+)`", lines[0]).group(1).split()
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    installed = set(re.findall(r"[a-z0-9][a-z0-9.+-]+", ci[ci.index("apt-get install"):]))
    assert packages and set(packages) <= installed, set(packages) - installed
