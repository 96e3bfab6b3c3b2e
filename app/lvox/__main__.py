"""``python -m lvox``: the command line (``lvox --help``)."""

import sys

from lvox.cli import main

if __name__ == "__main__":
    sys.exit(main())
