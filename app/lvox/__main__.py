"""``python -m lvox``: the app when given nothing else, the command line otherwise (``lvox --help``)."""

import sys

from lvox.cli import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or ["gui"]))
