"""VTK / PyVista side of lvox: the only package allowed to import vtk, vtkmodules or pyvista.

Importing ``lvox.viz`` itself loads nothing heavy; :mod:`lvox.viz._vtk` is the one door to VTK
(file readers for ``lvox.io``), imported only when a VTK format is actually read.

Examples
--------
>>> import sys, lvox.viz
>>> "pyvista" in sys.modules or "lvox.viz._vtk" not in sys.modules
True
"""
