"""The Qt-embedded VTK view of the app (pyvistaqt), kept here so that only ``lvox.viz`` touches VTK."""

from __future__ import annotations


def make_interactor(parent=None):
    """A ``pyvistaqt.QtInteractor`` (a QWidget holding a PyVista plotter) with lvox's look.

    Examples
    --------
    >>> make_interactor.__name__
    'make_interactor'
    """
    from pyvistaqt import QtInteractor

    view = QtInteractor(parent, auto_update=False)
    view.set_background((0.08, 0.08, 0.1))
    view.enable_trackball_style()
    return view


def on_interaction_end(view, callback) -> None:
    """Calls ``callback()`` each time the user finishes moving the camera.

    Examples
    --------
    >>> on_interaction_end.__name__
    'on_interaction_end'
    """
    view.iren.add_observer("EndInteractionEvent", lambda *_: callback())
