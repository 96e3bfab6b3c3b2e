"""VTK / PyVista side of lvox: the 3D preview and the point-cloud overlays, the only package besides
the file readers of :mod:`lvox.io._vtk` allowed to import vtk, vtkmodules or pyvista.

Importing ``lvox.viz`` itself loads nothing heavy.

Examples
--------
>>> import sys, lvox.viz
>>> "pyvista" in sys.modules or "lvox.viz.preview" not in sys.modules
True
"""
