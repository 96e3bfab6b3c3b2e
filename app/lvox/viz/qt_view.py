"""The Qt-embedded VTK view of the app, kept here so that only ``lvox.viz`` touches VTK.

Two kinds, both PyVista plotters that are QWidgets:

- native (the default on X11 and Windows): VTK's own ``QVTKRenderWindowInteractor`` (a plain QWidget
  with a native child window that VTK draws into with its own OpenGL context). Qt never composites
  it: repainting the widgets around it (the slice views, the transfer-function editor) costs what
  their own pixels cost.
- ``pyvistaqt.QtInteractor`` (elsewhere, e.g. Wayland): a QOpenGLWidget. Its presence switches the
  whole top-level window to OpenGL composition, so every repaint of any widget of the window
  composites (and, with software OpenGL, uploads and swaps) the full window: tens of ms a repaint
  on llvmpipe for a 1400x900 window, measured as most of a window/level drag's redraw.

Qt's ``grab()`` of a parent widget cannot see the native view's pixels (Qt skips paint-on-screen
children), so the native view's own ``grab()`` reads VTK's last frame back, and
``lvox.gui.qimage.grab`` paints it into a grab of a window (``lvox.gui``'s screenshots)."""

from __future__ import annotations

import contextlib

import numpy as np

_NATIVE_CLASS = None


def _native_class():
    """The native interactor class, built on first use (it imports VTK's Qt module, which picks the
    Qt binding that is already loaded: the app's PySide6)."""
    global _NATIVE_CLASS
    if _NATIVE_CLASS is not None:
        return _NATIVE_CLASS
    import pyvista
    import vtkmodules.qt
    import vtkmodules.vtkRenderingOpenGL2  # noqa: F401 - the OpenGL render window, not the abstract one
    from pyvista.plotting.plotter import BasePlotter
    from pyvista.plotting.render_window_interactor import RenderWindowInteractor

    if vtkmodules.qt.PyQtImpl is None:
        vtkmodules.qt.PyQtImpl = "PySide6"
    from vtkmodules.qt import QVTKRenderWindowInteractor as qvtk

    if qvtk.QVTKRWIBase != "QWidget":
        raise ImportError(f"VTK's Qt widget is based on {qvtk.QVTKRWIBase}, not a native QWidget")
    settable = BasePlotter.render_window.fset is not None

    class _NoEvents:
        """Stands in for the VTK interactor after close (Qt still sends leave/resize events)."""

        def __getattr__(self, _name):
            return lambda *args, **kwargs: None

    class NativeInteractor(qvtk.QVTKRenderWindowInteractor, BasePlotter):
        """A PyVista plotter in a native child window of the Qt window (see the module's notes)."""

        native = True

        def __init__(self, parent=None, pixmap_from_rgb=None):
            # Qt's cooperative __init__ would call BasePlotter.__init__ without arguments: not now.
            init = BasePlotter.__init__
            BasePlotter.__init__ = lambda *args, **kwargs: None
            try:
                qvtk.QVTKRenderWindowInteractor.__init__(self, parent=parent)
            finally:
                BasePlotter.__init__ = init
            BasePlotter.__init__(self)
            self.interactor = self
            self._pixmap_from_rgb = pixmap_from_rgb
            window = self.GetRenderWindow()
            if settable:
                self.render_window = window
            else:
                self.ren_win = window
            window.SetMultiSamples(pyvista.global_theme.multi_samples)
            for renderer in self.renderers:
                renderer.view_isometric()
                window.AddRenderer(renderer)
            self.background_color = pyvista.global_theme.background
            self._off_screen = False
            self.iren = RenderWindowInteractor(self, interactor=window.GetInteractor())
            self.iren.interactor.RemoveObservers("MouseMoveEvent")  # pyvista's picking hook: not used
            self.iren.initialize()
            self.iren.add_observer("KeyPressEvent", lambda *_: BasePlotter.key_press_event(self, *_))
            self.reset_key_events()
            self._first_time = False  # BasePlotter draws only once this is False

        def render(self) -> None:
            """Draws a frame now, on the UI thread (PyVista's name); nothing after close."""
            if getattr(self, "_closed", False):
                return
            self._rendered = True
            BasePlotter.render(self)

        def frame_rgb(self) -> np.ndarray:
            """The last frame VTK drew, as an (H, W, 3) uint8 image (top row first); drawn first if none was."""
            window = self.render_window
            if window is None:
                return np.zeros((max(1, self.height()), max(1, self.width()), 3), np.uint8)
            if not self._rendered:
                self.render()
            w, h = window.GetSize()
            from vtkmodules.vtkCommonCore import vtkUnsignedCharArray
            from vtkmodules.util.numpy_support import vtk_to_numpy

            data = vtkUnsignedCharArray()
            window.GetPixelData(0, 0, w - 1, h - 1, 0, data, 0)
            return np.ascontiguousarray(vtk_to_numpy(data).reshape(h, w, 3)[::-1])

        def grab(self, *args, **kwargs):
            """The view's last frame as a QPixmap (Qt's own grab() would be black: Qt does not see this
            window's pixels); with a rectangle, Qt's grab of it."""
            if self._pixmap_from_rgb is None or args or kwargs:
                return super().grab(*args, **kwargs)
            return self._pixmap_from_rgb(self.frame_rgb())

        def resizeEvent(self, event):  # noqa: N802 - Qt's name; after close, there is no window to size
            if getattr(self, "_RenderWindow", None) is not None:
                super().resizeEvent(event)

        def paintEvent(self, event):  # noqa: N802
            if not getattr(self, "_closed", True):
                super().paintEvent(event)

        def close(self) -> None:
            """Closes the plotter, then the widget (PyVista's close); a second close does nothing."""
            if getattr(self, "_closed", True):
                return
            BasePlotter.close(self)
            qvtk.QVTKRenderWindowInteractor.close(self)
            self._Iren = _NoEvents()
            for key in ("_RenderWindow", "renderer"):
                with contextlib.suppress(AttributeError):
                    setattr(self, key, None)

    _NATIVE_CLASS = NativeInteractor
    return NativeInteractor


def make_interactor(parent=None, native: bool = False, pixmap_from_rgb=None):
    """The 3D view: a QWidget holding a PyVista plotter, with lvox's look. ``native``: VTK's native
    child window (see the module's notes; ``pixmap_from_rgb`` turns an (H, W, 3) uint8 frame into the
    QPixmap its ``grab()`` returns), else ``pyvistaqt.QtInteractor``; also that where the native one
    cannot be made.

    Examples
    --------
    >>> make_interactor.__name__
    'make_interactor'
    """
    view = None
    if native:
        try:
            view = _native_class()(parent, pixmap_from_rgb=pixmap_from_rgb)
        except ImportError:
            view = None
    if view is None:
        from pyvistaqt import QtInteractor

        view = QtInteractor(parent, auto_update=False)
    view.set_background((0.08, 0.08, 0.1))
    view.enable_trackball_style()
    return view


def is_native(view) -> bool:
    """True for a native view (its pixels are not in Qt's grabs of its parents).

    Examples
    --------
    >>> is_native(object())
    False
    """
    return bool(getattr(view, "native", False))


def on_interaction_end(view, callback) -> None:
    """Calls ``callback()`` each time the user finishes moving the camera.

    Examples
    --------
    >>> on_interaction_end.__name__
    'on_interaction_end'
    """
    view.iren.add_observer("EndInteractionEvent", lambda *_: callback())
