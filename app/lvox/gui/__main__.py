"""``python -m lvox.gui [PATH]``: the app."""

import sys

from lvox.gui.app import main

if __name__ == "__main__":
    sys.exit(main())
