"""The ``lvox`` command's entry point, outside the ``lvox`` package on purpose.

Importing ``lvox`` takes a few tenths of a second (numpy, pydantic, the core); a Ctrl-C in that
time would print a traceback from inside the import machinery. This module imports nothing
heavy itself, so it can catch that interrupt and end the way every later Ctrl-C ends: one line
and exit status 130.

Examples
--------
>>> import subprocess, sys
>>> subprocess.run([sys.executable, "-c", "import lvox_cli; print(lvox_cli.__name__)"],
...                capture_output=True, text=True).stdout.strip()
'lvox_cli'
"""

from __future__ import annotations

import sys


def main(argv=None) -> int:
    """Runs ``lvox`` with ``argv`` (default: the command line) and returns its exit status.

    Examples
    --------
    >>> main(["info", "/nonexistent/scene.json"])  # "lvox: error: ... no such file" on stderr
    1
    """
    try:
        from lvox.cli import main as cli_main

        return cli_main(argv)
    except KeyboardInterrupt:
        print("lvox: interrupted; nothing was written", file=sys.stderr)
        return 130
