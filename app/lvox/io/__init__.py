"""Readers and writers: images, volumes, meshes. :func:`load` reads any of them.

Only the entry point is imported here; each reader (and its packages: pydicom, nibabel, ...) is
imported when a file needs it.
"""

from lvox.io.load import load

__all__ = ["load"]
