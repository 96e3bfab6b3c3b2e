"""The frozen app's entry point (PyInstaller runs this file): the lvox window, and PATH if given."""

import sys

from lvox.gui.app import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
